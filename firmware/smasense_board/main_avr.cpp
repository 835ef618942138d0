// The AVR's entry points through the Arduino core (the .ino beside it says the same for the Arduino IDE).
#if defined(__AVR__)
#include <Arduino.h>

#include "board.h"

void setup() { board_setup(); }
void loop() { board_loop(); }
#endif
