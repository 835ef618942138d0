// The hardware layer: everything the board logic asks of the chip. Two implementations of the one
// interface: hal_avr.cpp (the Arduino core on the ATmega2560/328P) and hal_host.cpp (g++ on the host,
// the sensors' registers fed by the simulator: the firmware in the loop, docs/firmware.md).
#pragma once

#include <stdint.h>

namespace hal {
void begin();                                       // clocks, serial at 115200, I2C at 400 kHz
uint32_t micros();
void gate(uint8_t pin, bool on);                    // a MOSFET gate; every gate is an output, low, from begin()
int serial_read();                                  // a byte, or -1
void serial_write(const char* s, uint8_t n);
// I2C: a register read or write; false when the device does not acknowledge
bool i2c_read(uint8_t addr, uint8_t reg, uint8_t* buf, uint8_t n);
bool i2c_write(uint8_t addr, uint8_t reg, const uint8_t* buf, uint8_t n);
bool pin_read(uint8_t pin);                         // the HX711's DOUT
void pin_write(uint8_t pin, bool high);             // its SCK
void delay_us(uint16_t us);
uint16_t analog_read(uint8_t pin);                  // 0..1023
void eeprom_read(uint16_t addr, void* buf, uint8_t n);
void eeprom_write(uint16_t addr, const void* buf, uint8_t n);
void watchdog_start();                              // a hung loop resets the chip (every gate low again)
void watchdog_kick();
}  // namespace hal
