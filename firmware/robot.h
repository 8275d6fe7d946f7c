/* The robot's behaviour without its hardware: frame handling, command timeout,
 * Table 1 reflex, motor mapping and the status report. Portable C, compiled for the
 * AVR (main.c supplies registers and interrupts) and for host tests (host/shim.c).
 *
 * Who decides the wheels, in order:
 *   1. no valid command for PROTO_COMMAND_TIMEOUT_MS (or none yet) -> stop;
 *      the reflex does not move a robot whose host has gone silent;
 *   2. any sensor active -> Table 1 action (reflex);
 *   3. otherwise the host's last command.
 */
#ifndef ROBOT_H
#define ROBOT_H

#include <stdint.h>
#include "protocol.h"
#include "xbee.h"

struct motor_out {
	uint8_t duty;      /* 0..PROTO_PWM_MAX; 0 means driver output fully off */
	uint8_t reverse;   /* 1: wheel turns backward */
};

struct robot {
	struct xbee_parser rx;
	int16_t cmd_left, cmd_right;   /* mm/s, host command */
	uint16_t last_seq;
	uint16_t last_cmd_ms;
	uint16_t bad_checksum, bad_length, bad_type;
	uint8_t id;
	uint8_t timed_out;             /* 1 until the first command, and after a timeout */
	uint8_t sensors;               /* PROTO_SENSOR_* bits, 1 = obstacle */
	uint8_t boot_flags;            /* PROTO_STATUS_FLAG_WATCHDOG_RESET or 0 */
};

/* What robot_rx_byte did, so the caller knows to refresh the motors. */
enum { ROBOT_RX_NOTHING = 0, ROBOT_RX_APPLIED, ROBOT_RX_REJECTED };

void robot_init(struct robot *r, uint8_t id, uint8_t boot_flags);
uint8_t robot_rx_byte(struct robot *r, uint8_t byte, uint16_t now_ms);
/* Returns 1 when this call timed the command out (motors must be refreshed). */
uint8_t robot_tick(struct robot *r, uint16_t now_ms);
void robot_set_sensors(struct robot *r, uint8_t bits);
uint8_t robot_reflex_active(const struct robot *r);
void robot_output(const struct robot *r, struct motor_out *left, struct motor_out *right);
/* Speed (mm/s, signed) to duty and direction; saturates at PROTO_V_MAX_MM_S. */
void robot_speed_to_motor(int16_t mm_s, struct motor_out *m);
/* Table 1 row for `bits` (1..7); bits 0 gives 0, 0. */
void robot_reflex_speeds(uint8_t bits, int16_t *left, int16_t *right);

/* Whole escaped 0x10 frame carrying the status payload. */
#define ROBOT_STATUS_FRAME_MAX (2 * (PROTO_TX_REQUEST_DATA_OFFSET + PROTO_STATUS_LEN) + 5)
uint8_t robot_status_frame(const struct robot *r, uint8_t *out);

#endif
