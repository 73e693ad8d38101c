/* saa-hil HIL protocol, version 1: the packets (docs/hil-protocol.md).
 *
 * Portable C99, no heap: each packet is a plain struct; saa_encode() writes
 * its little-endian wire bytes and saa_decode() reads them back, checking
 * the length, version and type. Field order and widths are the wire's. */
#ifndef SAA_HIL_PACKETS_H
#define SAA_HIL_PACKETS_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define SAA_PROTOCOL_VERSION 1u
#define SAA_HEADER_LEN 16u
/* The longest packet of this version (header + largest payload). */
#define SAA_MAX_PACKET_LEN 64u

typedef enum {
    SAA_HELLO = 0x01,
    SAA_HELLO_ACK = 0x02,
    SAA_ENGAGE = 0x03,
    SAA_BYE = 0x04,
    SAA_IMU = 0x10,
    SAA_MAG = 0x11,
    SAA_BARO = 0x12,
    SAA_AIRDATA = 0x13,
    SAA_GPS = 0x14,
    SAA_SYNC = 0x20,
    SAA_ACTUATOR = 0x30,
    SAA_FC_STATUS = 0x31,
    SAA_GUIDANCE = 0x40,
    SAA_HEARTBEAT = 0x50
} saa_kind;

typedef struct { uint8_t kind, version; uint16_t flags; uint32_t seq; uint64_t t_ns; } saa_header;

typedef struct { uint8_t protocol_version, role, lockstep, reserved; uint16_t controller_rate_hz, reserved2; uint32_t session_id; } saa_hello;
typedef struct { uint8_t protocol_version, accepted; uint16_t reserved; uint32_t board_id; } saa_hello_ack;
typedef struct { float channels[8]; } saa_engage;
typedef struct { uint8_t reason; uint8_t reserved[7]; } saa_bye;
typedef struct { float gyro_body_radps[3], accel_body_mps2[3]; } saa_imu;
typedef struct { float field_body_ut[3]; } saa_mag;
typedef struct { float static_pa, temperature_k; } saa_baro;
typedef struct { float differential_pa; } saa_airdata;
typedef struct {
    uint64_t t_valid_ns;
    int32_t lat_e7, lon_e7, alt_mm, vel_ned_mmps[3];
    uint8_t fix_type, satellites;
    uint16_t hdop_centi;
} saa_gps;
typedef struct { uint64_t tick; uint32_t dt_ns, reserved; } saa_sync;
typedef struct { uint32_t ack_seq, reserved; uint64_t board_time_ns; float channels[8]; } saa_actuator;
typedef struct {
    float roll_rad, pitch_rad, yaw_rad, course_rad, altitude_m, climb_rate_mps, airspeed_mps;
    float target_course_rad, target_altitude_m, target_airspeed_mps;
    uint8_t mode, engaged;
    uint16_t waypoint;
    uint32_t reserved;
} saa_fc_status;
typedef struct {
    uint8_t mode, valid, saa_status, reserved;
    float course_rad, altitude_m, airspeed_mps;
    uint32_t reserved2[2];
} saa_guidance;
typedef struct { uint32_t uptime_ms; uint16_t rx_bad; uint8_t state, reserved; } saa_heartbeat;

/* Guidance.valid bits. */
#define SAA_GUIDANCE_COURSE 0x01u
#define SAA_GUIDANCE_ALTITUDE 0x02u
#define SAA_GUIDANCE_AIRSPEED 0x04u

/* One packet: the header (its kind says which body) and the body. */
typedef struct {
    saa_header h;
    union {
        saa_hello hello;
        saa_hello_ack hello_ack;
        saa_engage engage;
        saa_bye bye;
        saa_imu imu;
        saa_mag mag;
        saa_baro baro;
        saa_airdata airdata;
        saa_gps gps;
        saa_sync sync;
        saa_actuator actuator;
        saa_fc_status fc_status;
        saa_guidance guidance;
        saa_heartbeat heartbeat;
    } b;
} saa_packet;

typedef enum {
    SAA_OK = 0,
    SAA_ERR_SHORT = -1,   /* fewer bytes than a header, or than the type's length */
    SAA_ERR_LENGTH = -2,  /* not the type's length */
    SAA_ERR_KIND = -3,    /* no such packet type */
    SAA_ERR_VERSION = -4, /* another protocol version */
    SAA_ERR_SPACE = -5    /* the output buffer is too small */
} saa_status;

/* The total length of a packet of this type (header + payload), 0 if none. */
size_t saa_packet_len(uint8_t kind);

/* Writes p's bytes into out (capacity cap); returns the length, or a
 * negative saa_status. The version byte is always SAA_PROTOCOL_VERSION. */
int saa_encode(const saa_packet *p, uint8_t *out, size_t cap);

/* Reads exactly one packet of n bytes; SAA_OK or why not. */
saa_status saa_decode(const uint8_t *bytes, size_t n, saa_packet *p);

#ifdef __cplusplus
}
#endif
#endif
