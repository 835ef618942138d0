/* The AVR image in simavr with its UART0 driven from outside (tests/firmware/test_avr_image.py):
 *   uart_drive FIRMWARE.elf MCU SECONDS [LINE ...]
 * runs the image for SECONDS of simulated time; each LINE is sent to UART0 (one byte whenever its input
 * FIFO has room), the first after the board's first line, each next one 5 ms after the board has answered
 * the last (a host waits for its reply) or 50 ms on; everything the board writes goes to stdout, as it comes. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <simavr/avr_uart.h>
#include <simavr/sim_avr.h>
#include <simavr/sim_elf.h>
#include <simavr/sim_irq.h>

static char input[4096];
static size_t in_len = 0, in_pos = 0;
static int xon = 0, board_spoke = 0;
static unsigned lines_out = 0;
static avr_cycle_count_t answer_cycle = 0, now_cycle = 0;

static void on_output(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq; (void)param;
  putchar((int)value);
  if (value == '\n') { fflush(stdout); board_spoke = 1; ++lines_out; answer_cycle = now_cycle; }
}
static void on_xon(struct avr_irq_t *irq, uint32_t value, void *param) { (void)irq; (void)value; (void)param; xon = 1; }
static void on_xoff(struct avr_irq_t *irq, uint32_t value, void *param) { (void)irq; (void)value; (void)param; xon = 0; }

int main(int argc, char **argv) {
  if (argc < 4) { fprintf(stderr, "usage: %s FIRMWARE.elf MCU SECONDS [LINE ...]\n", argv[0]); return 2; }
  for (int k = 4; k < argc; ++k) {
    size_t n = strlen(argv[k]);
    if (in_len + n + 1 >= sizeof(input)) { fprintf(stderr, "input too long\n"); return 2; }
    memcpy(input + in_len, argv[k], n);
    in_len += n;
    input[in_len++] = '\n';
  }
  elf_firmware_t fw;
  memset(&fw, 0, sizeof(fw));
  if (elf_read_firmware(argv[1], &fw) != 0) { fprintf(stderr, "cannot read %s\n", argv[1]); return 2; }
  avr_t *avr = avr_make_mcu_by_name(argv[2]);
  if (!avr) { fprintf(stderr, "unknown MCU %s\n", argv[2]); return 2; }
  avr_init(avr);
  avr->frequency = 16000000;
  avr_load_firmware(avr, &fw);
  avr->log = 0;
  uint32_t flags = 0;
  avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
  flags &= ~AVR_UART_FLAG_STDIO;               /* its output is ours to print, once */
  avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT), on_output, NULL);
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON), on_xon, NULL);
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF), on_xoff, NULL);
  avr_irq_t *in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
  avr_cycle_count_t end = (avr_cycle_count_t)(atof(argv[3]) * 16e6);
  unsigned answered_at = 0;           /* lines_out when the last line was sent */
  avr_cycle_count_t sent_at = 0;
  int sending = 0;
  while (avr->cycle < end) {
    int state = avr_run(avr);
    now_cycle = avr->cycle;
    if (state == cpu_Done || state == cpu_Crashed) { fprintf(stderr, "the AVR stopped (state %d)\n", state); return 1; }
    if (!board_spoke || in_pos >= in_len) continue;
    /* the next line 5 ms after the board's answer: simavr 1.6's UART loses bytes that arrive while the board
     * is still writing (9 lines sent at once after each answer: 2 lost; 5 ms later: none); the board's own
     * logic takes lines back to back (tests/firmware/test_board_host.py sends five at once) */
    if (!sending && (in_pos == 0 || (lines_out > answered_at && avr->cycle - answer_cycle > 80000) ||
                     avr->cycle - sent_at > 800000)) sending = 1;
    if (sending && xon) {
      char c = input[in_pos++];
      avr_raise_irq(in, (uint8_t)c);
      if (c == '\n') { sending = 0; answered_at = lines_out; sent_at = avr->cycle; }
    }
  }
  fflush(stdout);
  return 0;
}
