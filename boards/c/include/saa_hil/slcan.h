/* SLCAN (Lawicel ASCII over a USB-CAN adapter's serial port), classic CAN:
 * extended frames as `T` + 8 hex id + DLC + data + CR. */
#ifndef SAA_HIL_SLCAN_H
#define SAA_HIL_SLCAN_H

#include "saa_hil/can.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The longest line: T, 8 id digits, DLC, 16 data digits, CR. */
#define SAA_SLCAN_MAX_LINE 27u

/* Writes the frame's line (with its CR) into out; the length, or SAA_ERR_SPACE. */
int saa_slcan_encode(const saa_can_frame *f, char *out, size_t cap);

typedef struct {
    char line[SAA_SLCAN_MAX_LINE + 1];
    size_t len;
    int overflow;
    uint32_t lines_bad; /* not a frame we read (too long, bad hex, bad DLC) */
} saa_slcan_decoder;

void saa_slcan_init(saa_slcan_decoder *d);

/* Feeds one byte; returns 1 and fills *f when a CR ended a frame line, 2
 * when it ended a setup command (`C`, `S8`, `O`, ...: an adapter answers
 * CR), 0 otherwise (a bare CR, a bad line: counted in lines_bad). */
int saa_slcan_push(saa_slcan_decoder *d, uint8_t byte, saa_can_frame *f);

#ifdef __cplusplus
}
#endif
#endif
