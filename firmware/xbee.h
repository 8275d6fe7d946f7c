/* XBee API mode 2 (escaped) framing, portable: compiled for the AVR and for host tests.
 *
 *   0x7E | len hi | len lo | frame data (len bytes) | checksum
 *   checksum = 0xFF - (sum of frame data & 0xFF); 0x7E 0x7D 0x11 0x13 after the
 *   start byte travel as 0x7D, byte ^ 0x20; length and checksum count unescaped bytes.
 */
#ifndef XBEE_H
#define XBEE_H

#include <stdint.h>
#include "protocol.h"

enum xbee_event {
	XBEE_NONE = 0,         /* byte consumed, nothing complete */
	XBEE_FRAME,            /* p->buf[0 .. p->len) holds a checksummed frame */
	XBEE_BAD_CHECKSUM,
	XBEE_BAD_LENGTH,       /* 0, over PROTO_FRAME_MAX_DATA, or cut short by a new 0x7E */
};

struct xbee_parser {
	uint8_t state;
	uint8_t escaped;
	uint8_t sum;
	uint8_t len;           /* fits: PROTO_FRAME_MAX_DATA < 256 */
	uint8_t pos;
	uint8_t buf[PROTO_FRAME_MAX_DATA];
};

void xbee_parser_init(struct xbee_parser *p);
/* One received byte in; at most one event out. The buffer stays valid until the next call. */
uint8_t xbee_feed(struct xbee_parser *p, uint8_t byte);

/* Frames `data` (unescaped frame data) into `out`, escaping as API mode 2 requires.
 * `out` needs 2 * len + 5 bytes at worst; returns the number of bytes written. */
uint8_t xbee_encode(const uint8_t *data, uint8_t len, uint8_t *out);

#endif
