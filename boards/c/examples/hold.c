#include "hold.h"

#include <math.h>
#include <string.h>

#define G0 9.80665
#define PI 3.14159265358979323846

static double clamp(double x, double lo, double hi) { return x < lo ? lo : x > hi ? hi : x; }
static double wrap_pi(double a) {
    while (a > PI) a -= 2 * PI;
    while (a < -PI) a += 2 * PI;
    return a;
}

void hold_init(hold_state *h) {
    memset(h, 0, sizeof(*h));
    h->q[0] = 1.0;
}

/* r = R(q) v: body to NED. */
static void rotate(const double q[4], const double v[3], double r[3]) {
    double w = q[0], x = q[1], y = q[2], z = q[3];
    r[0] = (1 - 2 * (y * y + z * z)) * v[0] + 2 * (x * y - w * z) * v[1] + 2 * (x * z + w * y) * v[2];
    r[1] = 2 * (x * y + w * z) * v[0] + (1 - 2 * (x * x + z * z)) * v[1] + 2 * (y * z - w * x) * v[2];
    r[2] = 2 * (x * z - w * y) * v[0] + 2 * (y * z + w * x) * v[1] + (1 - 2 * (x * x + y * y)) * v[2];
}

static void euler(const double q[4], double *roll, double *pitch, double *yaw) {
    double w = q[0], x = q[1], y = q[2], z = q[3];
    *roll = atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y));
    *pitch = asin(clamp(2 * (w * y - z * x), -1, 1));
    *yaw = atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z));
}

/* Level attitude from the accelerometer (yaw 0: the course comes from GPS). */
static void attitude_init(hold_state *h, const float a[3]) {
    double roll = atan2(-a[1], -a[2]), pitch = atan2(a[0], sqrt((double)a[1] * a[1] + (double)a[2] * a[2]));
    double cr = cos(roll / 2), sr = sin(roll / 2), cp = cos(pitch / 2), sp = sin(pitch / 2);
    h->q[0] = cr * cp;
    h->q[1] = sr * cp;
    h->q[2] = cr * sp;
    h->q[3] = -sr * sp;
    h->attitude_ready = 1;
}

/* One Mahony step: the measured "up" (specific force less ω × v) against the predicted one. */
static void attitude_update(hold_state *h, double dt, const float gyro[3], const float accel[3]) {
    double w[3], f[3], up_body[3], e[3] = {0, 0, 0}, n, qd[4], *q = h->q, down[3] = {0, 0, -1}, qi[4];
    int i;
    for (i = 0; i < 3; i++) w[i] = gyro[i] - h->gyro_bias[i];
    /* ω × (V, 0, 0) = (0, ω_z V, -ω_y V) */
    f[0] = accel[0];
    f[1] = accel[1] - w[2] * h->airspeed_mps;
    f[2] = accel[2] + w[1] * h->airspeed_mps;
    n = sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]);
    /* predicted up in body axes: R^T (0, 0, -1) */
    qi[0] = q[0]; qi[1] = -q[1]; qi[2] = -q[2]; qi[3] = -q[3];
    rotate(qi, down, up_body);
    if (n > 4.0 && n < 16.0) {
        double m[3] = {f[0] / n, f[1] / n, f[2] / n};
        e[0] = m[1] * up_body[2] - m[2] * up_body[1];
        e[1] = m[2] * up_body[0] - m[0] * up_body[2];
        e[2] = m[0] * up_body[1] - m[1] * up_body[0];
    }
    for (i = 0; i < 3; i++) {
        h->gyro_bias[i] -= 0.1 * e[i] * dt;
        w[i] += e[i];
    }
    qd[0] = 0.5 * (-q[1] * w[0] - q[2] * w[1] - q[3] * w[2]);
    qd[1] = 0.5 * (q[0] * w[0] + q[2] * w[2] - q[3] * w[1]);
    qd[2] = 0.5 * (q[0] * w[1] - q[1] * w[2] + q[3] * w[0]);
    qd[3] = 0.5 * (q[0] * w[2] + q[1] * w[1] - q[2] * w[0]);
    for (i = 0; i < 4; i++) q[i] += qd[i] * dt;
    n = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    for (i = 0; i < 4; i++) q[i] /= n;
}

static double pressure_altitude_m(double static_pa) {
    return 288.15 / 0.0065 * (1.0 - pow(static_pa / 101325.0, 1.0 / 5.255877));
}

static void sense(hold_state *h, double dt, const saa_step_inputs *in) {
    if (in->has_airdata) {
        double cas = sqrt(2.0 * (in->airdata.differential_pa > 0 ? in->airdata.differential_pa : 0) / 1.225);
        h->airspeed_mps = h->have_airspeed ? h->airspeed_mps + 0.3 * (cas - h->airspeed_mps) : cas;
        h->have_airspeed = 1;
    }
    if (in->has_baro) {
        h->baro_alt_m = pressure_altitude_m(in->baro.static_pa);
        if (!h->have_baro) h->alt_m = h->baro_alt_m;
        h->have_baro = 1;
    }
    if (in->has_imu) {
        double a[3] = {in->imu.accel_body_mps2[0], in->imu.accel_body_mps2[1], in->imu.accel_body_mps2[2]}, a_ned[3];
        if (!h->attitude_ready) attitude_init(h, in->imu.accel_body_mps2);
        else attitude_update(h, dt, in->imu.gyro_body_radps, in->imu.accel_body_mps2);
        rotate(h->q, a, a_ned);
        if (h->have_baro) {
            double err = h->baro_alt_m - h->alt_m, climb_accel = -(a_ned[2] + G0);
            h->climb_mps += (climb_accel + 0.5 * err) * dt;
            h->alt_m += (h->climb_mps + 1.2 * err) * dt;
        }
        h->last_imu = in->imu;
        h->have_imu = 1;
    }
    if (in->has_gps && in->gps.fix_type == 3) {
        double vn = in->gps.vel_ned_mmps[0] * 1e-3, ve = in->gps.vel_ned_mmps[1] * 1e-3, roll, pitch, yaw;
        if (hypot(vn, ve) > 5.0) {
            euler(h->q, &roll, &pitch, &yaw);
            h->gps_course_rad = atan2(ve, vn);
            h->yaw_at_gps_rad = yaw;
            h->have_course = 1;
        }
    }
}

