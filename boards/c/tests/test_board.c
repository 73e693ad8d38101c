/* The C board library against the Rust encoders' golden packets
 * (tests/golden.txt, written by hil-bridge/tests/golden_c.rs): every packet
 * type's fields, bytes, serial frame, classic-CAN and FD frames and SLCAN
 * lines, both ways; and the decoders on damaged input. Exits non-zero on
 * the first difference, naming it. */
#include "saa_hil/can.h"
#include "saa_hil/packets.h"
#include "saa_hil/serial.h"
#include "saa_hil/slcan.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int failures = 0;
#define CHECK(cond, ...)                                  \
    do {                                                  \
        if (!(cond)) {                                    \
            fprintf(stderr, "FAIL %s:%d: ", __FILE__, __LINE__); \
            fprintf(stderr, __VA_ARGS__);                 \
            fputc('\n', stderr);                          \
            failures++;                                   \
        }                                                 \
    } while (0)

/* One field value in wire order: an integer, or a float (compared bit for bit). */
typedef struct {
    int is_float;
    unsigned long long u;
    float f;
} value;

static size_t put_u(value *v, size_t n, unsigned long long u) { v[n].is_float = 0; v[n].u = u; return n + 1; }
static size_t put_f(value *v, size_t n, float f) { v[n].is_float = 1; v[n].f = f; return n + 1; }

/* The fields of a packet in wire order, as docs/hil-protocol.md lists them. */
static size_t values_of(const saa_packet *p, value *v) {
    size_t n = 0, i;
    switch (p->h.kind) {
    case SAA_HELLO: {
        const saa_hello *b = &p->b.hello;
        n = put_u(v, n, b->protocol_version); n = put_u(v, n, b->role); n = put_u(v, n, b->lockstep);
        n = put_u(v, n, b->reserved); n = put_u(v, n, b->controller_rate_hz); n = put_u(v, n, b->reserved2);
        n = put_u(v, n, b->session_id);
        break;
    }
    case SAA_HELLO_ACK:
        n = put_u(v, n, p->b.hello_ack.protocol_version); n = put_u(v, n, p->b.hello_ack.accepted);
        n = put_u(v, n, p->b.hello_ack.reserved); n = put_u(v, n, p->b.hello_ack.board_id);
        break;
    case SAA_ENGAGE:
        for (i = 0; i < 8; i++) n = put_f(v, n, p->b.engage.channels[i]);
        break;
    case SAA_BYE:
        n = put_u(v, n, p->b.bye.reason);
        for (i = 0; i < 7; i++) n = put_u(v, n, p->b.bye.reserved[i]);
        break;
    case SAA_IMU:
        for (i = 0; i < 3; i++) n = put_f(v, n, p->b.imu.gyro_body_radps[i]);
        for (i = 0; i < 3; i++) n = put_f(v, n, p->b.imu.accel_body_mps2[i]);
        break;
    case SAA_MAG:
        for (i = 0; i < 3; i++) n = put_f(v, n, p->b.mag.field_body_ut[i]);
        break;
    case SAA_BARO:
        n = put_f(v, n, p->b.baro.static_pa); n = put_f(v, n, p->b.baro.temperature_k);
        break;
    case SAA_AIRDATA:
        n = put_f(v, n, p->b.airdata.differential_pa);
        break;
    case SAA_GPS: {
        const saa_gps *g = &p->b.gps;
        n = put_u(v, n, g->t_valid_ns);
        n = put_u(v, n, (unsigned long long)(long long)g->lat_e7); n = put_u(v, n, (unsigned long long)(long long)g->lon_e7);
        n = put_u(v, n, (unsigned long long)(long long)g->alt_mm);
        for (i = 0; i < 3; i++) n = put_u(v, n, (unsigned long long)(long long)g->vel_ned_mmps[i]);
        n = put_u(v, n, g->fix_type); n = put_u(v, n, g->satellites); n = put_u(v, n, g->hdop_centi);
        break;
    }
    case SAA_SYNC:
        n = put_u(v, n, p->b.sync.tick); n = put_u(v, n, p->b.sync.dt_ns); n = put_u(v, n, p->b.sync.reserved);
        break;
    case SAA_ACTUATOR:
        n = put_u(v, n, p->b.actuator.ack_seq); n = put_u(v, n, p->b.actuator.reserved);
        n = put_u(v, n, p->b.actuator.board_time_ns);
        for (i = 0; i < 8; i++) n = put_f(v, n, p->b.actuator.channels[i]);
        break;
    case SAA_FC_STATUS: {
        const saa_fc_status *s = &p->b.fc_status;
        const float fl[] = {s->roll_rad, s->pitch_rad, s->yaw_rad, s->course_rad, s->altitude_m, s->climb_rate_mps,
                            s->airspeed_mps, s->target_course_rad, s->target_altitude_m, s->target_airspeed_mps};
        for (i = 0; i < 10; i++) n = put_f(v, n, fl[i]);
        n = put_u(v, n, s->mode); n = put_u(v, n, s->engaged); n = put_u(v, n, s->waypoint); n = put_u(v, n, s->reserved);
        break;
    }
    case SAA_GUIDANCE: {
        const saa_guidance *g = &p->b.guidance;
        n = put_u(v, n, g->mode); n = put_u(v, n, g->valid); n = put_u(v, n, g->saa_status); n = put_u(v, n, g->reserved);
        n = put_f(v, n, g->course_rad); n = put_f(v, n, g->altitude_m); n = put_f(v, n, g->airspeed_mps);
        n = put_u(v, n, g->reserved2[0]); n = put_u(v, n, g->reserved2[1]);
        break;
    }
    case SAA_HEARTBEAT:
        n = put_u(v, n, p->b.heartbeat.uptime_ms); n = put_u(v, n, p->b.heartbeat.rx_bad);
        n = put_u(v, n, p->b.heartbeat.state); n = put_u(v, n, p->b.heartbeat.reserved);
        break;
    }
    return n;
}

