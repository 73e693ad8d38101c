/* Packet encode/decode from one layout table per type: the wire order and
 * width of every field, and where it lives in the struct. */
#include "saa_hil/packets.h"

#include <string.h>

typedef enum { U8, U16, U32, U64, I32, F32 } field_type;

typedef struct {
    field_type type;
    size_t offset; /* within the body union */
    uint8_t count; /* array length (1 for a scalar) */
} field;

#define F(t, s, m, n) {t, offsetof(s, m), n}

static const field HELLO[] = {F(U8, saa_hello, protocol_version, 1), F(U8, saa_hello, role, 1),
                              F(U8, saa_hello, lockstep, 1),         F(U8, saa_hello, reserved, 1),
                              F(U16, saa_hello, controller_rate_hz, 1), F(U16, saa_hello, reserved2, 1),
                              F(U32, saa_hello, session_id, 1)};
static const field HELLO_ACK[] = {F(U8, saa_hello_ack, protocol_version, 1), F(U8, saa_hello_ack, accepted, 1),
                                  F(U16, saa_hello_ack, reserved, 1), F(U32, saa_hello_ack, board_id, 1)};
static const field ENGAGE[] = {F(F32, saa_engage, channels, 8)};
static const field BYE[] = {F(U8, saa_bye, reason, 1), F(U8, saa_bye, reserved, 7)};
static const field IMU[] = {F(F32, saa_imu, gyro_body_radps, 3), F(F32, saa_imu, accel_body_mps2, 3)};
static const field MAG[] = {F(F32, saa_mag, field_body_ut, 3)};
static const field BARO[] = {F(F32, saa_baro, static_pa, 1), F(F32, saa_baro, temperature_k, 1)};
static const field AIRDATA[] = {F(F32, saa_airdata, differential_pa, 1)};
static const field GPS[] = {F(U64, saa_gps, t_valid_ns, 1), F(I32, saa_gps, lat_e7, 1), F(I32, saa_gps, lon_e7, 1),
                            F(I32, saa_gps, alt_mm, 1),     F(I32, saa_gps, vel_ned_mmps, 3),
                            F(U8, saa_gps, fix_type, 1),    F(U8, saa_gps, satellites, 1),
                            F(U16, saa_gps, hdop_centi, 1)};
static const field SYNC[] = {F(U64, saa_sync, tick, 1), F(U32, saa_sync, dt_ns, 1), F(U32, saa_sync, reserved, 1)};
static const field ACTUATOR[] = {F(U32, saa_actuator, ack_seq, 1), F(U32, saa_actuator, reserved, 1),
                                 F(U64, saa_actuator, board_time_ns, 1), F(F32, saa_actuator, channels, 8)};
static const field FC_STATUS[] = {
    F(F32, saa_fc_status, roll_rad, 1),          F(F32, saa_fc_status, pitch_rad, 1),
    F(F32, saa_fc_status, yaw_rad, 1),           F(F32, saa_fc_status, course_rad, 1),
    F(F32, saa_fc_status, altitude_m, 1),        F(F32, saa_fc_status, climb_rate_mps, 1),
    F(F32, saa_fc_status, airspeed_mps, 1),      F(F32, saa_fc_status, target_course_rad, 1),
    F(F32, saa_fc_status, target_altitude_m, 1), F(F32, saa_fc_status, target_airspeed_mps, 1),
    F(U8, saa_fc_status, mode, 1),               F(U8, saa_fc_status, engaged, 1),
    F(U16, saa_fc_status, waypoint, 1),          F(U32, saa_fc_status, reserved, 1)};
static const field GUIDANCE[] = {F(U8, saa_guidance, mode, 1),        F(U8, saa_guidance, valid, 1),
                                 F(U8, saa_guidance, saa_status, 1),  F(U8, saa_guidance, reserved, 1),
                                 F(F32, saa_guidance, course_rad, 1), F(F32, saa_guidance, altitude_m, 1),
                                 F(F32, saa_guidance, airspeed_mps, 1), F(U32, saa_guidance, reserved2, 2)};
static const field HEARTBEAT[] = {F(U32, saa_heartbeat, uptime_ms, 1), F(U16, saa_heartbeat, rx_bad, 1),
                                  F(U8, saa_heartbeat, state, 1), F(U8, saa_heartbeat, reserved, 1)};

typedef struct {
    uint8_t kind;
    uint8_t total_len;
    const field *fields;
    size_t n_fields;
} layout;

#define L(k, len, t) {k, len, t, sizeof(t) / sizeof(t[0])}
static const layout LAYOUTS[] = {
    L(SAA_HELLO, 28, HELLO),       L(SAA_HELLO_ACK, 24, HELLO_ACK), L(SAA_ENGAGE, 48, ENGAGE),
    L(SAA_BYE, 24, BYE),           L(SAA_IMU, 40, IMU),             L(SAA_MAG, 28, MAG),
    L(SAA_BARO, 24, BARO),         L(SAA_AIRDATA, 20, AIRDATA),     L(SAA_GPS, 52, GPS),
    L(SAA_SYNC, 32, SYNC),         L(SAA_ACTUATOR, 64, ACTUATOR),   L(SAA_FC_STATUS, 64, FC_STATUS),
    L(SAA_GUIDANCE, 40, GUIDANCE), L(SAA_HEARTBEAT, 24, HEARTBEAT)};

