/* robotsim: the real firmware ELF in simavr, driven by a test or a radio gateway.
 *
 *   robotsim [--mcu NAME] [--freq HZ] FIRMWARE.elf          lock-step control on stdin/stdout
 *   robotsim --pty [--mcu NAME] [--freq HZ] FIRMWARE.elf    UART0 on a pty, paced to real time
 *
 * Control protocol: one command per line on stdin, exactly one reply line on stdout,
 * "ok ..." or "err <reason>". In --pty mode the first line is "pty <slave path>", time
 * runs by itself and UART bytes go through the pty instead of `uart`/`run`.
 *
 *   uart <hex>        queue bytes for the robot's RXD, fed at the baud rate (lock-step only)
 *   run <us>          advance simulated time by <us> microseconds (lock-step only)
 *                     -> ok <sim time ns> <hex of UART bytes the robot sent meanwhile, or ->
 *   pin <Pn> <0|1>    drive input pin, e.g. "pin C0 0" (sensor pins are active low)
 *   motors            -> ok <left duty> <left rev> <right duty> <right rev> <left on> <right on>
 *                     duty 0..255 as the pin sees it, rev = DIR pin, on = compare output connected
 *   time              -> ok <sim time ns>
 *   peek <addr>       -> ok <byte> of data space (registers at 0x20.., SRAM at 0x100..)
 *   jump <addr>       set the program counter to a flash byte address: a fault injection,
 *                     e.g. the address of avr-libc's __stop_program loop hangs the main loop
 *   resets            -> ok <n>: resets since start (the watchdog's, in practice)
 *   quit              exit at once
 *
 * The harness never sleeps in lock-step: simulated time advances only in `run`, so
 * results do not depend on how loaded the machine is.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <getopt.h>
#include <poll.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "avr_ioport.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "uart_pty.h"

/* ATmega88P data-space addresses and the firmware's motor pins (main.c). */
#define REG_PORTD  0x2B
#define REG_TCCR0A 0x44
#define REG_OCR0A  0x47
#define REG_OCR0B  0x48
#define COM0A1     7
#define COM0B1     5
#define LEFT_PWM   6
#define RIGHT_PWM  5
#define LEFT_DIR   7
#define RIGHT_DIR  4

static avr_t *avr;
static avr_irq_t *uart_in;
static int xon = 1;

#define QCAP 4096
static uint8_t rxq[QCAP];	/* bytes waiting to enter the simulated UART */
static size_t rxq_head, rxq_len;
static uint8_t txbuf[QCAP];	/* bytes the robot sent since the last `run` */
static size_t txlen;

static void feed_uart(void)
{
	/* The UART raises XOFF when its 64-byte FIFO fills, so this loop stops there. */
	while (xon && rxq_len) {
		uint8_t b = rxq[rxq_head];

		rxq_head = (rxq_head + 1) % QCAP;
		rxq_len--;
		avr_raise_irq(uart_in, b);
	}
}

static void on_xon(struct avr_irq_t *irq, uint32_t value, void *param)
{
	(void)irq; (void)value; (void)param;
	xon = 1;
	feed_uart();
}

static void on_xoff(struct avr_irq_t *irq, uint32_t value, void *param)
{
	(void)irq; (void)value; (void)param;
	xon = 0;
}

static void on_uart_out(struct avr_irq_t *irq, uint32_t value, void *param)
{
	(void)irq; (void)param;
	if (txlen < QCAP)
		txbuf[txlen++] = (uint8_t)value;
}

/* simavr's default sleep callback usleeps to pace a sleeping core to real time;
 * lock-step wants none of that, and --pty paces itself. */
static void no_sleep(avr_t *a, avr_cycle_count_t how_long)
{
	(void)a; (void)how_long;
}

static unsigned long resets;	/* times the core came back to its reset vector */

static uint64_t sim_ns(void)
{
	return (uint64_t)((double)avr->cycle * 1e9 / avr->frequency);
}

static int step_until(avr_cycle_count_t target)
{
	while (avr->cycle < target) {
		avr_flashaddr_t was = avr->pc;
		int st = avr_run(avr);

		if (st == cpu_Done || st == cpu_Crashed)
			return -1;
		/* A reset puts the PC back on the reset vector; the firmware never jumps there. */
		if (avr->pc == avr->reset_pc && was != avr->reset_pc)
			resets++;
	}
	return 0;
}

static int hexval(int c)
{
	if (c >= '0' && c <= '9') return c - '0';
	if (c >= 'a' && c <= 'f') return c - 'a' + 10;
	if (c >= 'A' && c <= 'F') return c - 'A' + 10;
	return -1;
}

