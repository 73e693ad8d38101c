#include "saa_hil/slcan.h"

#include <string.h>

static const char HEX[] = "0123456789ABCDEF";

int saa_slcan_encode(const saa_can_frame *f, char *out, size_t cap) {
    size_t dlc = f->len > 8 ? 8 : f->len, i, o = 0;
    int k;
    if (cap < 11 + 2 * dlc) return SAA_ERR_SPACE;
    out[o++] = 'T';
    for (k = 7; k >= 0; k--) out[o++] = HEX[(f->id >> (4 * k)) & 0xFu];
    out[o++] = (char)('0' + dlc);
    for (i = 0; i < dlc; i++) {
        out[o++] = HEX[f->data[i] >> 4];
        out[o++] = HEX[f->data[i] & 0xFu];
    }
    out[o++] = '\r';
    return (int)o;
}

void saa_slcan_init(saa_slcan_decoder *d) {
    memset(d, 0, sizeof(*d));
}

static int hex_digit(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    return -1;
}

static int parse(const char *s, size_t n, saa_can_frame *f) {
    size_t i, dlc;
    uint32_t id = 0;
    if (n < 10 || s[0] != 'T') return 0;
    for (i = 1; i <= 8; i++) {
        int d = hex_digit(s[i]);
        if (d < 0) return -1;
        id = id << 4 | (uint32_t)d;
    }
    if (s[9] < '0' || s[9] > '8') return -1;
    dlc = (size_t)(s[9] - '0');
    if (n != 10 + 2 * dlc || id > 0x1FFFFFFFu) return -1;
    memset(f->data, 0, sizeof(f->data));
    for (i = 0; i < dlc; i++) {
        int hi = hex_digit(s[10 + 2 * i]), lo = hex_digit(s[11 + 2 * i]);
        if (hi < 0 || lo < 0) return -1;
        f->data[i] = (uint8_t)(hi << 4 | lo);
    }
    f->id = id;
    f->len = (uint8_t)dlc;
    return 1;
}

int saa_slcan_push(saa_slcan_decoder *d, uint8_t byte, saa_can_frame *f) {
    int r;
    if (byte == '\r' || byte == '\n') {
        size_t n = d->len;
        int over = d->overflow;
        d->len = 0;
        d->overflow = 0;
        if (over) {
            d->lines_bad++;
            return 0;
        }
        if (n == 0) return 0;              /* an adapter's acknowledgement */
        if (d->line[0] != 'T') return 2;   /* a setup command (C, S8, O, V...): adapters answer CR */
        r = parse(d->line, n, f);
        if (r < 0) d->lines_bad++;
        return r > 0 ? 1 : 0;
    }
    if (d->len >= SAA_SLCAN_MAX_LINE) {
        d->overflow = 1;
        return 0;
    }
    d->line[d->len++] = (char)byte;
    return 0;
}
