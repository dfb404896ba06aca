//! The autopilot's own ENU/NED helpers (not `plume_frames`', on purpose: see below).

use super::*;

// These NED helpers are the autopilot's own, on purpose, not plume_frames': the simulated
// autopilot stands in for the flight controller on the far side of the MAVLink link, so the
// bridge's conversions (plume_frames) are checked against an independent implementation when the
// two talk, as they would be against ArduPilot or PX4.

/// ENU vector → NED vector.
pub fn enu_to_ned(v: [f64; 3]) -> [f64; 3] {
    [v[1], v[0], -v[2]]
}

/// NED vector → ENU vector (the same swap; it is its own inverse).
pub fn ned_to_enu(v: [f64; 3]) -> [f64; 3] {
    [v[1], v[0], -v[2]]
}

/// ENU heading (CCW from east) → NED yaw (CW from north), both in (−π, π].
pub fn yaw_enu_to_ned(yaw_enu: f64) -> f64 {
    wrap_pi(FRAC_PI_2 - yaw_enu)
}

/// NED yaw → ENU heading.
pub fn yaw_ned_to_enu(yaw_ned: f64) -> f64 {
    wrap_pi(FRAC_PI_2 - yaw_ned)
}

/// ArduCopter `rotate_body_frame_to_NE`: a body-frame (forward, right) vector into (north, east)
/// by the NED yaw.
pub fn body_to_ne(fwd: f64, right: f64, yaw_ned: f64) -> (f64, f64) {
    let (s, c) = yaw_ned.sin_cos();
    (fwd * c - right * s, fwd * s + right * c)
}