static void reply(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
static void reply(const char *fmt, ...)
{
	va_list ap;

	va_start(ap, fmt);
	vprintf(fmt, ap);
	va_end(ap);
	putchar('\n');
	fflush(stdout);
}

static void cmd_motors(void)
{
	const uint8_t *d = avr->data;
	int lon = d[REG_TCCR0A] >> COM0A1 & 1, ron = d[REG_TCCR0A] >> COM0B1 & 1;
	/* With the compare output disconnected the pin is the PORT bit. */
	int ld = lon ? d[REG_OCR0A] : (d[REG_PORTD] >> LEFT_PWM & 1) * 255;
	int rd = ron ? d[REG_OCR0B] : (d[REG_PORTD] >> RIGHT_PWM & 1) * 255;

	reply("ok %d %d %d %d %d %d", ld, d[REG_PORTD] >> LEFT_DIR & 1, rd,
	      d[REG_PORTD] >> RIGHT_DIR & 1, lon, ron);
}

/* Returns 1 to quit. */
static int handle(char *line, int lockstep)
{
	char *cmd = strtok(line, " \t\r\n"), *a1 = strtok(NULL, " \t\r\n"), *a2 = strtok(NULL, " \t\r\n");

	if (!cmd)
		reply("err empty command");
	else if (!strcmp(cmd, "quit"))
		return 1;
	else if (!strcmp(cmd, "time"))
		reply("ok %llu", (unsigned long long)sim_ns());
	else if (!strcmp(cmd, "motors"))
		cmd_motors();
	else if (!strcmp(cmd, "uart")) {
		size_t n = a1 ? strlen(a1) : 0;

		if (!lockstep) {
			reply("err uart is lock-step only; --pty feeds the UART from the pty");
			return 0;
		}
		if (n % 2 || n / 2 > QCAP - rxq_len) {
			reply("err uart wants an even number of hex digits, at most %zu bytes", QCAP - rxq_len);
			return 0;
		}
		for (size_t i = 0; i < n; i += 2) {
			int hi = hexval(a1[i]), lo = hexval(a1[i + 1]);

			if (hi < 0 || lo < 0) {
				reply("err bad hex at %zu", i);
				return 0;
			}
			rxq[(rxq_head + rxq_len++) % QCAP] = (uint8_t)(hi << 4 | lo);
		}
		feed_uart();
		reply("ok %zu", n / 2);
	} else if (!strcmp(cmd, "run")) {
		char *end;
		double us = a1 ? strtod(a1, &end) : -1;

		if (!lockstep) {
			reply("err run is lock-step only; --pty runs in real time");
			return 0;
		}
		if (!a1 || *end || us < 0) {
			reply("err run wants microseconds >= 0");
			return 0;
		}
		if (step_until(avr->cycle + (avr_cycle_count_t)(us * avr->frequency / 1e6)) < 0) {
			reply("err cpu stopped (state %d) at %llu ns", avr->state, (unsigned long long)sim_ns());
			return 0;
		}
		printf("ok %llu ", (unsigned long long)sim_ns());
		if (!txlen)
			putchar('-');
		for (size_t i = 0; i < txlen; i++)
			printf("%02x", txbuf[i]);
		txlen = 0;
		reply("%s", "");
	} else if (!strcmp(cmd, "pin")) {
		if (!a1 || !a2 || strlen(a1) != 2 || a1[0] < 'A' || a1[0] > 'D' || a1[1] < '0' || a1[1] > '7' ||
		    (strcmp(a2, "0") && strcmp(a2, "1"))) {
			reply("err pin wants <port A-D><bit 0-7> <0|1>");
			return 0;
		}
		avr_irq_t *irq = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(a1[0]), a1[1] - '0');

		if (!irq) {
			reply("err no port %c", a1[0]);
			return 0;
		}
		avr_raise_irq(irq, a2[0] - '0');
		reply("ok");
	} else if (!strcmp(cmd, "resets")) {
		reply("ok %lu", resets);
	} else if (!strcmp(cmd, "jump")) {
		char *end;
		unsigned long addr = a1 ? strtoul(a1, &end, 0) : 0;

		if (!a1 || *end || addr >= avr->flashend || addr % 2)
			reply("err jump wants an even flash byte address < 0x%x", avr->flashend);
		else {
			avr->pc = (avr_flashaddr_t)addr;
			reply("ok");
		}
	} else if (!strcmp(cmd, "peek")) {
		unsigned long addr = a1 ? strtoul(a1, NULL, 0) : 0;

		if (!a1 || addr > avr->ramend)
			reply("err peek wants an address <= 0x%x", avr->ramend);
		else
			reply("ok %d", avr->data[addr]);
	} else
		reply("err unknown command %s", cmd);
	return 0;
}

/* Line reader over fd 0 that never blocks when asked not to (--pty mode). Returns a
 * complete line, NULL if none yet; sets *eof at end of input. */
