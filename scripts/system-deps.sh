#!/usr/bin/env bash
# System packages the test suite needs: Debian's Chromium (browser tests), PostgreSQL (multi-rig path) and the
# board firmware's toolchain (avr-gcc, avr-libc, the Arduino core, simavr and its library, avrdude).
# Installed with apt-get when running as root; otherwise says what is missing.
set -euo pipefail

missing=()
[ -x /usr/bin/chromium ] || missing+=(chromium fonts-liberation)
if ! command -v initdb >/dev/null 2>&1 && ! ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1; then
  missing+=(postgresql)
fi
command -v avr-g++ >/dev/null 2>&1 || missing+=(gcc-avr)
[ -f /usr/lib/avr/include/avr/io.h ] || missing+=(avr-libc)
[ -f /usr/share/arduino/hardware/arduino/avr/cores/arduino/Arduino.h ] || missing+=(arduino-core-avr)
command -v simavr >/dev/null 2>&1 || missing+=(simavr)
[ -f /usr/include/simavr/sim_avr.h ] || missing+=(libsimavr-dev)
command -v avrdude >/dev/null 2>&1 || missing+=(avrdude)
command -v g++ >/dev/null 2>&1 || missing+=(g++)
[ ${#missing[@]} -eq 0 ] && exit 0

if [ "$(id -u)" -eq 0 ] && command -v apt-get >/dev/null 2>&1; then
  echo "installing system packages: ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq "${missing[@]}" >/dev/null
else
  echo "warning: missing system packages: ${missing[*]} (run 'make test' as root, or install them);" \
       "outside CI the tests that need them are skipped, in CI they fail" >&2
fi
