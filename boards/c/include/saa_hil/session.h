/* The board's side of a session (docs/hil-protocol.md, "Session"): answer
 * Hello with HelloAck, take Engage's trimmed channels, keep the sensor
 * samples that come between steps, step once per new Sync (lockstep) or on
 * the board's own clock (free-running), answer with FcStatus then Actuator,
 * repeat the last answer for a repeated Sync, answer Heartbeats, end at Bye.
 * It never blocks: the application hands it decoded packets and the time,
 * and supplies a send callback (which frames for its medium) and the control
 * step. */
#ifndef SAA_HIL_SESSION_H
#define SAA_HIL_SESSION_H

#include "saa_hil/packets.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The sensor samples since the previous step (a flag per kind: fresh or not). */
typedef struct {
    int has_imu, has_mag, has_baro, has_airdata, has_gps;
    saa_imu imu;
    saa_mag mag;
    saa_baro baro;
    saa_airdata airdata;
    saa_gps gps;
    /* The simulator's avoidance guidance now (mode 0: none). */
    saa_guidance guidance;
    /* The Engage channels: the trimmed actuator positions to start from. */
    float trim[8];
} saa_step_inputs;

/* The application's control step: dt_s seconds, the inputs; writes the
 * actuator channels (aileron, elevator, rudder, throttle, spare) and what it
 * believes into *status. */
typedef void (*saa_step_fn)(void *ctx, double dt_s, const saa_step_inputs *in, float channels[8], saa_fc_status *status);
/* Sends one packet on the application's medium (framing is the medium's). */
typedef void (*saa_send_fn)(void *ctx, const saa_packet *p);

typedef enum {
    SAA_SESSION_WAITING = 0, /* no Hello yet */
    SAA_SESSION_ACCEPTED,    /* HelloAck sent, no Engage yet */
    SAA_SESSION_ENGAGED,     /* flying */
    SAA_SESSION_ENDED,       /* Bye received */
    SAA_SESSION_LOST         /* nothing heard for timeout_us */
} saa_session_state;

typedef struct {
    /* set by saa_session_init */
    uint32_t board_id;
    saa_step_fn step;
    saa_send_fn send;
    void *ctx;
    uint64_t timeout_us;
    /* state */
    saa_session_state state;
    uint8_t lockstep, bye_reason;
    uint16_t rate_hz;
    uint32_t tx_seq;
    int have_answer;
    uint32_t last_sync_seq;
    saa_packet last_status, last_actuator;
    saa_step_inputs in;
    uint32_t last_imu_seq;
    uint64_t last_t_ns;
    uint64_t last_rx_us, next_step_us;
    /* counters */
    uint32_t steps, repeated_syncs, sensor_packets, rx_bad;
} saa_session;

void saa_session_init(saa_session *s, uint32_t board_id, saa_step_fn step, saa_send_fn send, void *ctx,
                      uint64_t timeout_us);

/* One decoded packet from the simulator, at the board's clock now_us. */
void saa_session_packet(saa_session *s, const saa_packet *p, uint64_t now_us);

/* Call from the main loop: free-running steps on the board's clock, and the
 * silence time-out (the state becomes SAA_SESSION_LOST). */
void saa_session_poll(saa_session *s, uint64_t now_us);

#ifdef __cplusplus
}
#endif
#endif
