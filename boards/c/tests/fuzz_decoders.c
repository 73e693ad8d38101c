/* A seeded random-input harness for the decoders (no clang/libFuzzer on
 * this machine kind): random bytes and mutated valid frames into the serial
 * decoder, the SLCAN line decoder, the CAN reassembler and saa_decode. Run
 * under AddressSanitizer + UBSan (`make sanitize`): any out-of-bounds access,
 * overflow or undefined behaviour aborts. It also checks that what the
 * decoders deliver is a well-formed packet of a known type.
 *   usage: fuzz_decoders ITERATIONS [golden.txt, unused: the seeds are built here] */
#include "saa_hil/can.h"
#include "saa_hil/packets.h"
#include "saa_hil/serial.h"
#include "saa_hil/slcan.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static uint64_t state = 0x9E3779B97F4A7C15ull;

static uint32_t next(void) {
    state ^= state << 13;
    state ^= state >> 7;
    state ^= state << 17;
    return (uint32_t)(state >> 11);
}

static int valid(const saa_packet *p) {
    return saa_packet_len(p->h.kind) != 0 && p->h.version == SAA_PROTOCOL_VERSION;
}

/* A valid packet of a random type with random field bytes. */
static int random_packet(uint8_t *out) {
    static const uint8_t kinds[] = {0x01, 0x02, 0x03, 0x04, 0x10, 0x11, 0x12, 0x13, 0x14, 0x20, 0x30, 0x31, 0x40, 0x50};
    uint8_t kind = kinds[next() % sizeof(kinds)];
    size_t n = saa_packet_len(kind), i;
    for (i = 0; i < n; i++) out[i] = (uint8_t)next();
    out[0] = kind;
    out[1] = SAA_PROTOCOL_VERSION;
    return (int)n;
}

int main(int argc, char **argv) {
    long iterations = argc > 1 ? atol(argv[1]) : 100000, it;
    saa_serial_decoder sd;
    saa_slcan_decoder ld;
    saa_can_receiver cr, fdr;
    saa_can_sender cs;
    saa_packet p;
    saa_can_frame f;
    unsigned long delivered = 0;
    saa_serial_init(&sd);
    saa_slcan_init(&ld);
    saa_can_receiver_init(&cr, SAA_CAN_CLASSIC);
    saa_can_receiver_init(&fdr, SAA_CAN_FD);
    saa_can_sender_init(&cs, SAA_CAN_CLASSIC, SAA_NODE_SIMULATOR);
    for (it = 0; it < iterations; it++) {
        uint8_t buf[256], frame[SAA_MAX_FRAME_LEN];
        saa_can_frame frames[16];
        int n = random_packet(buf), fl, i, count;
        uint32_t mode = next() % 4;
        /* saa_decode on a random-length prefix, maybe mutated */
        if (mode == 0) buf[next() % (unsigned)n] ^= (uint8_t)(1u << (next() % 8));
        if (saa_decode(buf, next() % 80, &p) == SAA_OK && !valid(&p)) return 3;
        /* the serial decoder: a valid frame, bytes flipped, dropped or random */
        fl = saa_serial_frame(buf, (size_t)n, frame, sizeof(frame));
        for (i = 0; i < fl; i++) {
            uint8_t b = frame[i];
            if (mode == 1 && next() % 16 == 0) b = (uint8_t)next();
            if (mode == 2 && next() % 32 == 0) continue;
            if (saa_serial_push(&sd, b, &p)) {
                delivered++;
                if (!valid(&p)) return 4;
            }
        }
        if (mode == 3) {
            for (i = 0; i < 100; i++) {
                if (saa_serial_push(&sd, (uint8_t)next(), &p) && !valid(&p)) return 4;
            }
        }
        /* the CAN reassembler: fragments with damage, and random frames */
        count = saa_can_fragment(&cs, buf, (size_t)n, frames, 16);
        for (i = 0; i < count; i++) {
            if (mode == 1 && next() % 8 == 0) frames[i].data[next() % frames[i].len] ^= (uint8_t)next();
            if (mode == 2 && next() % 8 == 0) continue;
            if (saa_can_push(&cr, &frames[i], &p) && !valid(&p)) return 5;
        }
        f.id = next() & 0x1FFFFFFFu;
        f.len = (uint8_t)(next() % 65);
        for (i = 0; i < 64; i++) f.data[i] = (uint8_t)next();
        if (saa_can_push(&cr, &f, &p) && !valid(&p)) return 5;
        if (saa_can_push(&fdr, &f, &p) && !valid(&p)) return 5;
        /* the SLCAN decoder: random printable junk and line ends */
        for (i = 0; i < 40; i++) {
            static const char alphabet[] = "T0123456789ABCDEFabcdefgxyzSCOV\r\n ";
            if (saa_slcan_push(&ld, (uint8_t)alphabet[next() % (sizeof(alphabet) - 1)], &f) == 1 && f.len > 8) return 6;
        }
    }
    printf("fuzz_decoders: %ld iterations, %lu packets delivered (all well-formed), serial bad %u, CAN bad %u, SLCAN bad %u\n",
           iterations, delivered, (unsigned)sd.frames_bad, (unsigned)cr.transfers_bad, (unsigned)ld.lines_bad);
    return 0;
}
