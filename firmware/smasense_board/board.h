// The board's logic, the same on the AVR and on the host: the wire protocol, the PWM, the sensors and the
// on-board safety (docs/firmware.md). Call board_setup() first, then board_loop() as often as possible.
#pragma once

#include <stdint.h>

void board_setup();
void board_loop();