static size_t unhex(const char *s, uint8_t *out, size_t cap) {
    size_t n = 0;
    while (s[0] && s[1] && s[0] != ' ' && s[0] != '\n' && n < cap) {
        unsigned int b;
        if (sscanf(s, "%2x", &b) != 1) break;
        out[n++] = (uint8_t)b;
        s += 2;
    }
    return n;
}

static char *after(char *line, const char *tag) {
    size_t n = strlen(tag);
    return strncmp(line, tag, n) == 0 && line[n] == ' ' ? line + n + 1 : NULL;
}

/* Compares the fields line with the decoded packet's values. */
static void check_fields(const char *name, char *text, const saa_packet *p) {
    value v[32];
    size_t n = values_of(p, v), i;
    char *tok = strtok(text, " \n");
    for (i = 0; i < n; i++, tok = strtok(NULL, " \n")) {
        CHECK(tok != NULL, "%s: %zu fields in golden, %zu decoded", name, i, n);
        if (!tok) return;
        if (v[i].is_float) {
            float want = strtof(tok, NULL);
            CHECK(memcmp(&want, &v[i].f, 4) == 0, "%s field %zu: %s decoded as %.9g", name, i, tok, v[i].f);
        } else {
            unsigned long long want = (unsigned long long)strtoll(tok, NULL, 10);
            if (tok[0] != '-') want = strtoull(tok, NULL, 10);
            /* Signed fields come back sign-extended from their width. */
            CHECK(want == v[i].u || (long long)want == (long long)(int32_t)v[i].u, "%s field %zu: %s decoded as %llu",
                  name, i, tok, v[i].u);
        }
    }
    CHECK(tok == NULL, "%s: more golden fields than the layout has", name);
}

static void check_frames(const char *name, char *text, const uint8_t *bytes, size_t n, saa_can_mode mode) {
    saa_can_sender s;
    saa_can_frame frames[16];
    saa_can_receiver r;
    saa_packet back;
    int count, i, delivered = 0;
    char *tok;
    uint8_t node = (bytes[0] == SAA_HELLO_ACK || bytes[0] == SAA_ACTUATOR || bytes[0] == SAA_FC_STATUS)
                       ? SAA_NODE_FLIGHT_CONTROLLER : SAA_NODE_SIMULATOR;
    saa_can_sender_init(&s, mode, node);
    count = saa_can_fragment(&s, bytes, n, frames, 16);
    tok = strtok(text, " \n");
    for (i = 0; i < count; i++, tok = strtok(NULL, " \n")) {
        unsigned int id;
        uint8_t data[64];
        size_t len;
        CHECK(tok && sscanf(tok, "%8x:", &id) == 1, "%s %s: %d frames, golden fewer", name, mode == SAA_CAN_FD ? "canfd" : "can", count);
        if (!tok) return;
        len = unhex(tok + 9, data, sizeof(data));
        CHECK(id == frames[i].id && len == frames[i].len && memcmp(data, frames[i].data, len) == 0,
              "%s %s frame %d differs", name, mode == SAA_CAN_FD ? "canfd" : "can", i);
    }
    CHECK(tok == NULL, "%s: golden has more frames than %d", name, count);
    saa_can_receiver_init(&r, mode);
    for (i = 0; i < count; i++) delivered += saa_can_push(&r, &frames[i], &back);
    CHECK(delivered == 1 && back.h.kind == bytes[0], "%s: reassembled %d packets", name, delivered);
}