void hold_step(void *ctx, double dt, const saa_step_inputs *in, float ch[8], saa_fc_status *st) {
    hold_state *h = ctx;
    double roll, pitch, yaw, course, course_cmd, alt_cmd, speed_cmd, p, q, r;
    double bank_cmd, bank_err, aileron, rudder, alt_err, pitch_cmd, pitch_err, elevator, speed_err, throttle;
    const saa_guidance *g = &in->guidance;
    int i;
    sense(h, dt, in);
    for (i = 0; i < 8; i++) ch[i] = i < 4 ? in->trim[i] : 0.0f;
    /* Hold the trim until attitude, altitude, airspeed and the GPS course are known. */
    if (!h->attitude_ready || !h->have_baro || !h->have_airspeed || !h->have_imu || !h->have_course) return;
    euler(h->q, &roll, &pitch, &yaw);
    course = wrap_pi(h->gps_course_rad + wrap_pi(yaw - h->yaw_at_gps_rad));
    if (!h->targets_set) {
        h->target_course_rad = course;
        h->target_alt_m = h->alt_m;
        h->target_airspeed_mps = h->airspeed_mps;
        h->targets_set = 1;
    }
    course_cmd = (g->mode && (g->valid & SAA_GUIDANCE_COURSE)) ? g->course_rad : h->target_course_rad;
    alt_cmd = (g->mode && (g->valid & SAA_GUIDANCE_ALTITUDE)) ? g->altitude_m : h->target_alt_m;
    speed_cmd = (g->mode && (g->valid & SAA_GUIDANCE_AIRSPEED)) ? g->airspeed_mps : h->target_airspeed_mps;
    p = h->last_imu.gyro_body_radps[0] - h->gyro_bias[0];
    q = h->last_imu.gyro_body_radps[1] - h->gyro_bias[1];
    r = h->last_imu.gyro_body_radps[2] - h->gyro_bias[2];
    /* Lateral: course -> bank -> aileron; washed-out yaw rate -> rudder. */
    bank_cmd = clamp(1.2 * wrap_pi(course_cmd - course), -35 * PI / 180, 35 * PI / 180);
    bank_err = bank_cmd - roll;
    h->int_bank = clamp(h->int_bank + bank_err * dt, -0.3, 0.3);
    aileron = in->trim[0] + 1.2 * bank_err + 0.2 * h->int_bank - 0.15 * p;
    h->yaw_washout += (r - h->yaw_washout) * dt;
    rudder = in->trim[2] + 0.4 * (r - h->yaw_washout);
    /* Longitudinal: altitude -> pitch -> elevator (negative: nose up); airspeed -> throttle. */
    alt_err = alt_cmd - h->alt_m;
    h->int_alt = clamp(h->int_alt + alt_err * dt, -100, 100);
    pitch_cmd = clamp(0.012 * alt_err + 0.002 * h->int_alt - 0.03 * h->climb_mps, -15 * PI / 180, 15 * PI / 180);
    pitch_err = pitch_cmd - pitch;
    h->int_pitch = clamp(h->int_pitch + pitch_err * dt, -0.5, 0.5);
    elevator = in->trim[1] - (2.0 * pitch_err + 0.5 * h->int_pitch - 0.25 * q) - 0.08 * (1.0 / fmax(cos(roll), 0.5) - 1.0);
    speed_err = speed_cmd - h->airspeed_mps;
    h->int_speed = clamp(h->int_speed + speed_err * dt, -10, 10);
    throttle = in->trim[3] + 0.08 * speed_err + 0.03 * h->int_speed;
    ch[0] = (float)clamp(aileron, -1, 1);
    ch[1] = (float)clamp(elevator, -1, 1);
    ch[2] = (float)clamp(rudder, -1, 1);
    ch[3] = (float)clamp(throttle, 0, 1);
    st->roll_rad = (float)roll;
    st->pitch_rad = (float)pitch;
    st->yaw_rad = (float)yaw;
    st->course_rad = (float)course;
    st->altitude_m = (float)h->alt_m;
    st->climb_rate_mps = (float)h->climb_mps;
    st->airspeed_mps = (float)h->airspeed_mps;
    st->target_course_rad = (float)course_cmd;
    st->target_altitude_m = (float)alt_cmd;
    st->target_airspeed_mps = (float)speed_cmd;
    st->mode = g->mode ? 3 : 1;
    st->engaged = 1;
    st->waypoint = 0xFFFF;
}