static char *next_line(int block, int *eof)
{
	static char buf[2 * QCAP + 64];
	static size_t len;
	static char line[sizeof buf];

	for (;;) {
		char *nl = memchr(buf, '\n', len);

		if (nl) {
			size_t n = (size_t)(nl - buf) + 1;

			memcpy(line, buf, n);
			line[n] = 0;
			memmove(buf, buf + n, len - n);
			len -= n;
			return line;
		}
		if (len == sizeof buf - 1)
			len = 0;	/* overlong line: drop it */
		struct pollfd p = { .fd = 0, .events = POLLIN };

		if (poll(&p, 1, block ? -1 : 0) <= 0)
			return NULL;
		ssize_t r = read(0, buf + len, sizeof buf - 1 - len);

		if (r <= 0) {
			if (r < 0 && errno == EINTR)
				continue;
			*eof = 1;
			return NULL;
		}
		len += (size_t)r;
	}
}

/* simavr's loader and uart_pty print to stdout, which carries our protocol: send
 * everything printed during setup to stderr instead. */
static int saved_stdout = -1;

static void stdout_to_stderr(int on)
{
	fflush(stdout);
	if (on) {
		saved_stdout = dup(1);
		dup2(2, 1);
	} else {
		dup2(saved_stdout, 1);
		close(saved_stdout);
	}
}

static void usage(const char *argv0)
{
	fprintf(stderr, "usage: %s [--pty] [--mcu NAME] [--freq HZ] FIRMWARE.elf\n", argv0);
	_exit(2);
}

int main(int argc, char **argv)
{
	static const struct option opts[] = {
		{ "pty", no_argument, NULL, 'p' },
		{ "mcu", required_argument, NULL, 'm' },
		{ "freq", required_argument, NULL, 'f' },
		{ NULL, 0, NULL, 0 },
	};
	int pty_mode = 0, c, eof = 0;
	const char *mcu = NULL;
	unsigned long freq = 0;
	elf_firmware_t fw;

	while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
		if (c == 'p') pty_mode = 1;
		else if (c == 'm') mcu = optarg;
		else if (c == 'f') freq = strtoul(optarg, NULL, 0);
		else usage(argv[0]);
	}
	if (optind != argc - 1)
		usage(argv[0]);
	stdout_to_stderr(1);
	memset(&fw, 0, sizeof fw);
	if (elf_read_firmware(argv[optind], &fw)) {
		fprintf(stderr, "robotsim: cannot read %s\n", argv[optind]);
		_exit(1);
	}
	if (mcu)
		snprintf(fw.mmcu, sizeof fw.mmcu, "%s", mcu);
	if (freq)
		fw.frequency = (uint32_t)freq;
	if (!fw.mmcu[0] || !fw.frequency) {
		fprintf(stderr, "robotsim: ELF has no .mmcu section; give --mcu and --freq\n");
		_exit(1);
	}
	avr = avr_make_mcu_by_name(fw.mmcu);
	if (!avr) {
		fprintf(stderr, "robotsim: simavr knows no core %s\n", fw.mmcu);
		_exit(1);
	}
	avr_init(avr);
	avr_load_firmware(avr, &fw);
	avr->sleep = no_sleep;
	avr->log = LOG_ERROR;

	static uart_pty_t pty;
	if (pty_mode) {
		uart_pty_init(avr, &pty);
		uart_pty_connect(&pty, '0');
	} else {
		avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
					on_uart_out, NULL);
		avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON),
					on_xon, NULL);
		avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF),
					on_xoff, NULL);
		uart_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
	}
	/* The default flags sleep on every empty status poll and echo output to the
	 * console; neither belongs in a test. */
	uint32_t flags = 0;
	avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
	flags &= ~(uint32_t)(AVR_UART_FLAG_POLL_SLEEP | AVR_UART_FLAG_STDIO);
	avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
	stdout_to_stderr(0);

	if (!pty_mode) {
		char *line;

		while ((line = next_line(1, &eof)) != NULL)
			if (handle(line, 1))
				break;
		fflush(stdout);
		_exit(0);
	}

	reply("pty %s", pty.pty.slavename);
	struct timespec t0;
	clock_gettime(CLOCK_MONOTONIC, &t0);
	uint64_t sim0 = sim_ns();
	for (;;) {
		char *line;

		while (!eof && (line = next_line(0, &eof)) != NULL)
			if (handle(line, 0))
				_exit(0);	/* uart_pty_stop can hang joining its thread */
		if (eof)
			_exit(0);
		/* 1 ms slices, then wait for the wall clock to catch up. */
		if (step_until(avr->cycle + avr->frequency / 1000) < 0) {
			fprintf(stderr, "robotsim: cpu stopped (state %d)\n", avr->state);
			_exit(1);
		}
		struct timespec now;
		clock_gettime(CLOCK_MONOTONIC, &now);
		int64_t wall = (int64_t)(now.tv_sec - t0.tv_sec) * 1000000000LL + (now.tv_nsec - t0.tv_nsec);
		int64_t ahead = (int64_t)(sim_ns() - sim0) - wall;
		if (ahead > 0) {
			struct timespec d = { .tv_sec = ahead / 1000000000LL, .tv_nsec = ahead % 1000000000LL };
			nanosleep(&d, NULL);
		}
	}
}
