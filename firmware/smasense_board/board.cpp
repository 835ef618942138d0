// The board: protocol, PWM, sensors and on-board safety (docs/firmware.md). No heap; one static state.
#include "board.h"

#include <string.h>

#include "config.h"
#include "drivers.h"
#include "hal.h"

namespace {

enum Trip : uint8_t { TRIP_NONE = 0, TRIP_TEMP = 1, TRIP_TC_OPEN = 2, TRIP_TC_SHORT = 3, TRIP_TC_ABSENT = 4,
                      TRIP_INA_ABSENT = 5, TRIP_OVERCURRENT = 6 };
const char* const TRIP_NAME[] = {"none", "over_temperature", "thermocouple_open", "thermocouple_short",
                                 "thermocouple_absent", "current_sensor_absent", "over_current"};

constexpr uint8_t NCH = cfg::CHANNELS > 0 ? cfg::CHANNELS : 1;   // arrays of at least one
constexpr uint8_t NTC = cfg::THERMOCOUPLES;
constexpr uint16_t EEPROM_MAGIC = 0x5A17;

struct State {
  bool armed;
  uint8_t used;                    // bit c: channel c has had a duty above 0 since ARM (its sensors must answer)
  bool silent;                     // no valid command for silence_ms: every channel at its floor
  uint16_t cap;                    // duty cap, permille, set at ARM
  uint16_t duty[NCH];              // asked for, permille
  uint8_t trip[NCH];               // latched cause per channel
  int16_t trip_limit[NCH];         // centi-degC
  uint16_t silence_ms;
  uint32_t last_valid_us;
  uint16_t stream_hz;
  uint32_t next_stream_us;
  uint32_t next_slow_us;
  uint32_t seq;
  uint32_t garbled;                // lines rejected: bad frame or checksum
  uint32_t period_start_us;
  uint32_t on_us[NCH];             // this period's on-time per channel
  bool gate_on[NCH];
  bool sample_pending;
  uint32_t trigger_us;
  uint8_t tc_mask, ina_mask;       // devices found at start
  bool hx711;
  int16_t T[NTC];                  // centi-degC
  uint8_t tc_status[NTC];
  uint16_t V_mV[NCH];
  int16_t I_mA[NCH];
  bool vi_valid[NCH];
  int32_t force_raw;
  bool force_valid;
  uint16_t bend;
  uint32_t next_tc_us;
  uint8_t tc_next;
  int32_t tare;                    // EEPROM: the load cell's zero (raw counts)
  int32_t counts_per_N;            // EEPROM: its scale
  char line[64];
  uint8_t len;
  bool skipping;                   // dropping the rest of a line too long for the buffer
} s;

// --- output lines: [TAG]: fields*HH ----------------------------------------------------------------

char out[160];
uint8_t olen;

void put(const char* t) {
  while (*t && olen < sizeof(out) - 6) out[olen++] = *t++;
}
void put_u(uint32_t v) {
  char b[11];
  uint8_t n = 0;
  do { b[n++] = (char)('0' + v % 10); v /= 10; } while (v);
  while (n && olen < sizeof(out) - 6) out[olen++] = b[--n];
}
void put_i(int32_t v) {
  if (v < 0) { put("-"); put_u((uint32_t)(-v)); } else { put_u((uint32_t)v); }
}
void begin_line(const char* tag) { olen = 0; put("["); put(tag); put("]:"); }
void field(const char* t) { put(" "); put(t); }
void field_u(uint32_t v) { put(" "); put_u(v); }
void field_i(int32_t v) { put(" "); put_i(v); }
void send() {
  uint8_t x = 0;
  for (uint8_t k = 0; k < olen; ++k) x ^= (uint8_t)out[k];
  const char* hex = "0123456789ABCDEF";
  out[olen++] = '*';
  out[olen++] = hex[x >> 4];
  out[olen++] = hex[x & 15];
  out[olen++] = '\n';
  hal::serial_write(out, olen);
}
void reply(const char* tag, const char* a, const char* b = nullptr) {
  begin_line(tag);
  field(a);
  if (b) field(b);
  send();
}

// --- outputs ----------------------------------------------------------------------------------------

void all_off() {
  for (uint8_t c = 0; c < cfg::CHANNELS; ++c) {
    hal::gate(cfg::GATE_PIN[c], false);
    s.gate_on[c] = false;
    s.on_us[c] = 0;
  }
}

// this period's on-time of channel c (us): off when disarmed, tripped or at duty 0; any other duty is at
// least the sensing pulse, and a silent host leaves every channel at that floor
uint32_t on_time(uint8_t c) {
  if (!s.armed || s.trip[c] != TRIP_NONE || !(s.used & (1u << c))) return 0;
  if (s.silent) return cfg::SENSE_PULSE_US;
  if (s.duty[c] == 0) return 0;
  uint32_t asked = (uint32_t)s.duty[c] * cfg::PWM_PERIOD_US / 1000;
  return asked > cfg::SENSE_PULSE_US ? asked : cfg::SENSE_PULSE_US;
}

void trip(uint8_t c, uint8_t cause) {
  if (c >= cfg::CHANNELS || s.trip[c] != TRIP_NONE) return;
  s.trip[c] = cause;
  hal::gate(cfg::GATE_PIN[c], false);
  s.gate_on[c] = false;
  begin_line("TRIP");
  field_u(c);
  field(TRIP_NAME[cause]);
  send();
}

// --- sensors ----------------------------------------------------------------------------------------

void read_thermocouple(uint8_t k) {
  if (!(s.tc_mask & (1u << k))) { s.tc_status[k] = mcp9600::ABSENT; return; }
  int16_t t = 0;
  uint8_t st = mcp9600::read(cfg::MCP9600_ADDR[k], &t);
  s.tc_status[k] = st;
  if (st == mcp9600::OK) s.T[k] = t;
  if (k < cfg::CHANNELS && s.armed && (s.used & (1u << k))) {
    if (st == mcp9600::OPEN) trip(k, TRIP_TC_OPEN);
    else if (st == mcp9600::SHORT) trip(k, TRIP_TC_SHORT);
    else if (st == mcp9600::ABSENT) trip(k, TRIP_TC_ABSENT);
    else if (t > s.trip_limit[k]) trip(k, TRIP_TEMP);
  }
}

void read_currents() {
  for (uint8_t c = 0; c < cfg::CHANNELS; ++c) {
    uint16_t v = 0;
    int16_t i = 0;
    s.vi_valid[c] = (s.ina_mask & (1u << c)) && ina219::read(cfg::INA219_ADDR[c], &v, &i);
    if (s.vi_valid[c]) {
      s.V_mV[c] = v;
      s.I_mA[c] = i;
      if (i > (int16_t)cfg::OVERCURRENT_MA || i < -(int16_t)cfg::OVERCURRENT_MA) trip(c, TRIP_OVERCURRENT);
    } else if (s.armed && (s.used & (1u << c))) {
      trip(c, TRIP_INA_ABSENT);
    }
  }
}

void read_force() {
  int32_t raw;
  if (s.hx711 && hx711::read(cfg::HX711_DOUT, cfg::HX711_SCK, &raw)) {
    s.force_raw = raw;
    s.force_valid = true;
  }
}

// --- the sample line --------------------------------------------------------------------------------

// bytes per line, at most: what the rate a stream may ask is bounded by (115200 baud: 11,520 bytes/s)
uint16_t sample_bytes() { return 26 + 17 * cfg::CHANNELS; }
uint16_t slow_bytes() { return 40 + 7 * NTC; }
constexpr uint16_t SLOW_HZ = 10;                 // the thermocouples, the load cell, the bend sensor: 10 lines/s

uint8_t flags() {                                // bit c: channel c tripped; bit 6: silent; bit 7: armed
  uint8_t f = (uint8_t)((s.armed ? 0x80 : 0) | (s.silent ? 0x40 : 0));
  for (uint8_t c = 0; c < cfg::CHANNELS; ++c) f |= (uint8_t)((s.trip[c] != TRIP_NONE) << c);
  return f;
}

// the fast line, at the stream's rate: each channel's applied duty (permille), bus voltage (mV) and
// current (mA) from its last on-phase conversion
void sample_line(uint32_t now) {
  begin_line("S");
  field_u(s.seq++);
  field_u(now);
  field_u(flags());
  for (uint8_t c = 0; c < cfg::CHANNELS; ++c) {
    field_u(on_time(c) * 1000 / cfg::PWM_PERIOD_US);
    if (s.vi_valid[c]) { field_u(s.V_mV[c]); field_i(s.I_mA[c]); } else { field("-"); field("-"); }
  }
  send();
}

// the slow line, 10 a second while streaming: the thermocouples (centi-degC), the plate's force (mN), the
// bend sensor (ADC counts) and the garbled lines so far
void slow_line(uint32_t now) {
  begin_line("T");
  field_u(now);
  for (uint8_t k = 0; k < NTC; ++k) { if (s.tc_status[k] == mcp9600::OK) field_i(s.T[k]); else field("-"); }
  if (s.force_valid && s.counts_per_N != 0) field_i((s.force_raw - s.tare) * 1000 / s.counts_per_N);
  else field("-");
  field_u(s.bend);
  field_u(s.garbled);
  send();
}

// --- commands: <CMD,arg,...>*HH --------------------------------------------------------------------

int32_t parse_int(const char* p, bool* ok) {
  bool neg = *p == '-';
  if (neg) ++p;
  if (*p < '0' || *p > '9') { *ok = false; return 0; }
  int32_t v = 0;
  while (*p >= '0' && *p <= '9') { v = v * 10 + (*p - '0'); if (v > 100000000) { *ok = false; return 0; } ++p; }
  if (*p != '\0') *ok = false;
  return neg ? -v : v;
}

void identify() {
  begin_line("ID");
  field("smasense-board");
  field(FIRMWARE_VERSION);
  put(" protocol="); put_u(PROTOCOL_VERSION);
#if defined(SMASENSE_HOST)
  field("board=host");
#elif defined(__AVR_ATmega2560__)
  field("board=mega2560");
#else
  field("board=uno");
#endif
  field(SMASENSE_ROLE == ROLE_DRIVER ? "role=driver" : "role=sensor");
  put(" channels="); put_u(cfg::CHANNELS);
  put(" thermocouples="); put_u(s.tc_mask);
  put(" current_sensors="); put_u(s.ina_mask);
  put(" load_cell="); put_u(s.hx711 ? 1 : 0);
  put(" pwm_hz="); put_u(1000000UL / cfg::PWM_PERIOD_US);
  put(" sense_pulse_us="); put_u(cfg::SENSE_PULSE_US);
  send();
}

void save_load_cell() {
  struct { uint16_t magic; int32_t tare, counts; } e = {EEPROM_MAGIC, s.tare, s.counts_per_N};
  hal::eeprom_write(0, &e, sizeof(e));
}

void command(char* text) {
  // split at commas, in place: argv[0] the command
  char* argv[4];
  uint8_t argc = 0;
  char* p = text;
  argv[argc++] = p;
  while (*p) {
    if (*p == ',') { *p = '\0'; if (argc < 4) argv[argc++] = p + 1; else { reply("ERR", "too_many_args"); return; } }
    ++p;
  }
  bool ok = true;
  int32_t a = argc > 1 ? parse_int(argv[1], &ok) : 0;
  int32_t b = argc > 2 ? parse_int(argv[2], &ok) : 0;
  const char* cmd = argv[0];
  if (!ok) { reply("ERR", cmd, "bad_number"); return; }
  if (!strcmp(cmd, "ID") && argc == 1) { identify(); return; }
  if (!strcmp(cmd, "PING") && argc == 1) { reply("OK", "PING"); return; }
  if (!strcmp(cmd, "ARM") && argc == 2) {
    if (a < 1 || a > 1000) { reply("ERR", "ARM", "cap_out_of_range"); return; }
    if (s.armed && a > s.cap) { reply("ERR", "ARM", "cap_cannot_rise_while_armed"); return; }
    s.cap = (uint16_t)a;
    s.armed = true;
    for (uint8_t c = 0; c < cfg::CHANNELS; ++c) if (s.duty[c] > s.cap) s.duty[c] = s.cap;
    reply("OK", "ARM");
    return;
  }
  if (!strcmp(cmd, "DISARM") && argc == 1) {
    s.armed = false;
    s.used = 0;
    for (uint8_t c = 0; c < cfg::CHANNELS; ++c) s.duty[c] = 0;
    all_off();
    reply("OK", "DISARM");
    return;
  }
  if (!strcmp(cmd, "DUTY") && argc == 3) {
    if (a < 0 || a >= cfg::CHANNELS) { reply("ERR", "DUTY", "no_such_channel"); return; }
    if (!s.armed) { reply("ERR", "DUTY", "not_armed"); return; }
    if (b < 0 || b > s.cap) { reply("ERR", "DUTY", "above_cap"); return; }
    if (s.trip[a] != TRIP_NONE) { reply("ERR", "DUTY", "tripped"); return; }
    s.duty[a] = (uint16_t)b;
    if (b > 0) s.used |= (uint8_t)(1u << a);
    reply("OK", "DUTY");
    return;
  }
  if (!strcmp(cmd, "LIMIT") && argc == 3) {
    if (a < 0 || a >= cfg::CHANNELS) { reply("ERR", "LIMIT", "no_such_channel"); return; }
    if (b < 0 || b > 20000) { reply("ERR", "LIMIT", "out_of_range"); return; }
    s.trip_limit[a] = (int16_t)b;
    reply("OK", "LIMIT");
    return;
  }
  if (!strcmp(cmd, "CLEAR") && argc == 2) {
    if (a < 0 || a >= cfg::CHANNELS) { reply("ERR", "CLEAR", "no_such_channel"); return; }
    if (s.tc_status[a] != mcp9600::OK || s.T[a] >= s.trip_limit[a]) { reply("ERR", "CLEAR", "still_above_limit"); return; }
    if ((s.ina_mask & (1u << a)) == 0) { reply("ERR", "CLEAR", "current_sensor_absent"); return; }
    s.trip[a] = TRIP_NONE;
    s.duty[a] = 0;
    reply("OK", "CLEAR");
    return;
  }
  if (!strcmp(cmd, "SILENCE") && argc == 2) {
    if (a < 10 || a > cfg::SILENCE_MS_MAX) { reply("ERR", "SILENCE", "out_of_range"); return; }
    s.silence_ms = (uint16_t)a;
    reply("OK", "SILENCE");
    return;
  }
  if (!strcmp(cmd, "STREAM") && argc == 2) {
    uint32_t fits = ((uint32_t)11520 * 9 / 10 - (uint32_t)SLOW_HZ * slow_bytes()) / sample_bytes();
    if (a != 0 && (a < cfg::STREAM_HZ_MIN || a > cfg::STREAM_HZ_MAX)) { reply("ERR", "STREAM", "out_of_range"); return; }
    if ((uint32_t)a > fits) { reply("ERR", "STREAM", "lines_do_not_fit_the_baud_rate"); return; }
    s.stream_hz = (uint16_t)a;
    s.next_stream_us = s.next_slow_us = hal::micros();
    reply("OK", "STREAM");
    return;
  }
  if (!strcmp(cmd, "TARE") && argc == 1) {
    if (!s.force_valid) { reply("ERR", "TARE", "no_load_cell"); return; }
    s.tare = s.force_raw;
    save_load_cell();
    reply("OK", "TARE");
    return;
  }
  if (!strcmp(cmd, "SCALE") && argc == 2) {
    if (a == 0) { reply("ERR", "SCALE", "zero"); return; }
    s.counts_per_N = a;
    save_load_cell();
    reply("OK", "SCALE");
    return;
  }
  reply("ERR", cmd, "unknown_command");
}

uint8_t hexval(char c) {
  if (c >= '0' && c <= '9') return (uint8_t)(c - '0');
  if (c >= 'A' && c <= 'F') return (uint8_t)(c - 'A' + 10);
  return 0xff;
}

// a whole line "<...>*HH": checked, then obeyed; anything else is garbled and counted, never parsed
void line_done() {
  char* l = s.line;
  uint8_t n = s.len;
  s.len = 0;
  if (n < 5 || l[0] != '<' || l[n - 3] != '*' || l[n - 4] != '>') { ++s.garbled; return; }
  uint8_t x = 0;
  for (uint8_t k = 0; k < n - 3; ++k) x ^= (uint8_t)l[k];
  uint8_t hi = hexval(l[n - 2]), lo = hexval(l[n - 1]);
  if (hi > 15 || lo > 15 || (uint8_t)(hi << 4 | lo) != x) { ++s.garbled; return; }
  l[n - 4] = '\0';
  s.last_valid_us = hal::micros();
  s.silent = false;
  command(l + 1);
}

void read_serial() {
  for (uint8_t budget = 0; budget < 64; ++budget) {
    int c = hal::serial_read();
    if (c < 0) return;
    if (c == '\r') continue;
    if (c == '\n') {
      if (s.skipping) s.skipping = false;            // the end of a line too long: already counted
      else if (s.len) line_done();
      continue;
    }
    if (s.skipping) continue;
    if (s.len >= sizeof(s.line) - 1) { s.len = 0; s.skipping = true; ++s.garbled; continue; }   // dropped whole
    s.line[s.len++] = (char)c;
  }
}

}  // namespace

