/* Byte-stream framing (RS-232, USB CDC, ptys): COBS(packet || CRC-32 LE) || 0x00.
 * The decoder is fed bytes as they come (from an interrupt's ring buffer)
 * and never blocks; a damaged frame is dropped at the next 0x00 and counted. */
#ifndef SAA_HIL_SERIAL_H
#define SAA_HIL_SERIAL_H

#include "saa_hil/packets.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The longest frame body a valid packet gives (COBS of packet + CRC), and with its 0x00. */
#define SAA_MAX_FRAME_BODY 69u
#define SAA_MAX_FRAME_LEN (SAA_MAX_FRAME_BODY + 1u)

/* CRC-32/ISO-HDLC (zlib's) and CRC-16/CCITT-FALSE. */
uint32_t saa_crc32(const uint8_t *data, size_t n);
uint16_t saa_crc16(const uint8_t *data, size_t n);

/* Encodes a packet's n bytes into out (cap >= SAA_MAX_FRAME_LEN): the frame
 * with its trailing 0x00. Returns the length, or SAA_ERR_SPACE. */
int saa_serial_frame(const uint8_t *packet, size_t n, uint8_t *out, size_t cap);

typedef struct {
    uint8_t buf[SAA_MAX_FRAME_BODY];
    size_t len;
    int overflow;         /* the current run is longer than any frame */
    uint32_t frames_ok;   /* packets delivered */
    uint32_t frames_bad;  /* frames dropped: COBS, CRC, length, type, version */
} saa_serial_decoder;

void saa_serial_init(saa_serial_decoder *d);

/* Feeds one byte; returns 1 and fills *p when it completed a valid packet,
 * 0 otherwise (a bad frame is counted in frames_bad). */
int saa_serial_push(saa_serial_decoder *d, uint8_t byte, saa_packet *p);

#ifdef __cplusplus
}
#endif
#endif
