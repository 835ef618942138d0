"""Flash and static RAM of an AVR image against its budget (``make firmware``): exit 1 over either."""

import subprocess
import sys

elf, flash_total, ram_total, board = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
FLASH_BUDGET, RAM_BUDGET = 0.75, 0.60          # of the flash the bootloader leaves, of the static RAM
sections = {}
for line in subprocess.run(["avr-size", "-A", elf], capture_output=True, text=True, check=True).stdout.splitlines():
    parts = line.split()
    if len(parts) >= 2 and parts[0].startswith(".") and parts[1].isdigit():
        sections[parts[0]] = int(parts[1])
flash = sections.get(".text", 0) + sections.get(".data", 0)
ram = sections.get(".data", 0) + sections.get(".bss", 0) + sections.get(".noinit", 0)
print(f"{board}: flash {flash} B, {100 * flash / flash_total:.1f} % of {flash_total} B (budget "
      f"{FLASH_BUDGET:.0%}); static RAM {ram} B, {100 * ram / ram_total:.1f} % of {ram_total} B (budget {RAM_BUDGET:.0%})")
if flash > FLASH_BUDGET * flash_total or ram > RAM_BUDGET * ram_total:
    print(f"{board}: over its budget", file=sys.stderr)
    sys.exit(1)
