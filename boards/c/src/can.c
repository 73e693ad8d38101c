#include "saa_hil/can.h"

#include "saa_hil/serial.h"

#include <string.h>

#define SOT 0x80u
#define EOT 0x40u
#define TOGGLE 0x20u

static uint32_t priority(uint8_t kind) {
    switch (kind) {
    case SAA_SYNC: case SAA_ACTUATOR: return 1;
    case SAA_IMU: case SAA_GUIDANCE: return 2;
    case SAA_MAG: case SAA_BARO: case SAA_AIRDATA: case SAA_GPS: return 3;
    case SAA_HELLO: case SAA_HELLO_ACK: case SAA_ENGAGE: case SAA_BYE: return 4;
    case SAA_FC_STATUS: return 5;
    default: return 6;
    }
}

uint32_t saa_can_id(uint8_t kind, uint8_t node) {
    return (priority(kind) << 26) | ((uint32_t)kind << 18) | ((uint32_t)(node & 0x7Fu) << 11);
}

void saa_can_parse_id(uint32_t id, uint8_t *kind, uint8_t *node) {
    *kind = (uint8_t)((id >> 18) & 0xFFu);
    *node = (uint8_t)((id >> 11) & 0x7Fu);
}

void saa_can_sender_init(saa_can_sender *s, saa_can_mode mode, uint8_t node) {
    s->mode = mode;
    s->node = node;
    memset(s->transfer_id, 0, sizeof(s->transfer_id));
}

/* The valid CAN FD data length for n bytes. */
static size_t fd_length(size_t n) {
    static const size_t lengths[] = {12, 16, 20, 24, 32, 48, 64};
    size_t i;
    if (n <= 8) return n;
    for (i = 0; i < sizeof(lengths) / sizeof(lengths[0]); i++) {
        if (lengths[i] >= n) return lengths[i];
    }
    return 64;
}

static void put_frame(saa_can_sender *s, uint32_t id, const uint8_t *chunk, size_t n, uint8_t tail, saa_can_frame *f) {
    size_t len = n;
    memset(f->data, 0, sizeof(f->data));
    memcpy(f->data, chunk, n);
    if (s->mode == SAA_CAN_FD) len = fd_length(n + 1) - 1; /* zero padding before the tail */
    f->data[len] = tail;
    f->len = (uint8_t)(len + 1);
    f->id = id;
}

int saa_can_fragment(saa_can_sender *s, const uint8_t *packet, size_t n, saa_can_frame *out, size_t cap) {
    uint8_t stream[SAA_MAX_PACKET_LEN + 2];
    size_t per = (size_t)s->mode - 1, frames, i;
    uint8_t kind, tid;
    uint32_t id;
    uint16_t crc;
    if (n == 0 || n > SAA_MAX_PACKET_LEN) return SAA_ERR_LENGTH;
    kind = packet[0];
    id = saa_can_id(kind, s->node);
    tid = s->transfer_id[kind] & 0x1Fu;
    if (n <= per) {
        if (cap < 1) return SAA_ERR_SPACE;
        s->transfer_id[kind] = (uint8_t)((tid + 1) & 0x1Fu);
        put_frame(s, id, packet, n, (uint8_t)(SOT | EOT | tid), &out[0]);
        return 1;
    }
    crc = saa_crc16(packet, n);
    stream[0] = (uint8_t)crc;
    stream[1] = (uint8_t)(crc >> 8);
    memcpy(stream + 2, packet, n);
    frames = (n + 2 + per - 1) / per;
    if (cap < frames) return SAA_ERR_SPACE;
    s->transfer_id[kind] = (uint8_t)((tid + 1) & 0x1Fu);
    for (i = 0; i < frames; i++) {
        size_t at = i * per, len = (n + 2 - at < per) ? n + 2 - at : per;
        uint8_t tail = tid;
        if (i == 0) tail |= SOT;
        if (i + 1 == frames) tail |= EOT;
        if (i % 2 == 1) tail |= TOGGLE;
        put_frame(s, id, stream + at, len, tail, &out[i]);
    }
    return (int)frames;
}

void saa_can_receiver_init(saa_can_receiver *r, saa_can_mode mode) {
    memset(r, 0, sizeof(*r));
    r->mode = mode;
}

/* The slot of a packet type (16 types at most in version 1). */
static int slot_index(uint8_t kind) {
    static const uint8_t kinds[] = {SAA_HELLO, SAA_HELLO_ACK, SAA_ENGAGE, SAA_BYE, SAA_IMU, SAA_MAG, SAA_BARO,
                                    SAA_AIRDATA, SAA_GPS, SAA_SYNC, SAA_ACTUATOR, SAA_FC_STATUS, SAA_GUIDANCE,
                                    SAA_HEARTBEAT};
    int i;
    for (i = 0; i < (int)sizeof(kinds); i++) {
        if (kinds[i] == kind) return i;
    }
    return -1;
}

static int deliver(saa_can_receiver *r, const uint8_t *bytes, size_t n, saa_packet *p) {
    if (saa_decode(bytes, n, p) != SAA_OK) {
        r->transfers_bad++;
        return 0;
    }
    r->transfers_ok++;
    return 1;
}

int saa_can_push(saa_can_receiver *r, const saa_can_frame *f, saa_packet *p) {
    uint8_t kind, node, tail;
    size_t data_len, plen;
    int k;
    saa_can_slot *s;
    if (f->len == 0 || f->len > 64) {
        r->transfers_bad++;
        return 0;
    }
    saa_can_parse_id(f->id, &kind, &node);
    k = slot_index(kind);
    plen = saa_packet_len(kind);
    if (k < 0 || plen == 0) {
        r->transfers_bad++;
        return 0;
    }
    s = &r->slots[k];
    tail = f->data[f->len - 1];
    data_len = (size_t)f->len - 1;
    if ((tail & SOT) && (tail & EOT)) {
        s->active = 0;
        /* FD padding after the packet: its length is fixed by its type. */
        return data_len >= plen ? deliver(r, f->data, plen, p) : (r->transfers_bad++, 0);
    }
    if (tail & SOT) {
        s->dropping = 0;
        if (tail & TOGGLE) goto broken;
        s->active = 1;
        s->toggle = 0;
        s->transfer_id = tail & 0x1Fu;
        s->node = node;
        s->len = 0;
    } else {
        if (!s->active && s->dropping) {
            /* the rest of a transfer already dropped (counted once) */
            if (tail & EOT) s->dropping = 0;
            return 0;
        }
        if (!s->active || (tail & 0x1Fu) != s->transfer_id || node != s->node) goto broken;
        if (((tail & TOGGLE) != 0) == (s->toggle != 0)) goto broken;
    }
    s->toggle = (uint8_t)((tail & TOGGLE) != 0);
    if (s->len + data_len > sizeof(s->buf)) data_len = sizeof(s->buf) - s->len; /* FD padding */
    memcpy(s->buf + s->len, f->data, data_len);
    s->len = (uint16_t)(s->len + data_len);
    if (!(tail & EOT)) return 0;
    s->active = 0;
    if (s->len < plen + 2) goto bad;
    if (((uint16_t)s->buf[0] | (uint16_t)s->buf[1] << 8) != saa_crc16(s->buf + 2, plen)) goto bad;
    return deliver(r, s->buf + 2, plen, p);
broken:
    s->active = 0;
    s->dropping = !(tail & EOT);
bad:
    r->transfers_bad++;
    return 0;
}
