/* P-2 robot firmware, ATmega88P at 20 MHz: the hardware half. Behaviour lives in
 * robot.c; this file owns registers, interrupts and the byte queues.
 *
 * Pin map (see README.md):
 *   PD0 RXD  <- XBee DOUT        PD6 OC0A -> left motor PWM    PD7 -> left DIR
 *   PD1 TXD  -> XBee DIN         PD5 OC0B -> right motor PWM   PD4 -> right DIR
 *   PC0 <- left sensor, PC1 <- front, PC2 <- right  (Sharp GP2Y0D805Z0F, active low)
 *
 * Interrupts: PCINT1 (sensor edge -> reflex, immediately), TIMER1_COMPA (1 ms tick),
 * USART_RX (into rx queue), USART_UDRE (drains tx queue).
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>
#include <avr/wdt.h>
#include <util/atomic.h>
#include <util/setbaud.h>

#include "robot.h"

#ifdef HAVE_MMCU
/* Tells simavr the core and clock; lives in .mmcu, which the HEX image leaves out. */
#include "avr_mcu_section.h"
AVR_MCU(F_CPU, "atmega88p");
#endif

#ifndef ROBOT_ID
#define ROBOT_ID 0
#endif

#define LEFT_DIR   PD7
#define RIGHT_DIR  PD4
#define LEFT_PWM   PD6
#define RIGHT_PWM  PD5
#define SENSOR_PINS (_BV(PC0) | _BV(PC1) | _BV(PC2))

/* Queues indexed by uint8_t with a power-of-two size, so head/tail wrap for free
 * and a single-byte index is read atomically by the other side. */
#define QSIZE 64
#define QMASK (QSIZE - 1)
static volatile uint8_t rx_q[QSIZE], rx_head, rx_tail;
static volatile uint8_t tx_q[QSIZE], tx_head, tx_tail;

static struct robot robot;
static volatile uint16_t ms_now;
static volatile uint8_t report_due;
static uint8_t mcusr_at_boot __attribute__((section(".noinit")));

/* The watchdog stays armed across its own reset with the shortest timeout: turn it
 * off before C startup could run long enough to trip it again. */
__attribute__((naked, used, section(".init3"))) static void early_boot(void)
{
	mcusr_at_boot = MCUSR;
	MCUSR = 0;
	wdt_disable();
}

static void pwm_set(uint8_t com_bit, volatile uint8_t *ocr, uint8_t pin, uint8_t duty)
{
	if (duty == 0) {
		/* Fast PWM with OCR0x = 0 still pulses for 1/256 of a period: disconnect
		 * the compare output so the port's 0 holds the pin low. */
		TCCR0A &= (uint8_t)~_BV(com_bit);
		PORTD &= (uint8_t)~_BV(pin);
	} else {
		*ocr = duty;	/* 255 = always high in fast PWM: true full speed */
		TCCR0A |= _BV(com_bit);
	}
}

/* Called with interrupts off (from ISRs or inside ATOMIC_BLOCK). */
static void motors_update(void)
{
	struct motor_out l, r;

	robot_output(&robot, &l, &r);
	if (l.reverse) PORTD |= _BV(LEFT_DIR); else PORTD &= (uint8_t)~_BV(LEFT_DIR);
	if (r.reverse) PORTD |= _BV(RIGHT_DIR); else PORTD &= (uint8_t)~_BV(RIGHT_DIR);
	pwm_set(COM0A1, &OCR0A, LEFT_PWM, l.duty);
	pwm_set(COM0B1, &OCR0B, RIGHT_PWM, r.duty);
}

/* Active-low pins to protocol bits: PC0 left -> bit 2, PC1 front -> bit 1, PC2 right -> bit 0. */
static uint8_t read_sensors(void)
{
	uint8_t pins = (uint8_t)~PINC;

	return (uint8_t)((pins & _BV(PC0) ? PROTO_SENSOR_LEFT : 0) |
			 (pins & _BV(PC1) ? PROTO_SENSOR_FRONT : 0) |
			 (pins & _BV(PC2) ? PROTO_SENSOR_RIGHT : 0));
}

/* Table 1 as an interrupt (paper Sect. 3.4 step 2): the wheels change within a few
 * microseconds of the edge, whatever the main loop is doing. */
ISR(PCINT1_vect)
{
	uint8_t bits = read_sensors();

	if (bits != robot.sensors) {
		robot_set_sensors(&robot, bits);
		motors_update();
		report_due = 1;
	}
}

ISR(TIMER1_COMPA_vect)
{
	ms_now++;
}

