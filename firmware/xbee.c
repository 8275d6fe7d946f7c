#include "xbee.h"

enum { S_IDLE, S_LEN_HI, S_LEN_LO, S_DATA, S_CHECKSUM };

void xbee_parser_init(struct xbee_parser *p)
{
	p->state = S_IDLE;
	p->escaped = 0;
}

uint8_t xbee_feed(struct xbee_parser *p, uint8_t byte)
{
	if (byte == PROTO_FRAME_START) {
		/* An unescaped 0x7E always starts a frame, so a frame cut short by it is
		 * reported and the parser resyncs here rather than swallowing the next frame. */
		uint8_t cut = p->state != S_IDLE;
		p->state = S_LEN_HI;
		p->escaped = 0;
		return cut ? XBEE_BAD_LENGTH : XBEE_NONE;
	}
	if (p->state == S_IDLE)
		return XBEE_NONE;	/* noise between frames */
	if (byte == PROTO_FRAME_ESCAPE) {
		p->escaped = 1;
		return XBEE_NONE;
	}
	if (p->escaped) {
		byte ^= PROTO_FRAME_ESCAPE_XOR;
		p->escaped = 0;
	}
	switch (p->state) {
	case S_LEN_HI:
		/* A high byte > 0 already means more than we buffer; keep it to reject at LEN_LO. */
		p->len = byte ? 0xFF : 0;
		p->state = S_LEN_LO;
		return XBEE_NONE;
	case S_LEN_LO:
		if (p->len == 0xFF || byte == 0 || byte > PROTO_FRAME_MAX_DATA) {
			p->state = S_IDLE;
			return XBEE_BAD_LENGTH;
		}
		p->len = byte;
		p->pos = 0;
		p->sum = 0;
		p->state = S_DATA;
		return XBEE_NONE;
	case S_DATA:
		p->buf[p->pos++] = byte;
		p->sum += byte;
		if (p->pos == p->len)
			p->state = S_CHECKSUM;
		return XBEE_NONE;
	default: /* S_CHECKSUM */
		p->state = S_IDLE;
		return (uint8_t)(p->sum + byte) == 0xFF ? XBEE_FRAME : XBEE_BAD_CHECKSUM;
	}
}

static uint8_t put_escaped(uint8_t *out, uint8_t n, uint8_t byte)
{
	if (byte == PROTO_FRAME_START || byte == PROTO_FRAME_ESCAPE ||
	    byte == PROTO_FRAME_XON || byte == PROTO_FRAME_XOFF) {
		out[n++] = PROTO_FRAME_ESCAPE;
		byte ^= PROTO_FRAME_ESCAPE_XOR;
	}
	out[n++] = byte;
	return n;
}

uint8_t xbee_encode(const uint8_t *data, uint8_t len, uint8_t *out)
{
	uint8_t n = 0, sum = 0;

	out[n++] = PROTO_FRAME_START;
	n = put_escaped(out, n, 0);
	n = put_escaped(out, n, len);
	for (uint8_t i = 0; i < len; i++) {
		sum += data[i];
		n = put_escaped(out, n, data[i]);
	}
	return put_escaped(out, n, 0xFF - sum);
}
