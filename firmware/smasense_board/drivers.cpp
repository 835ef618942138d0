#include "drivers.h"

#include "config.h"
#include "hal.h"

namespace mcp9600 {
// MCP960X datasheet (Microchip DS20005426): register 0x00 hot-junction temperature TH, two's complement,
// 0.0625 degC per LSB; 0x04 STATUS (bit 4: input range exceeded, the open junction of an MCP9600;
// bit 5: short circuit, MCP9601); 0x20 device ID (0x40 MCP9600, 0x41 MCP9601) and revision.
constexpr uint8_t REG_TH = 0x00, REG_STATUS = 0x04, REG_ID = 0x20;

bool probe(uint8_t addr) {
  uint8_t id[2];
  return hal::i2c_read(addr, REG_ID, id, 2) && (id[0] == 0x40 || id[0] == 0x41);
}

Status read(uint8_t addr, int16_t* centi_C) {
  uint8_t st, th[2];
  if (!hal::i2c_read(addr, REG_STATUS, &st, 1) || !hal::i2c_read(addr, REG_TH, th, 2)) return ABSENT;
  if (st & 0x20) return SHORT;
  if (st & 0x10) return OPEN;
  int16_t raw = (int16_t)((uint16_t)th[0] << 8 | th[1]);
  *centi_C = (int16_t)(((int32_t)raw * 100) / 16);   // 0.0625 degC = 1/16
  return OK;
}
}  // namespace mcp9600

namespace ina219 {
// INA219 datasheet (TI SBOS448): 0x00 configuration, 0x02 bus voltage (bits 15..3, 4 mV per LSB),
// 0x04 current (signed, CURRENT_LSB per bit once calibrated), 0x05 calibration =
// trunc(0.04096 / (CURRENT_LSB x R_shunt)). Configuration 0x1803: bus range 16 V, PGA /8 (320 mV),
// 9-bit bus and shunt ADCs (84 us each), mode 3 (shunt and bus, triggered): each write of it is one
// conversion, whose result holds until the next, so it can be read after the pulse has ended.
constexpr uint8_t REG_CONFIG = 0x00, REG_BUS = 0x02, REG_CURRENT = 0x04, REG_CAL = 0x05;
constexpr uint16_t CONFIG = 0x1803;

static bool write16(uint8_t addr, uint8_t reg, uint16_t v) {
  uint8_t b[2] = {(uint8_t)(v >> 8), (uint8_t)(v & 0xff)};
  return hal::i2c_write(addr, reg, b, 2);
}

bool setup(uint8_t addr) {
  const uint16_t cal = (uint16_t)(0.04096f / (cfg::CURRENT_LSB_A * cfg::SHUNT_OHM));
  uint8_t back[2];
  return write16(addr, REG_CAL, cal) && write16(addr, REG_CONFIG, CONFIG) &&
         hal::i2c_read(addr, REG_CONFIG, back, 2) && ((uint16_t)back[0] << 8 | back[1]) == CONFIG;
}

bool trigger(uint8_t addr) { return write16(addr, REG_CONFIG, CONFIG); }

bool read(uint8_t addr, uint16_t* bus_mV, int16_t* current_mA) {
  uint8_t b[2], c[2];
  if (!hal::i2c_read(addr, REG_BUS, b, 2) || !hal::i2c_read(addr, REG_CURRENT, c, 2)) return false;
  *bus_mV = (uint16_t)((((uint16_t)b[0] << 8 | b[1]) >> 3) * 4);
  int16_t raw = (int16_t)((uint16_t)c[0] << 8 | c[1]);
  *current_mA = (int16_t)((int32_t)raw * (int32_t)(cfg::CURRENT_LSB_A * 1e6f) / 1000);
  return true;
}
}  // namespace ina219

namespace hx711 {
// HX711 datasheet (Avia Semiconductor): DOUT low means a conversion is ready; 24 SCK pulses shift it
// out MSB first, a 25th selects channel A at gain 128 for the next. SCK high for over 60 us powers it down.
bool ready(uint8_t dout) { return !hal::pin_read(dout); }

bool read(uint8_t dout, uint8_t sck, int32_t* raw) {
  if (!ready(dout)) return false;
  uint32_t v = 0;
  for (uint8_t k = 0; k < 24; ++k) {
    hal::pin_write(sck, true);
    hal::delay_us(1);
    v = (v << 1) | (hal::pin_read(dout) ? 1u : 0u);
    hal::pin_write(sck, false);
    hal::delay_us(1);
  }
  hal::pin_write(sck, true);
  hal::delay_us(1);
  hal::pin_write(sck, false);
  if (v & 0x800000u) v |= 0xff000000u;          // sign-extend the 24-bit value
  *raw = (int32_t)v;
  return true;
}
}  // namespace hx711
