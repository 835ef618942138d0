// The hardware layer on the host (g++), for the firmware in the loop: a virtual clock, a serial line of
// byte queues, and the chips' register files, all driven through the C functions below (the simulator's
// side, smasense/rig/hardware/board_host.py). The board logic above it is the AVR's, unchanged.
#if defined(SMASENSE_HOST)
#include <string.h>

#include "board.h"
#include "config.h"
#include "hal.h"

namespace {
uint64_t now_us = 0;
bool gates[64];
// serial: what the host sent (in) and what the board wrote (out)
char in_q[4096], out_q[65536];
uint32_t in_head = 0, in_tail = 0, out_len = 0;
uint8_t eeprom[1024];
bool wd_on = false;
uint64_t wd_kicked = 0;
uint32_t resets = 0;

struct Ina { bool present; uint16_t mV; int32_t mA; uint16_t config, cal; uint16_t bus_reg; int16_t cur_reg; };
struct Tc { bool present; int32_t centi; uint8_t status; };
Ina ina[4];
Tc tc[4];
bool hx_present = false;
int32_t hx_raw = 0;
uint8_t hx_bit = 0;            // SCK pulses so far in this read
bool hx_sck = false;
uint16_t bend_adc = 0;
uint64_t on_time_us[4];        // each gate's cumulative on-time
uint64_t last_edge_us = 0;

int ina_index(uint8_t addr) {
  for (int k = 0; k < cfg::CHANNELS; ++k) if (cfg::INA219_ADDR[k] == addr) return k;
  return -1;
}
int tc_index(uint8_t addr) {
  for (int k = 0; k < cfg::THERMOCOUPLES; ++k) if (cfg::MCP9600_ADDR[k] == addr) return k;
  return -1;
}
void account() {               // each gate's on-time up to now
  for (int c = 0; c < cfg::CHANNELS; ++c) if (gates[cfg::GATE_PIN[c]]) on_time_us[c] += now_us - last_edge_us;
  last_edge_us = now_us;
}
}  // namespace

namespace hal {
void begin() {
  account();
  for (int c = 0; c < cfg::CHANNELS; ++c) gates[cfg::GATE_PIN[c]] = false;
}
uint32_t micros() { return (uint32_t)now_us; }
void gate(uint8_t pin, bool on) { account(); gates[pin] = on; }
int serial_read() { return in_head == in_tail ? -1 : (unsigned char)in_q[in_head++ % sizeof(in_q)]; }
void serial_write(const char* s, uint8_t n) {
  for (uint8_t k = 0; k < n && out_len < sizeof(out_q); ++k) out_q[out_len++] = s[k];
}
bool i2c_read(uint8_t addr, uint8_t reg, uint8_t* buf, uint8_t n) {
  int k = ina_index(addr);
  if (k >= 0 && ina[k].present && n == 2) {
    uint16_t v = reg == 0x00 ? ina[k].config : reg == 0x02 ? ina[k].bus_reg : reg == 0x04 ? (uint16_t)ina[k].cur_reg
               : reg == 0x05 ? ina[k].cal : 0;
    buf[0] = (uint8_t)(v >> 8); buf[1] = (uint8_t)v;
    return true;
  }
  k = tc_index(addr);
  if (k >= 0 && tc[k].present) {
    if (reg == 0x20 && n == 2) { buf[0] = 0x40; buf[1] = 0x11; return true; }
    if (reg == 0x04 && n == 1) { buf[0] = tc[k].status; return true; }
    if (reg == 0x00 && n == 2) {
      int16_t raw = (int16_t)(tc[k].centi * 16 / 100);
      buf[0] = (uint8_t)((uint16_t)raw >> 8); buf[1] = (uint8_t)raw;
      return true;
    }
  }
  return false;
}
bool i2c_write(uint8_t addr, uint8_t reg, const uint8_t* buf, uint8_t n) {
  int k = ina_index(addr);
  if (k < 0 || !ina[k].present || n != 2) return false;
  uint16_t v = (uint16_t)(buf[0] << 8 | buf[1]);
  if (reg == 0x05) ina[k].cal = v;
  if (reg == 0x00) {         // a triggered conversion: what flows now, with the gate as it is at this instant
    ina[k].config = v;
    bool on = gates[cfg::GATE_PIN[k]];
    ina[k].bus_reg = (uint16_t)((ina[k].mV / 4) << 3 | 0x2);
    int32_t lsb_uA = (int32_t)(cfg::CURRENT_LSB_A * 1e6f);
    ina[k].cur_reg = (int16_t)(on ? ina[k].mA * 1000 / lsb_uA : 0);
  }
  return true;
}
bool pin_read(uint8_t pin) {
  if (pin != cfg::HX711_DOUT) return false;
  if (!hx_present) return true;                   // pulled up: never ready
  if (hx_bit == 0) return false;                  // a conversion is always ready between reads
  uint8_t b = (uint8_t)(hx_bit - 1);              // the bit the last rising SCK shifted out (MSB first)
  return b < 24 && ((uint32_t)hx_raw >> (23 - b)) & 1u;
}
void pin_write(uint8_t pin, bool high) {
  if (pin == cfg::HX711_SCK) {
    if (high && !hx_sck) ++hx_bit;
    hx_sck = high;
    if (!high && hx_bit >= 25) hx_bit = 0;        // the 25th pulse: channel A, gain 128; the next read starts
  }
}
void delay_us(uint16_t us) { now_us += us; }
uint16_t analog_read(uint8_t) { return bend_adc; }
void eeprom_read(uint16_t addr, void* buf, uint8_t n) { memcpy(buf, eeprom + addr, n); }
void eeprom_write(uint16_t addr, const void* buf, uint8_t n) { memcpy(eeprom + addr, buf, n); }
void watchdog_start() { wd_on = true; wd_kicked = now_us; }
void watchdog_kick() { wd_kicked = now_us; }
}  // namespace hal

