// The board's role and wiring: the one file a lab edits before flashing (docs/firmware.md).
#pragma once

#include <stdint.h>

// ROLE_DRIVER: up to 4 MOSFET gates with a PWM duty each, an INA219 per channel (the group's rig).
// ROLE_SENSOR: thermocouples, the load cell and the bend sensor beside a programmable supply (the paper's rig).
#define ROLE_DRIVER 1
#define ROLE_SENSOR 2
#ifndef SMASENSE_ROLE
#define SMASENSE_ROLE ROLE_DRIVER
#endif

#define FIRMWARE_VERSION "1.0.0"
#define PROTOCOL_VERSION 1

namespace cfg {
constexpr uint8_t CHANNELS = (SMASENSE_ROLE == ROLE_DRIVER) ? 4 : 0;   // gate outputs
constexpr uint8_t THERMOCOUPLES = 4;                                   // MCP9600s probed at start

// Gate pins, one per channel (Mega: 2, 3, 5, 6 are free of the I2C pins 20/21 and of the HX711's).
constexpr uint8_t GATE_PIN[4] = {2, 3, 5, 6};
// MCP9600 addresses (ADDR pin strapped 0x60..0x67) and INA219 addresses (A0/A1: 0x40..0x43).
constexpr uint8_t MCP9600_ADDR[4] = {0x60, 0x61, 0x62, 0x63};
constexpr uint8_t INA219_ADDR[4] = {0x40, 0x41, 0x44, 0x45};
constexpr uint8_t HX711_DOUT = 8, HX711_SCK = 9;
constexpr uint8_t BEND_PIN = 0;          // analog input A0; none attached reads as noise, "bend 0" turns it off

// The INA219's shunt (ohm) and the current's LSB the calibration register is set for (A per bit).
constexpr float SHUNT_OHM = 0.1f;
constexpr float CURRENT_LSB_A = 0.0001f;   // 100 uA: full scale 3.2 A over 0.1 ohm at PGA /8

// PWM: a software period driven by micros(); every channel's gate rises at the period's start, so
// the current sensors are triggered in the on-phase (docs/firmware.md, "Sensing inside the pulse").
constexpr uint32_t PWM_PERIOD_US = 40000;        // 25 Hz: the sensing pulse is then 1.5 % of full power
constexpr uint16_t SENSE_PULSE_US = 600;         // the least on-time each period: R is known at rest
constexpr uint16_t CONVERSION_US = 200;          // an INA219 9-bit shunt + bus conversion (2 x 84 us) and margin

// Safety defaults (the host may lower the timeout and the cap; it cannot raise the cap while armed).
constexpr uint16_t SILENCE_MS_DEFAULT = 250, SILENCE_MS_MAX = 500;
constexpr int16_t T_TRIP_CENTI_DEFAULT = 13000;  // 130.00 degC per channel until the host sets its own
constexpr uint16_t OVERCURRENT_MA = 3000;        // an INA219 reading above this trips its channel
constexpr uint16_t STREAM_HZ_MIN = 50, STREAM_HZ_MAX = 200;
}  // namespace cfg