void board_setup() {
  hal::begin();            // every gate an output, low, before anything else
  memset(&s, 0, sizeof(s));
  all_off();
  s.silence_ms = cfg::SILENCE_MS_DEFAULT;
  for (uint8_t c = 0; c < NCH; ++c) s.trip_limit[c] = cfg::T_TRIP_CENTI_DEFAULT;
  for (uint8_t k = 0; k < NTC; ++k) {
    if (mcp9600::probe(cfg::MCP9600_ADDR[k])) s.tc_mask |= (uint8_t)(1u << k);
    s.tc_status[k] = mcp9600::ABSENT;
  }
  for (uint8_t c = 0; c < cfg::CHANNELS; ++c)
    if (ina219::setup(cfg::INA219_ADDR[c])) s.ina_mask |= (uint8_t)(1u << c);
  for (uint16_t k = 0; k < 2000 && !s.hx711; ++k) { s.hx711 = hx711::ready(cfg::HX711_DOUT); hal::delay_us(50); }
  struct { uint16_t magic; int32_t tare, counts; } e;
  hal::eeprom_read(0, &e, sizeof(e));
  if (e.magic == EEPROM_MAGIC) { s.tare = e.tare; s.counts_per_N = e.counts; }
  s.period_start_us = hal::micros();
  s.last_valid_us = s.period_start_us;
  identify();              // unasked, once ready: the host knows the board has (re)started
  for (uint8_t k = 0; k < NTC; ++k)
    if (!(s.tc_mask & (1u << k))) { begin_line("MISSING"); field("thermocouple"); field_u(k); send(); }
  for (uint8_t c = 0; c < cfg::CHANNELS; ++c)
    if (!(s.ina_mask & (1u << c))) { begin_line("MISSING"); field("current_sensor"); field_u(c); send(); }
  if (!s.hx711) { begin_line("MISSING"); field("load_cell"); send(); }
  hal::watchdog_start();
}