extern "C" {
// power on (or a reset): the board's setup(); EEPROM survives, as on the chip
void sb_reset() {
  wd_on = false;
  in_head = in_tail = 0;
  for (int c = 0; c < 4; ++c) { ina[c].config = 0x399F; ina[c].bus_reg = 0; ina[c].cur_reg = 0; }
  ++resets;
  board_setup();
}
// run the board for us microseconds of its clock, its loop every step_us; hung: the loop does not run
// (a stuck driver), and the watchdog resets the chip after its 250 ms, as the AVR's does
void sb_run(uint32_t us, uint32_t step_us, int hung) {
  uint64_t end = now_us + us;
  while (now_us < end) {
    now_us += step_us;
    if (wd_on && now_us - wd_kicked > 250000) { sb_reset(); continue; }
    if (!hung) board_loop();
  }
  account();
}
uint64_t sb_now_us() { return now_us; }
uint32_t sb_resets() { return resets; }
void sb_feed(const char* s, uint32_t n) { for (uint32_t k = 0; k < n; ++k) in_q[in_tail++ % sizeof(in_q)] = s[k]; }
uint32_t sb_take(char* buf, uint32_t cap) {
  uint32_t n = out_len < cap ? out_len : cap;
  memcpy(buf, out_q, n);
  memmove(out_q, out_q + n, out_len - n);
  out_len -= n;
  return n;
}
int sb_gate(int c) { return c >= 0 && c < cfg::CHANNELS && gates[cfg::GATE_PIN[c]]; }
uint64_t sb_on_time_us(int c) { account(); return c >= 0 && c < 4 ? on_time_us[c] : 0; }
void sb_set_current_sensor(int c, int present, uint32_t bus_mV, int32_t mA) {
  if (c < 0 || c >= 4) return;
  ina[c].present = present; ina[c].mV = (uint16_t)bus_mV; ina[c].mA = mA;
}
void sb_set_thermocouple(int k, int present, int32_t centi_C, int status) {
  if (k < 0 || k >= 4) return;
  tc[k].present = present; tc[k].centi = centi_C; tc[k].status = (uint8_t)status;
}
void sb_set_load_cell(int present, int32_t raw) { hx_present = present; hx_raw = raw; }
void sb_set_bend(uint32_t adc) { bend_adc = (uint16_t)adc; }
int sb_channels() { return cfg::CHANNELS; }
}
#endif
