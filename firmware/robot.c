#include "robot.h"

/* int8 halves the table's RAM on the AVR (const data lives in SRAM there). */
static const int8_t reflex_table[8][2] = PROTO_REFLEX_TABLE_INIT;

static uint16_t get_u16(const uint8_t *p)
{
	return (uint16_t)(p[0] | (uint16_t)p[1] << 8);
}

static void put_u16(uint8_t *p, uint16_t v)
{
	p[0] = (uint8_t)v;
	p[1] = (uint8_t)(v >> 8);
}

void robot_init(struct robot *r, uint8_t id, uint8_t boot_flags)
{
	xbee_parser_init(&r->rx);
	r->cmd_left = r->cmd_right = 0;
	r->last_seq = 0;
	r->last_cmd_ms = 0;
	r->bad_checksum = r->bad_length = r->bad_type = 0;
	r->id = id;
	r->timed_out = 1;
	r->sensors = 0;
	r->boot_flags = boot_flags;
}

static void apply(struct robot *r, uint16_t seq, int16_t left, int16_t right, uint16_t now_ms)
{
	r->cmd_left = left;
	r->cmd_right = right;
	r->last_seq = seq;
	r->last_cmd_ms = now_ms;
	r->timed_out = 0;
}

/* Validates the RF payload completely before touching any state: a frame is
 * either applied whole or only counted. */
static uint8_t handle_payload(struct robot *r, const uint8_t *d, uint8_t n, uint16_t now_ms)
{
	if (d[0] == PROTO_PAYLOAD_CMD) {
		if (n != PROTO_CMD_LEN) {
			r->bad_length++;
			return ROBOT_RX_REJECTED;
		}
		apply(r, get_u16(d + PROTO_CMD_SEQ_OFFSET), (int16_t)get_u16(d + PROTO_CMD_LEFT_OFFSET),
		      (int16_t)get_u16(d + PROTO_CMD_RIGHT_OFFSET), now_ms);
		return ROBOT_RX_APPLIED;
	}
	if (d[0] == PROTO_PAYLOAD_CMD_PACKED) {
		uint8_t count = n >= PROTO_PACKED_HEADER_LEN ? d[PROTO_PACKED_COUNT_OFFSET] : 0;
		if (count == 0 || n != PROTO_PACKED_HEADER_LEN + PROTO_PACKED_SLOT_LEN * count) {
			r->bad_length++;
			return ROBOT_RX_REJECTED;
		}
		uint8_t first = d[PROTO_PACKED_FIRST_OFFSET];
		if (r->id < first || r->id - first >= count)
			return ROBOT_RX_NOTHING;	/* a good frame, just not for us */
		uint8_t k = (uint8_t)(r->id - first);
		const uint8_t *slot = d + PROTO_PACKED_HEADER_LEN + PROTO_PACKED_SLOT_LEN * k;
		apply(r, get_u16(d + PROTO_PACKED_SEQ_OFFSET), (int8_t)slot[0], (int8_t)slot[1], now_ms);
		return ROBOT_RX_APPLIED;
	}
	r->bad_type++;
	return ROBOT_RX_REJECTED;
}

static uint8_t handle_frame(struct robot *r, const uint8_t *f, uint8_t n, uint16_t now_ms)
{
	uint8_t off;

	switch (f[0]) {
	case PROTO_FRAME_RX_PACKET: off = PROTO_RX_PACKET_DATA_OFFSET; break;
	case PROTO_FRAME_RX_64:     off = PROTO_RX_64_DATA_OFFSET; break;
	case PROTO_FRAME_RX_16:     off = PROTO_RX_16_DATA_OFFSET; break;
	default:
		r->bad_type++;
		return ROBOT_RX_REJECTED;
	}
	if (n <= off || n - off > PROTO_MAX_RF_PAYLOAD) {
		r->bad_length++;
		return ROBOT_RX_REJECTED;
	}
	return handle_payload(r, f + off, (uint8_t)(n - off), now_ms);
}

