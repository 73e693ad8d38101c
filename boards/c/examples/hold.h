/* The example board's control law: an attitude estimate (a Mahony filter on
 * the gyro and the accelerometer, corrected for the turn's centripetal
 * acceleration), a baro/inertial altitude, then course → bank → aileron,
 * altitude → pitch → elevator, airspeed → throttle, holding what it flew at
 * engagement unless the simulator's guidance says otherwise. Gains of
 * saa-hil's own emulator autopilot, which fly saa_uav. */
#ifndef SAA_EXAMPLE_HOLD_H
#define SAA_EXAMPLE_HOLD_H

#include "saa_hil/session.h"

typedef struct {
    double q[4];         /* NED <- body, w x y z */
    double gyro_bias[3]; /* rad/s */
    int attitude_ready;
    int have_baro, have_airspeed, have_imu, targets_set;
    double baro_alt_m, alt_m, climb_mps, airspeed_mps;
    int have_course;
    double gps_course_rad, yaw_at_gps_rad;
    double target_course_rad, target_alt_m, target_airspeed_mps;
    double int_bank, int_alt, int_pitch, int_speed, yaw_washout;
    saa_imu last_imu;
} hold_state;

void hold_init(hold_state *h);
/* The session's step callback (ctx: a hold_state). */
void hold_step(void *ctx, double dt_s, const saa_step_inputs *in, float channels[8], saa_fc_status *status);

#endif