static void check_slcan(const char *name, char *text, const uint8_t *bytes, size_t n) {
    saa_can_sender s;
    saa_can_frame frames[16], got;
    saa_slcan_decoder d;
    char line[64], want[1024] = "";
    int count, i, k, parsed = 0;
    uint8_t node = (bytes[0] == SAA_HELLO_ACK || bytes[0] == SAA_ACTUATOR || bytes[0] == SAA_FC_STATUS)
                       ? SAA_NODE_FLIGHT_CONTROLLER : SAA_NODE_SIMULATOR;
    saa_can_sender_init(&s, SAA_CAN_CLASSIC, node);
    count = saa_can_fragment(&s, bytes, n, frames, 16);
    saa_slcan_init(&d);
    for (i = 0; i < count; i++) {
        int len = saa_slcan_encode(&frames[i], line, sizeof(line));
        line[len - 1] = 0; /* the CR, written \r in the golden file */
        strcat(want, line);
        strcat(want, "\\r");
        line[len - 1] = '\r';
        for (k = 0; k < len; k++) {
            if (saa_slcan_push(&d, (uint8_t)line[k], &got) == 1) {
                parsed++;
                CHECK(got.id == frames[i].id && got.len == frames[i].len && memcmp(got.data, frames[i].data, got.len) == 0,
                      "%s: SLCAN line %d does not read back", name, i);
            }
        }
    }
    text[strcspn(text, "\n")] = 0;
    CHECK(strcmp(text, want) == 0, "%s slcan:\n  golden %s\n  ours   %s", name, text, want);
    CHECK(parsed == count, "%s: %d of %d SLCAN lines read back", name, parsed, count);
}

static int golden(const char *path) {
    FILE *f = fopen(path, "r");
    char line[4096], name[32] = "";
    uint8_t bytes[SAA_MAX_PACKET_LEN + 8], frame[128], ours[128];
    size_t n = 0;
    saa_packet p;
    int packets = 0;
    if (!f) {
        fprintf(stderr, "cannot open %s\n", path);
        return 1;
    }
    while (fgets(line, sizeof(line), f)) {
        char *rest;
        if (line[0] == '#') continue;
        if ((rest = after(line, "packet"))) {
            sscanf(rest, "%31s", name);
            packets++;
        } else if ((rest = after(line, "bytes"))) {
            int len;
            n = unhex(rest, bytes, sizeof(bytes));
            CHECK(saa_decode(bytes, n, &p) == SAA_OK, "%s: does not decode", name);
            CHECK(saa_packet_len(bytes[0]) == n, "%s: %zu bytes, the layout says %zu", name, n, saa_packet_len(bytes[0]));
            len = saa_encode(&p, ours, sizeof(ours));
            CHECK(len == (int)n && memcmp(ours, bytes, n) == 0, "%s: re-encoded bytes differ", name);
        } else if ((rest = after(line, "fields"))) {
            /* fields come before bytes: keep them until the packet is decoded */
            static char pending[4096];
            strcpy(pending, rest);
            if (fgets(line, sizeof(line), f) && (rest = after(line, "bytes"))) {
                n = unhex(rest, bytes, sizeof(bytes));
                CHECK(saa_decode(bytes, n, &p) == SAA_OK, "%s: does not decode", name);
                {
                    int len = saa_encode(&p, ours, sizeof(ours));
                    CHECK(len == (int)n && memcmp(ours, bytes, n) == 0, "%s: re-encoded bytes differ", name);
                }
                check_fields(name, pending, &p);
            }
        } else if ((rest = after(line, "serial"))) {
            saa_serial_decoder d;
            saa_packet back;
            size_t fl = unhex(rest, frame, sizeof(frame)), i;
            int len = saa_serial_frame(bytes, n, ours, sizeof(ours)), got = 0;
            CHECK(len == (int)fl && memcmp(ours, frame, fl) == 0, "%s: serial frame differs", name);
            saa_serial_init(&d);
            saa_serial_push(&d, 0, &back); /* the start-of-stream zero */
            for (i = 0; i < fl; i++) got += saa_serial_push(&d, frame[i], &back);
            CHECK(got == 1 && d.frames_bad == 0 && memcmp(&back.h, &p.h, sizeof(p.h)) == 0, "%s: serial frame does not decode", name);
        } else if ((rest = after(line, "can"))) {
            check_frames(name, rest, bytes, n, SAA_CAN_CLASSIC);
        } else if ((rest = after(line, "canfd"))) {
            check_frames(name, rest, bytes, n, SAA_CAN_FD);
        } else if ((rest = after(line, "slcan"))) {
            check_slcan(name, rest, bytes, n);
        }
    }
    fclose(f);
    CHECK(packets == 14, "%d golden packets, 14 types", packets);
    return 0;
}

