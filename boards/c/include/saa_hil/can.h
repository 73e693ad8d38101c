/* CAN transport (classic and FD): 29-bit identifiers (priority, packet type,
 * source node) and DroneCAN-style multi-frame transfers with a tail byte
 * (start, end, toggle, transfer id) and a CRC-16 over multi-frame packets.
 * Fixed buffers: one reassembly slot per packet type and source node class. */
#ifndef SAA_HIL_CAN_H
#define SAA_HIL_CAN_H

#include "saa_hil/packets.h"

#ifdef __cplusplus
extern "C" {
#endif

#define SAA_NODE_SIMULATOR 1u
#define SAA_NODE_FLIGHT_CONTROLLER 10u

typedef enum { SAA_CAN_CLASSIC = 8, SAA_CAN_FD = 64 } saa_can_mode;

typedef struct {
    uint32_t id; /* extended identifier, 29 bits */
    uint8_t len; /* data bytes: 0-8 classic; FD lengths up to 64 */
    uint8_t data[64];
} saa_can_frame;

/* The identifier of a packet type sent by `node`. */
uint32_t saa_can_id(uint8_t kind, uint8_t node);
/* The packet type code and source node of an identifier. */
void saa_can_parse_id(uint32_t id, uint8_t *kind, uint8_t *node);

/* A sender's transfer ids (one counter per packet type). */
typedef struct {
    saa_can_mode mode;
    uint8_t node;
    uint8_t transfer_id[256];
} saa_can_sender;

void saa_can_sender_init(saa_can_sender *s, saa_can_mode mode, uint8_t node);

/* Splits one packet (n bytes) into frames; returns how many (at most 11
 * classic, 2 FD), or SAA_ERR_SPACE if `cap` frames are not enough. */
int saa_can_fragment(saa_can_sender *s, const uint8_t *packet, size_t n, saa_can_frame *out, size_t cap);

/* Reassembly: one transfer in progress per packet type. */
typedef struct {
    uint8_t active, toggle, transfer_id, node;
    uint8_t dropping; /* inside a broken transfer: its other frames are not counted again */
    uint16_t len;
    uint8_t buf[SAA_MAX_PACKET_LEN + 2];
} saa_can_slot;

typedef struct {
    saa_can_mode mode;
    saa_can_slot slots[16];
    uint32_t transfers_ok;
    uint32_t transfers_bad; /* broken toggle or sequence, missing start, CRC, layout */
} saa_can_receiver;

void saa_can_receiver_init(saa_can_receiver *r, saa_can_mode mode);

/* Feeds one frame; returns 1 and fills *p when it completed a packet. */
int saa_can_push(saa_can_receiver *r, const saa_can_frame *f, saa_packet *p);

#ifdef __cplusplus
}
#endif
#endif