static const layout *layout_of(uint8_t kind) {
    size_t i;
    for (i = 0; i < sizeof(LAYOUTS) / sizeof(LAYOUTS[0]); i++) {
        if (LAYOUTS[i].kind == kind) return &LAYOUTS[i];
    }
    return NULL;
}

size_t saa_packet_len(uint8_t kind) {
    const layout *l = layout_of(kind);
    return l ? l->total_len : 0;
}

static size_t width(field_type t) {
    switch (t) {
    case U8: return 1;
    case U16: return 2;
    case U32: case I32: case F32: return 4;
    case U64: return 8;
    }
    return 0;
}

static void put_le(uint8_t *out, uint64_t v, size_t n) {
    size_t i;
    for (i = 0; i < n; i++) out[i] = (uint8_t)(v >> (8 * i));
}

static uint64_t get_le(const uint8_t *in, size_t n) {
    uint64_t v = 0;
    size_t i;
    for (i = 0; i < n; i++) v |= (uint64_t)in[i] << (8 * i);
    return v;
}

/* The field's bits as an integer (floats by their IEEE-754 pattern). */
static uint64_t load(field_type t, const uint8_t *p) {
    uint8_t u8; uint16_t u16; uint32_t u32; uint64_t u64; int32_t i32; float f;
    switch (t) {
    case U8: memcpy(&u8, p, 1); return u8;
    case U16: memcpy(&u16, p, 2); return u16;
    case U32: memcpy(&u32, p, 4); return u32;
    case I32: memcpy(&i32, p, 4); return (uint32_t)i32;
    case F32: memcpy(&f, p, 4); memcpy(&u32, &f, 4); return u32;
    case U64: memcpy(&u64, p, 8); return u64;
    }
    return 0;
}

static void store(field_type t, uint8_t *p, uint64_t v) {
    uint8_t u8 = (uint8_t)v; uint16_t u16 = (uint16_t)v; uint32_t u32 = (uint32_t)v;
    int32_t i32; float f;
    switch (t) {
    case U8: memcpy(p, &u8, 1); break;
    case U16: memcpy(p, &u16, 2); break;
    case U32: memcpy(p, &u32, 4); break;
    case I32: i32 = (int32_t)u32; memcpy(p, &i32, 4); break;
    case F32: memcpy(&f, &u32, 4); memcpy(p, &f, 4); break;
    case U64: memcpy(p, &v, 8); break;
    }
}

int saa_encode(const saa_packet *p, uint8_t *out, size_t cap) {
    const layout *l = layout_of(p->h.kind);
    const uint8_t *body = (const uint8_t *)&p->b;
    size_t at = SAA_HEADER_LEN, i, k;
    if (!l) return SAA_ERR_KIND;
    if (cap < l->total_len) return SAA_ERR_SPACE;
    out[0] = p->h.kind;
    out[1] = SAA_PROTOCOL_VERSION;
    put_le(out + 2, p->h.flags, 2);
    put_le(out + 4, p->h.seq, 4);
    put_le(out + 8, p->h.t_ns, 8);
    for (i = 0; i < l->n_fields; i++) {
        const field *f = &l->fields[i];
        size_t w = width(f->type);
        for (k = 0; k < f->count; k++) {
            put_le(out + at, load(f->type, body + f->offset + k * w), w);
            at += w;
        }
    }
    return (int)at;
}

saa_status saa_decode(const uint8_t *bytes, size_t n, saa_packet *p) {
    const layout *l;
    uint8_t *body;
    size_t at = SAA_HEADER_LEN, i, k;
    if (n < SAA_HEADER_LEN) return SAA_ERR_SHORT;
    l = layout_of(bytes[0]);
    if (!l) return SAA_ERR_KIND;
    if (bytes[1] != SAA_PROTOCOL_VERSION) return SAA_ERR_VERSION;
    if (n != l->total_len) return n < l->total_len ? SAA_ERR_SHORT : SAA_ERR_LENGTH;
    memset(p, 0, sizeof(*p));
    p->h.kind = bytes[0];
    p->h.version = bytes[1];
    p->h.flags = (uint16_t)get_le(bytes + 2, 2);
    p->h.seq = (uint32_t)get_le(bytes + 4, 4);
    p->h.t_ns = get_le(bytes + 8, 8);
    body = (uint8_t *)&p->b;
    for (i = 0; i < l->n_fields; i++) {
        const field *f = &l->fields[i];
        size_t w = width(f->type);
        for (k = 0; k < f->count; k++) {
            store(f->type, body + f->offset + k * w, get_le(bytes + at, w));
            at += w;
        }
    }
    return SAA_OK;
}
