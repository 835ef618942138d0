// The hardware layer on the AVR, through the Arduino core (Wire for I2C, Serial, the EEPROM, avr/wdt).
#if defined(ARDUINO_ARCH_AVR) || defined(__AVR__)
#include <Arduino.h>
#include <Wire.h>
#include <avr/eeprom.h>
#include <avr/wdt.h>

#include "config.h"
#include "hal.h"

namespace hal {
void begin() {
  MCUSR = 0;
  wdt_disable();                         // a watchdog reset leaves it running: off until the board is set up
  for (uint8_t c = 0; c < 4; ++c) { digitalWrite(cfg::GATE_PIN[c], LOW); pinMode(cfg::GATE_PIN[c], OUTPUT); }
  pinMode(cfg::HX711_SCK, OUTPUT);
  digitalWrite(cfg::HX711_SCK, LOW);
  pinMode(cfg::HX711_DOUT, INPUT_PULLUP);   // no load cell: DOUT reads high, never ready
  Serial.begin(115200);
  Wire.begin();
  Wire.setClock(400000);
  Wire.setWireTimeout(3000, true);       // a bus held low is a missing device, not a hung loop
}
uint32_t micros() { return ::micros(); }
void gate(uint8_t pin, bool on) { digitalWrite(pin, on ? HIGH : LOW); }
int serial_read() { return Serial.read(); }
void serial_write(const char* s, uint8_t n) { Serial.write(reinterpret_cast<const uint8_t*>(s), n); }
bool i2c_read(uint8_t addr, uint8_t reg, uint8_t* buf, uint8_t n) {
  Wire.beginTransmission(addr);
  Wire.write(reg);
  if (Wire.endTransmission(false) != 0) return false;
  if (Wire.requestFrom(addr, n) != n) return false;
  for (uint8_t k = 0; k < n; ++k) buf[k] = (uint8_t)Wire.read();
  return true;
}
bool i2c_write(uint8_t addr, uint8_t reg, const uint8_t* buf, uint8_t n) {
  Wire.beginTransmission(addr);
  Wire.write(reg);
  Wire.write(buf, n);
  return Wire.endTransmission() == 0;
}
bool pin_read(uint8_t pin) { return digitalRead(pin) == HIGH; }
void pin_write(uint8_t pin, bool high) { digitalWrite(pin, high ? HIGH : LOW); }
void delay_us(uint16_t us) { delayMicroseconds(us); }
uint16_t analog_read(uint8_t pin) { return (uint16_t)analogRead(pin); }
void eeprom_read(uint16_t addr, void* buf, uint8_t n) { eeprom_read_block(buf, reinterpret_cast<const void*>(addr), n); }
void eeprom_write(uint16_t addr, const void* buf, uint8_t n) { eeprom_update_block(buf, reinterpret_cast<void*>(addr), n); }
void watchdog_start() { wdt_enable(WDTO_250MS); }
void watchdog_kick() { wdt_reset(); }
}  // namespace hal
#endif