uint8_t robot_rx_byte(struct robot *r, uint8_t byte, uint16_t now_ms)
{
	switch (xbee_feed(&r->rx, byte)) {
	case XBEE_FRAME:
		return handle_frame(r, r->rx.buf, r->rx.len, now_ms);
	case XBEE_BAD_CHECKSUM:
		r->bad_checksum++;
		return ROBOT_RX_REJECTED;
	case XBEE_BAD_LENGTH:
		r->bad_length++;
		return ROBOT_RX_REJECTED;
	default:
		return ROBOT_RX_NOTHING;
	}
}

uint8_t robot_tick(struct robot *r, uint16_t now_ms)
{
	/* Unsigned difference survives the 65 s wrap of the ms counter. */
	if (!r->timed_out && (uint16_t)(now_ms - r->last_cmd_ms) >= PROTO_COMMAND_TIMEOUT_MS) {
		r->timed_out = 1;
		return 1;
	}
	return 0;
}

void robot_set_sensors(struct robot *r, uint8_t bits)
{
	r->sensors = bits & PROTO_SENSOR_MASK;
}

uint8_t robot_reflex_active(const struct robot *r)
{
	return r->sensors && !r->timed_out;
}

void robot_reflex_speeds(uint8_t bits, int16_t *left, int16_t *right)
{
	bits &= PROTO_SENSOR_MASK;
	*left = reflex_table[bits][0];
	*right = reflex_table[bits][1];
}

void robot_speed_to_motor(int16_t mm_s, struct motor_out *m)
{
	uint16_t mag;

	m->reverse = mm_s < 0;
	mag = (uint16_t)(mm_s < 0 ? -(int32_t)mm_s : mm_s);
	if (mag > PROTO_V_MAX_MM_S)
		mag = PROTO_V_MAX_MM_S;
	/* Rounded like gateway.payload.mm_s_to_duty; 94 * 255 fits in 16 bits. */
	m->duty = (uint8_t)((mag * PROTO_PWM_MAX + PROTO_V_MAX_MM_S / 2) / PROTO_V_MAX_MM_S);
	if (m->duty == 0)
		m->reverse = 0;
}

void robot_output(const struct robot *r, struct motor_out *left, struct motor_out *right)
{
	int16_t l = 0, rr = 0;

	if (robot_reflex_active(r)) {
		robot_reflex_speeds(r->sensors, &l, &rr);
	} else if (!r->timed_out) {
		l = r->cmd_left;
		rr = r->cmd_right;
	}
	robot_speed_to_motor(l, left);
	robot_speed_to_motor(rr, right);
}

uint8_t robot_status_frame(const struct robot *r, uint8_t *out)
{
	uint8_t f[PROTO_TX_REQUEST_DATA_OFFSET + PROTO_STATUS_LEN] = {0};
	uint8_t *p = f + PROTO_TX_REQUEST_DATA_OFFSET;

	/* 0x10, frame id 0 (no Transmit Status wanted), dest64 0 = coordinator,
	 * dest16 0xFFFE, radius 0, options 0: the zeros come from the initializer. */
	f[0] = PROTO_FRAME_TX_REQUEST;
	f[10] = PROTO_TX_DEST16_UNKNOWN >> 8;	/* XBee addresses are big endian */
	f[11] = PROTO_TX_DEST16_UNKNOWN & 0xFF;
	p[0] = PROTO_PAYLOAD_STATUS;
	p[PROTO_STATUS_ID_OFFSET] = r->id;
	p[PROTO_STATUS_SENSORS_OFFSET] = r->sensors;
	p[PROTO_STATUS_FLAGS_OFFSET] = (uint8_t)((robot_reflex_active(r) ? PROTO_STATUS_FLAG_REFLEX : 0) |
						 (r->timed_out ? PROTO_STATUS_FLAG_TIMEOUT : 0) | r->boot_flags);
	put_u16(p + PROTO_STATUS_SEQ_OFFSET, r->last_seq);
	put_u16(p + PROTO_STATUS_BAD_CHECKSUM_OFFSET, r->bad_checksum);
	put_u16(p + PROTO_STATUS_BAD_LENGTH_OFFSET, r->bad_length);
	put_u16(p + PROTO_STATUS_BAD_TYPE_OFFSET, r->bad_type);
	return xbee_encode(f, sizeof f, out);
}
