/* ctypes face of the portable core for the host tests (tests/firmware/test_core.py):
 * one robot instance, plain integer arguments, no structs across the boundary. */
#include <stddef.h>
#include "../robot.h"

static struct robot r;

void shim_init(uint8_t id) { robot_init(&r, id, 0); }

/* Feeds n bytes at time now_ms; returns how many frames were applied. After each
 * byte the motors are recomputed and the largest duty seen is kept in *max_duty,
 * so a test can prove that no intermediate state ever drove a wheel. */
int shim_feed(const uint8_t *data, size_t n, uint16_t now_ms, uint8_t *max_duty)
{
	int applied = 0;
	struct motor_out a, b;

	for (size_t i = 0; i < n; i++) {
		applied += robot_rx_byte(&r, data[i], now_ms) == ROBOT_RX_APPLIED;
		robot_output(&r, &a, &b);
		if (a.duty > *max_duty) *max_duty = a.duty;
		if (b.duty > *max_duty) *max_duty = b.duty;
	}
	return applied;
}

int shim_tick(uint16_t now_ms) { return robot_tick(&r, now_ms); }
void shim_set_sensors(uint8_t bits) { robot_set_sensors(&r, bits); }
int shim_reflex_active(void) { return robot_reflex_active(&r); }

/* out: left duty, left reverse, right duty, right reverse */
void shim_motors(uint8_t out[4])
{
	struct motor_out a, b;

	robot_output(&r, &a, &b);
	out[0] = a.duty; out[1] = a.reverse; out[2] = b.duty; out[3] = b.reverse;
}

void shim_speed_to_motor(int16_t mm_s, uint8_t out[2])
{
	struct motor_out m;

	robot_speed_to_motor(mm_s, &m);
	out[0] = m.duty; out[1] = m.reverse;
}

void shim_reflex_speeds(uint8_t bits, int16_t out[2]) { robot_reflex_speeds(bits, &out[0], &out[1]); }

/* out: last_seq, bad_checksum, bad_length, bad_type, timed_out, cmd_left, cmd_right */
void shim_state(int32_t out[7])
{
	out[0] = r.last_seq; out[1] = r.bad_checksum; out[2] = r.bad_length; out[3] = r.bad_type;
	out[4] = r.timed_out; out[5] = r.cmd_left; out[6] = r.cmd_right;
}

size_t shim_status_frame(uint8_t *out) { return robot_status_frame(&r, out); }
size_t shim_status_frame_max(void) { return ROBOT_STATUS_FRAME_MAX; }

size_t shim_encode(const uint8_t *data, uint8_t len, uint8_t *out) { return xbee_encode(data, len, out); }