void board_loop() {
  read_serial();
  uint32_t now = hal::micros();      // after the commands: a line just taken is never older than now
  if (s.armed && !s.silent && (int32_t)(now - s.last_valid_us) > (int32_t)s.silence_ms * 1000) {
    s.silent = true;       // the host is gone or wrong: every channel at its floor until it commands again
    for (uint8_t c = 0; c < cfg::CHANNELS; ++c) s.duty[c] = 0;
    reply("SILENT", "floor");
  }
  // the PWM period: every live gate rises at its start; the current sensors convert in the on-phase
  if (now - s.period_start_us >= cfg::PWM_PERIOD_US) {
    s.period_start_us += cfg::PWM_PERIOD_US;
    if (now - s.period_start_us >= cfg::PWM_PERIOD_US) s.period_start_us = now;   // fell behind: restart
    for (uint8_t c = 0; c < cfg::CHANNELS; ++c) {
      s.on_us[c] = on_time(c);
      s.gate_on[c] = s.on_us[c] > 0;
      hal::gate(cfg::GATE_PIN[c], s.gate_on[c]);
    }
    for (uint8_t c = 0; c < cfg::CHANNELS; ++c)
      if (s.ina_mask & (1u << c)) ina219::trigger(cfg::INA219_ADDR[c]);
    s.trigger_us = hal::micros();
    s.sample_pending = true;
  }
  now = hal::micros();
  bool converted = !s.sample_pending || now - s.trigger_us >= cfg::CONVERSION_US;
  for (uint8_t c = 0; c < cfg::CHANNELS; ++c) {
    if (s.gate_on[c] && converted && s.on_us[c] < cfg::PWM_PERIOD_US && now - s.period_start_us >= s.on_us[c]) {
      hal::gate(cfg::GATE_PIN[c], false);
      s.gate_on[c] = false;
    }
  }
  if (s.sample_pending && converted) {
    s.sample_pending = false;
    read_currents();
  }
  if ((int32_t)(now - s.next_tc_us) >= 0) {      // one thermocouple every 25 ms: each every 100 ms
    read_thermocouple(s.tc_next);
    s.tc_next = (uint8_t)((s.tc_next + 1) % NTC);
    s.next_tc_us = now + 25000;
  }
  if (s.hx711 && hx711::ready(cfg::HX711_DOUT)) read_force();
  s.bend = hal::analog_read(cfg::BEND_PIN);
  if (s.stream_hz && (int32_t)(now - s.next_stream_us) >= 0) {
    sample_line(now);
    s.next_stream_us += 1000000UL / s.stream_hz;
    if ((int32_t)(now - s.next_stream_us) > 0) s.next_stream_us = now + 1000000UL / s.stream_hz;
  }
  if (s.stream_hz && (int32_t)(now - s.next_slow_us) >= 0) {
    slow_line(now);
    s.next_slow_us += 1000000UL / SLOW_HZ;
    if ((int32_t)(now - s.next_slow_us) > 0) s.next_slow_us = now + 1000000UL / SLOW_HZ;
  }
  hal::watchdog_kick();
}
