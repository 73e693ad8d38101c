#include "saa_hil/serial.h"

uint32_t saa_crc32(const uint8_t *data, size_t n) {
    uint32_t crc = 0xFFFFFFFFu;
    size_t i;
    int b;
    for (i = 0; i < n; i++) {
        crc ^= data[i];
        for (b = 0; b < 8; b++) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
    }
    return crc ^ 0xFFFFFFFFu;
}

uint16_t saa_crc16(const uint8_t *data, size_t n) {
    uint16_t crc = 0xFFFFu;
    size_t i;
    int b;
    for (i = 0; i < n; i++) {
        crc ^= (uint16_t)(data[i] << 8);
        for (b = 0; b < 8; b++) crc = (uint16_t)((crc & 0x8000u) ? ((unsigned)crc << 1) ^ 0x1021u : (unsigned)crc << 1);
    }
    return crc;
}

int saa_serial_frame(const uint8_t *packet, size_t n, uint8_t *out, size_t cap) {
    uint8_t raw[SAA_MAX_PACKET_LEN + 4];
    uint32_t crc;
    size_t i, code_at = 0, o = 1;
    uint8_t code = 1;
    if (n > SAA_MAX_PACKET_LEN || cap < n + 4 + (n + 4) / 254 + 2) return SAA_ERR_SPACE;
    for (i = 0; i < n; i++) raw[i] = packet[i];
    crc = saa_crc32(packet, n);
    for (i = 0; i < 4; i++) raw[n + i] = (uint8_t)(crc >> (8 * i));
    /* COBS: each block starts with the distance to the next zero. */
    for (i = 0; i < n + 4; i++) {
        if (raw[i] == 0) {
            out[code_at] = code;
            code_at = o++;
            code = 1;
        } else {
            out[o++] = raw[i];
            if (++code == 0xFF) {
                out[code_at] = code;
                code_at = o++;
                code = 1;
            }
        }
    }
    out[code_at] = code;
    out[o++] = 0;
    return (int)o;
}

void saa_serial_init(saa_serial_decoder *d) {
    d->len = 0;
    d->overflow = 0;
    d->frames_ok = 0;
    d->frames_bad = 0;
}

/* Un-COBS buf[0..n) in place into out; the decoded length, or -1. */
static int cobs_decode(const uint8_t *in, size_t n, uint8_t *out) {
    size_t i = 0, o = 0;
    while (i < n) {
        uint8_t code = in[i++];
        size_t k;
        if (code == 0 || i + code - 1 > n) return -1;
        for (k = 1; k < code; k++) out[o++] = in[i++];
        if (code != 0xFF && i < n) out[o++] = 0;
    }
    return (int)o;
}

static int finish(saa_serial_decoder *d, saa_packet *p) {
    uint8_t raw[SAA_MAX_FRAME_BODY];
    int n;
    uint32_t crc;
    if (d->len == 0) return 0; /* back-to-back zeros: the start-of-stream zero */
    n = cobs_decode(d->buf, d->len, raw);
    d->len = 0;
    if (n < 4 + (int)SAA_HEADER_LEN) goto bad;
    crc = (uint32_t)raw[n - 4] | (uint32_t)raw[n - 3] << 8 | (uint32_t)raw[n - 2] << 16 | (uint32_t)raw[n - 1] << 24;
    if (crc != saa_crc32(raw, (size_t)n - 4)) goto bad;
    if (saa_decode(raw, (size_t)n - 4, p) != SAA_OK) goto bad;
    d->frames_ok++;
    return 1;
bad:
    d->frames_bad++;
    return 0;
}

int saa_serial_push(saa_serial_decoder *d, uint8_t byte, saa_packet *p) {
    if (byte == 0) {
        if (d->overflow) {
            d->overflow = 0;
            d->len = 0;
            d->frames_bad++;
            return 0;
        }
        return finish(d, p);
    }
    if (d->overflow) return 0;
    if (d->len == sizeof(d->buf)) {
        d->overflow = 1;
        return 0;
    }
    d->buf[d->len++] = byte;
    return 0;
}
