#include "saa_hil/session.h"

#include <string.h>

void saa_session_init(saa_session *s, uint32_t board_id, saa_step_fn step, saa_send_fn send, void *ctx,
                      uint64_t timeout_us) {
    memset(s, 0, sizeof(*s));
    s->board_id = board_id;
    s->step = step;
    s->send = send;
    s->ctx = ctx;
    s->timeout_us = timeout_us;
    s->lockstep = 1;
    s->rate_hz = 120;
}

static void send(saa_session *s, saa_packet *p, uint8_t kind, uint64_t t_ns) {
    p->h.kind = kind;
    p->h.version = SAA_PROTOCOL_VERSION;
    p->h.flags = 0;
    p->h.seq = s->tx_seq++;
    p->h.t_ns = t_ns;
    s->send(s->ctx, p);
}

/* One control step; fills the answer (FcStatus, Actuator) for t_ns. */
static void step(saa_session *s, double dt_s, uint32_t ack_seq, uint64_t t_ns) {
    saa_packet status, actuator;
    memset(&status, 0, sizeof(status));
    memset(&actuator, 0, sizeof(actuator));
    s->step(s->ctx, dt_s, &s->in, actuator.b.actuator.channels, &status.b.fc_status);
    s->in.has_imu = s->in.has_mag = s->in.has_baro = s->in.has_airdata = s->in.has_gps = 0;
    s->steps++;
    actuator.b.actuator.ack_seq = ack_seq;
    actuator.b.actuator.board_time_ns = t_ns;
    /* The status first: the simulator logs it with the step the Actuator ends. */
    send(s, &status, SAA_FC_STATUS, t_ns);
    send(s, &actuator, SAA_ACTUATOR, t_ns);
    s->last_status = status;
    s->last_actuator = actuator;
    s->have_answer = 1;
}

static void hello(saa_session *s, const saa_hello *h, uint64_t t_ns) {
    saa_packet ack;
    int ok = h->protocol_version == SAA_PROTOCOL_VERSION && h->role == 0;
    memset(&ack, 0, sizeof(ack));
    ack.b.hello_ack.protocol_version = SAA_PROTOCOL_VERSION;
    ack.b.hello_ack.accepted = (uint8_t)ok;
    ack.b.hello_ack.board_id = s->board_id;
    s->lockstep = h->lockstep;
    s->rate_hz = h->controller_rate_hz ? h->controller_rate_hz : 120;
    if (ok && s->state == SAA_SESSION_WAITING) s->state = SAA_SESSION_ACCEPTED;
    send(s, &ack, SAA_HELLO_ACK, t_ns);
}

void saa_session_packet(saa_session *s, const saa_packet *p, uint64_t now_us) {
    uint64_t t_ns = p->h.t_ns;
    s->last_rx_us = now_us;
    if (t_ns > s->last_t_ns) s->last_t_ns = t_ns;
    if (s->state == SAA_SESSION_LOST) s->state = s->have_answer ? SAA_SESSION_ENGAGED : SAA_SESSION_ACCEPTED;
    switch (p->h.kind) {
    case SAA_HELLO:
        hello(s, &p->b.hello, t_ns);
        break;
    case SAA_ENGAGE:
        memcpy(s->in.trim, p->b.engage.channels, sizeof(s->in.trim));
        s->state = SAA_SESSION_ENGAGED;
        s->next_step_us = now_us;
        break;
    case SAA_IMU:
        s->in.imu = p->b.imu;
        s->in.has_imu = 1;
        s->last_imu_seq = p->h.seq;
        s->sensor_packets++;
        break;
    case SAA_MAG: s->in.mag = p->b.mag; s->in.has_mag = 1; s->sensor_packets++; break;
    case SAA_BARO: s->in.baro = p->b.baro; s->in.has_baro = 1; s->sensor_packets++; break;
    case SAA_AIRDATA: s->in.airdata = p->b.airdata; s->in.has_airdata = 1; s->sensor_packets++; break;
    case SAA_GPS: s->in.gps = p->b.gps; s->in.has_gps = 1; s->sensor_packets++; break;
    case SAA_GUIDANCE: s->in.guidance = p->b.guidance; break;
    case SAA_SYNC:
        if (s->state != SAA_SESSION_ENGAGED) break;
        if (s->have_answer && p->h.seq == s->last_sync_seq) {
            /* Our answer was lost: the same again, without stepping. */
            s->repeated_syncs++;
            send(s, &s->last_status, SAA_FC_STATUS, t_ns);
            send(s, &s->last_actuator, SAA_ACTUATOR, t_ns);
            break;
        }
        s->last_sync_seq = p->h.seq;
        step(s, (double)p->b.sync.dt_ns * 1e-9, p->h.seq, t_ns);
        break;
    case SAA_HEARTBEAT: {
        saa_packet hb;
        memset(&hb, 0, sizeof(hb));
        hb.b.heartbeat.uptime_ms = (uint32_t)(now_us / 1000u);
        hb.b.heartbeat.rx_bad = (uint16_t)(s->rx_bad > 0xFFFFu ? 0xFFFFu : s->rx_bad);
        hb.b.heartbeat.state = (uint8_t)(s->state == SAA_SESSION_ENGAGED);
        send(s, &hb, SAA_HEARTBEAT, t_ns);
        break;
    }
    case SAA_BYE:
        s->bye_reason = p->b.bye.reason;
        s->state = SAA_SESSION_ENDED;
        break;
    default:
        break; /* board-to-simulator types: not ours to receive */
    }
}

void saa_session_poll(saa_session *s, uint64_t now_us) {
    if (s->state == SAA_SESSION_ENDED) return;
    if (s->timeout_us && s->last_rx_us && now_us - s->last_rx_us > s->timeout_us) {
        s->state = SAA_SESSION_LOST;
        return;
    }
    if (s->state == SAA_SESSION_ENGAGED && !s->lockstep && now_us >= s->next_step_us) {
        uint64_t period_us = 1000000u / s->rate_hz;
        s->next_step_us += period_us;
        if (s->next_step_us < now_us) s->next_step_us = now_us + period_us; /* behind: skip, do not burst */
        step(s, 1.0 / s->rate_hz, s->last_imu_seq, s->last_t_ns);
    }
}