/* Damage: a flipped bit, a truncated frame, garbage between frames. Each
 * costs its own frame only, counted; the next good frame decodes. */
static void damaged_streams(void) {
    saa_packet p, back;
    saa_serial_decoder d;
    uint8_t bytes[SAA_MAX_PACKET_LEN], frame[SAA_MAX_FRAME_LEN], junk[200];
    int n, fl, i, got = 0;
    memset(&p, 0, sizeof(p));
    p.h.kind = SAA_IMU;
    p.h.seq = 7;
    p.b.imu.accel_body_mps2[2] = -9.81f;
    n = saa_encode(&p, bytes, sizeof(bytes));
    fl = saa_serial_frame(bytes, (size_t)n, frame, sizeof(frame));
    saa_serial_init(&d);
    {
        /* a bit flipped (not into a zero, which would split the frame): the CRC fails */
        uint8_t mask = frame[5] == 0x10 ? 0x20 : 0x10;
        frame[5] ^= mask;
        for (i = 0; i < fl; i++) got += saa_serial_push(&d, frame[i], &back);
        frame[5] ^= mask;
    }
    for (i = 0; i < fl / 2; i++) got += saa_serial_push(&d, frame[i], &back); /* cut short */
    got += saa_serial_push(&d, 0, &back);
    for (i = 0; i < (int)sizeof(junk); i++) junk[i] = (uint8_t)(i % 255 + 1); /* a long run without zeros */
    for (i = 0; i < (int)sizeof(junk); i++) got += saa_serial_push(&d, junk[i], &back);
    got += saa_serial_push(&d, 0, &back);
    for (i = 0; i < fl; i++) got += saa_serial_push(&d, frame[i], &back);
    CHECK(got == 1 && back.h.seq == 7 && d.frames_bad == 3, "damaged stream: %d packets, %u bad", got, (unsigned)d.frames_bad);
    CHECK(saa_decode(bytes, (size_t)n - 1, &back) == SAA_ERR_SHORT, "a short packet");
    bytes[1] = 2;
    CHECK(saa_decode(bytes, (size_t)n, &back) == SAA_ERR_VERSION, "another version");
    bytes[0] = 0x77;
    CHECK(saa_decode(bytes, (size_t)n, &back) == SAA_ERR_KIND, "an unknown type");
}

/* A CAN transfer with a frame lost, or a frame out of toggle, is dropped. */
static void broken_transfers(void) {
    saa_packet p, back;
    saa_can_sender s;
    saa_can_receiver r;
    saa_can_frame frames[16];
    uint8_t bytes[SAA_MAX_PACKET_LEN];
    int n, count, i, got = 0;
    memset(&p, 0, sizeof(p));
    p.h.kind = SAA_ACTUATOR;
    p.b.actuator.ack_seq = 99;
    n = saa_encode(&p, bytes, sizeof(bytes));
    saa_can_sender_init(&s, SAA_CAN_CLASSIC, SAA_NODE_FLIGHT_CONTROLLER);
    saa_can_receiver_init(&r, SAA_CAN_CLASSIC);
    count = saa_can_fragment(&s, bytes, (size_t)n, frames, 16);
    CHECK(count == 10, "a 64-byte packet is 10 classic frames, got %d", count);
    for (i = 0; i < count; i++) if (i != 4) got += saa_can_push(&r, &frames[i], &back); /* one lost */
    count = saa_can_fragment(&s, bytes, (size_t)n, frames, 16);
    for (i = 0; i < count; i++) got += saa_can_push(&r, &frames[i], &back); /* the next one whole */
    CHECK(got == 1 && back.b.actuator.ack_seq == 99 && r.transfers_bad == 1, "lost frame: %d packets, %u bad", got,
          (unsigned)r.transfers_bad);
}

int main(int argc, char **argv) {
    const char *path = argc > 1 ? argv[1] : "tests/golden.txt";
    if (golden(path)) return 2;
    damaged_streams();
    broken_transfers();
    if (failures) {
        fprintf(stderr, "%d checks failed\n", failures);
        return 1;
    }
    printf("board library: 14 packet types agree with the Rust encoders (bytes, serial, CAN, CAN FD, SLCAN); damage dropped and counted\n");
    return 0;
}
