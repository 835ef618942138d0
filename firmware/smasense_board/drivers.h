// Register-level drivers of the board's three chips (docs/firmware.md cites each register map):
// the MCP9600 thermocouple amplifier, the INA219 current and bus-voltage monitor, the HX711 load-cell ADC.
#pragma once

#include <stdint.h>

namespace mcp9600 {
enum Status : uint8_t { OK = 0, OPEN = 1, SHORT = 2, ABSENT = 3 };
bool probe(uint8_t addr);                                   // the device ID register reads 0x40 (0x41: MCP9601)
// the hot junction in 1/100 degC; the status says whether the junction can be trusted
Status read(uint8_t addr, int16_t* centi_C);
}  // namespace mcp9600

namespace ina219 {
bool setup(uint8_t addr);                                   // calibration and a triggered 9-bit mode; false: absent
bool trigger(uint8_t addr);                                 // start one shunt + bus conversion (written config)
// the last conversion: bus voltage (mV) and current (mA, signed); false when the device does not answer
bool read(uint8_t addr, uint16_t* bus_mV, int16_t* current_mA);
}  // namespace ina219

namespace hx711 {
bool ready(uint8_t dout);
bool read(uint8_t dout, uint8_t sck, int32_t* raw);        // 24-bit two's complement, channel A gain 128
}  // namespace hx711