ISR(USART_RX_vect)
{
	uint8_t byte = UDR0;
	uint8_t next = (uint8_t)((rx_head + 1) & QMASK);

	if (next != rx_tail) {	/* full: drop; the frame then fails its checksum */
		rx_q[rx_head] = byte;
		rx_head = next;
	}
}

ISR(USART_UDRE_vect)
{
	if (tx_tail == tx_head) {
		UCSR0B &= (uint8_t)~_BV(UDRIE0);
		return;
	}
	UDR0 = tx_q[tx_tail];
	tx_tail = (uint8_t)((tx_tail + 1) & QMASK);
}

static void tx_send(const uint8_t *buf, uint8_t n)
{
	/* Only called with the queue empty, and a status frame (< 60 bytes) fits. */
	for (uint8_t i = 0; i < n; i++) {
		tx_q[tx_head] = buf[i];
		tx_head = (uint8_t)((tx_head + 1) & QMASK);
	}
	UCSR0B |= _BV(UDRIE0);
}

static uint16_t millis(void)
{
	uint16_t t;

	ATOMIC_BLOCK(ATOMIC_FORCEON) t = ms_now;
	return t;
}

static void hw_init(void)
{
	DDRD = _BV(LEFT_DIR) | _BV(RIGHT_DIR) | _BV(LEFT_PWM) | _BV(RIGHT_PWM) | _BV(PD1);
	PORTD = _BV(PD0);		/* pull-up on RXD keeps a floating radio line idle */
	PORTC = SENSOR_PINS;		/* pull-ups: a missing sensor reads "clear" */

	/* Timer0 fast PWM, clk/8: 20 MHz / 8 / 256 = 9.8 kHz, above the motor's audible whine. */
	TCCR0A = _BV(WGM01) | _BV(WGM00);
	TCCR0B = _BV(CS01);

	/* Timer1 CTC, clk/8, 2500 counts = exactly 1 ms. */
	TCCR1B = _BV(WGM12) | _BV(CS11);
	OCR1A = F_CPU / 8 / 1000 - 1;
	TIMSK1 = _BV(OCIE1A);

	UBRR0 = UBRR_VALUE;
#if USE_2X
	UCSR0A = _BV(U2X0);
#endif
	UCSR0B = _BV(RXCIE0) | _BV(RXEN0) | _BV(TXEN0);
	UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);	/* 8N1 */

	PCMSK1 = SENSOR_PINS;
	PCICR = _BV(PCIE1);
}

int main(void)
{
	uint8_t frame[ROBOT_STATUS_FRAME_MAX];
	uint16_t last_report;

	hw_init();
	robot_init(&robot, ROBOT_ID, mcusr_at_boot & _BV(WDRF) ? PROTO_STATUS_FLAG_WATCHDOG_RESET : 0);
	robot_set_sensors(&robot, read_sensors());
	motors_update();
	/* 60 ms: the loop passes at least every 1 ms tick; a hang stops the motors
	 * (reset state) long before the host's 200 ms command timeout would. */
	wdt_enable(WDTO_60MS);
	set_sleep_mode(SLEEP_MODE_IDLE);
	sei();
	report_due = 1;
	last_report = millis();

	for (;;) {
		uint16_t now = millis();

		wdt_reset();
		while (rx_tail != rx_head) {
			uint8_t byte = rx_q[rx_tail];

			rx_tail = (uint8_t)((rx_tail + 1) & QMASK);
			ATOMIC_BLOCK(ATOMIC_FORCEON) {
				if (robot_rx_byte(&robot, byte, now) == ROBOT_RX_APPLIED)
					motors_update();
			}
		}
		ATOMIC_BLOCK(ATOMIC_FORCEON) {
			if (robot_tick(&robot, now)) {
				motors_update();
				report_due = 1;
			}
		}
		if ((report_due || (uint16_t)(now - last_report) >= PROTO_STATUS_PERIOD_MS) &&
		    tx_tail == tx_head) {
			uint8_t n;

			ATOMIC_BLOCK(ATOMIC_FORCEON) {
				report_due = 0;
				n = robot_status_frame(&robot, frame);
			}
			tx_send(frame, n);
			last_report = now;
		}
		/* Sleep until the next interrupt unless work arrived meanwhile; sei takes
		 * effect after the following instruction, so no wake-up is lost. */
		cli();
		if (rx_tail == rx_head && !(report_due && tx_tail == tx_head)) {
			sleep_enable();
			sei();
			sleep_cpu();
			sleep_disable();
		}
		sei();
	}
}
