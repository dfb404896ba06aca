//! Frames and rotations shared by the nodes, in one place: world frames ENU and NED, body frames
//! FLU and FRD, one quaternion type, yaw and angle wrapping.
//!
//! | name | axes | used by |
//! |---|---|---|
//! | ENU (`map`) | x East, y North, z Up | ROS world frame (REP 103) |
//! | NED | x North, y East, z Down | MAVLink `LOCAL_NED`, `ATTITUDE*` |
//! | FLU (`base_link`) | x Forward, y Left, z Up | ROS body frame |
//! | FRD (`aircraft`) | x Forward, y Right, z Down | MAVLink body frame (`BODY_NED`, body rates) |
//!
//! What this follows, from MAVROS 2.x (`mavlink/mavros`, tag 2.12.0):
//!
//! - `mavros/src/lib/ftf_frame_conversions.cpp`: vectors ENU↔NED by reflection (swap x/y, negate
//!   z, "to avoid NaN/Inf floating point pollution across different axes"), vectors FLU↔FRD by the
//!   [`AIRCRAFT_BASELINK_Q`] rotation (π about x), orientations by `NED_ENU_Q * q` (world side) and
//!   `q * AIRCRAFT_BASELINK_Q` (body side), with `NED_ENU_Q = quaternion_from_rpy(π, 0, π/2)`.
//! - `mavros/src/lib/ftf_quaternion_utils.cpp`: `quaternion_from_rpy` is YPR = ZYX
//!   (`Rz(yaw) * Ry(pitch) * Rx(roll)`), and `quaternion_get_yaw` the Wikipedia atan2 formula.
//!
//! Vectors are plain `[f64; 3]`. A [`Quat`] has named components (x, y, z, w), Hamilton
//! convention, active rotation from body to world (as `geometry_msgs/Quaternion` in a pose);
//! MAVLink's (w, x, y, z) order is read and written only through [`Quat::from_wxyz`] and
//! [`Quat::to_wxyz`]. Function names say what they convert: `vector_*` for vectors,
//! `attitude_*` for orientations.
//!
//! Users: the MAVLink bridge, the mission supervisor and the message helpers of
//! `plume_interfaces`. The simulator's autopilot keeps its own NED helpers on purpose: it stands in
//! for the flight controller, so it is an independent oracle for these conversions, not a user.

use std::f64::consts::{FRAC_1_SQRT_2, FRAC_PI_2, PI};
use std::ops::{Mul, Neg};

/// A 3-vector in the frame its name says (m, m/s or rad/s as documented where used).
pub type Vec3 = [f64; 3];

/// A rotation as a quaternion with named components (ROS order x, y, z, w).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quat {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

/// MAVROS `NED_ENU_Q = quaternion_from_rpy(π, 0, π/2)`: the rotation that maps NED axes onto ENU
/// axes (and back: it is a half turn about (1, 1, 0)/√2, its own inverse as a rotation). Written
/// out exactly here — `Rz(π/2) * Rx(π)` = (x √½, y √½, z 0, w 0) — where MAVROS computes it in
/// floating point and carries ~1e-17 residues in w and z.
pub const NED_ENU_Q: Quat = Quat::new(FRAC_1_SQRT_2, FRAC_1_SQRT_2, 0.0, 0.0);

/// MAVROS `AIRCRAFT_BASELINK_Q = quaternion_from_rpy(π, 0, 0)`: a half turn about the forward
/// axis, mapping FRD (aircraft) onto FLU (base_link) and back. Exact here: (1, 0, 0, 0).
pub const AIRCRAFT_BASELINK_Q: Quat = Quat::new(1.0, 0.0, 0.0, 0.0);

impl Default for Quat {
    fn default() -> Quat {
        Quat::IDENTITY
    }
}

impl Quat {
    /// The identity rotation.
    pub const IDENTITY: Quat = Quat::new(0.0, 0.0, 0.0, 1.0);

    pub const fn new(x: f64, y: f64, z: f64, w: f64) -> Quat {
        Quat { x, y, z, w }
    }

    /// From MAVLink's order (w, x, y, z), as in ATTITUDE_QUATERNION's q1..q4.
    pub const fn from_wxyz(q: [f64; 4]) -> Quat {
        Quat::new(q[1], q[2], q[3], q[0])
    }

    /// To MAVLink's order (w, x, y, z).
    pub const fn to_wxyz(self) -> [f64; 4] {
        [self.w, self.x, self.y, self.z]
    }

    /// Roll, pitch, yaw (rad), ZYX / YPR as MAVROS `quaternion_from_rpy` (and tf2 `setRPY`):
    /// `Rz(yaw) * Ry(pitch) * Rx(roll)`.
    pub fn from_rpy(roll_rad: f64, pitch_rad: f64, yaw_rad: f64) -> Quat {
        let (sr, cr) = (roll_rad * 0.5).sin_cos();
        let (sp, cp) = (pitch_rad * 0.5).sin_cos();
        let (sy, cy) = (yaw_rad * 0.5).sin_cos();
        Quat::new(sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)
    }

    /// A rotation about z by `yaw_rad` (level).
    pub fn from_yaw(yaw_rad: f64) -> Quat {
        let (s, c) = (yaw_rad * 0.5).sin_cos();
        Quat::new(0.0, 0.0, s, c)
    }

    /// Roll, pitch, yaw (rad) of a unit quaternion, ZYX: roll, yaw in (−π, π], pitch in
    /// [−π/2, π/2] (the tf2 `getRPY` ranges). MAVROS's `quaternion_to_rpy` uses Eigen
    /// `eulerAngles(2, 1, 0)`, which returns the same rotation with other ranges (yaw in [0, π]);
    /// compare rotations, not angles, across the two.
    pub fn rpy(self) -> Vec3 {
        let Quat { x, y, z, w } = self;
        let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
        let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
        [roll, pitch, self.yaw()]
    }

    /// Yaw (rad, in (−π, π]), MAVROS `quaternion_get_yaw`: `atan2(2(wz + xy), 1 − 2(y² + z²))`.
    /// For an ENU orientation that is the ENU heading, 0 = facing East.
    pub fn yaw(self) -> f64 {
        let Quat { x, y, z, w } = self;
        (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
    }

    /// Conjugate (the inverse of a unit quaternion).
    pub fn conj(self) -> Quat {
        Quat::new(-self.x, -self.y, -self.z, self.w)
    }

    /// Euclidean norm.
    pub fn norm(self) -> f64 {
        (self.x * self.x + self.y * self.y + self.z * self.z + self.w * self.w).sqrt()
    }

    /// Whether `self` and `other` are the same rotation within `eps` per component: equal, or
    /// equal with every sign flipped (q and −q rotate alike).
    pub fn same_rotation(self, other: Quat, eps: f64) -> bool {
        let close = |a: Quat, b: Quat| a.to_wxyz().iter().zip(b.to_wxyz().iter()).all(|(x, y)| (x - y).abs() <= eps);
        close(self, other) || close(self, -other)
    }

    /// All four components finite.
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.z.is_finite() && self.w.is_finite()
    }

    /// Rotate vector `v` by this unit quaternion (`q v q*`), e.g. body → world.
    pub fn rotate(self, v: Vec3) -> Vec3 {
        let u = [self.x, self.y, self.z];
        let t = cross(u, v).map(|c| 2.0 * c);
        let ut = cross(u, t);
        [v[0] + self.w * t[0] + ut[0], v[1] + self.w * t[1] + ut[1], v[2] + self.w * t[2] + ut[2]]
    }
}

/// Hamilton product `a * b` (apply `b` first, then `a`).
impl Mul for Quat {
    type Output = Quat;
    fn mul(self, b: Quat) -> Quat {
        let a = self;
        Quat::new(
            a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
            a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x,
            a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w,
            a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z,
        )
    }
}

/// Every component negated: the same rotation.
impl Neg for Quat {
    type Output = Quat;
    fn neg(self) -> Quat {
        Quat::new(-self.x, -self.y, -self.z, -self.w)
    }
}

fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

// ---------------------------------------------------------------------------------------------
// Vectors

/// World vector ENU → NED: `(y, x, −z)` (MAVROS `transform_frame_enu_ned`, by reflection).
pub fn vector_enu_to_ned(v: Vec3) -> Vec3 {
    [v[1], v[0], -v[2]]
}

/// World vector NED → ENU: `(y, x, −z)` (MAVROS `transform_frame_ned_enu`; the same map).
pub fn vector_ned_to_enu(v: Vec3) -> Vec3 {
    [v[1], v[0], -v[2]]
}

/// Body vector FLU (base_link) → FRD (aircraft): `(x, −y, −z)` (MAVROS
/// `transform_frame_baselink_aircraft`, the `AIRCRAFT_BASELINK_Q` half turn written out).
pub fn vector_flu_to_frd(v: Vec3) -> Vec3 {
    [v[0], -v[1], -v[2]]
}

/// Body vector FRD (aircraft) → FLU (base_link): `(x, −y, −z)` (MAVROS
/// `transform_frame_aircraft_baselink`).
pub fn vector_frd_to_flu(v: Vec3) -> Vec3 {
    [v[0], -v[1], -v[2]]
}

/// A vector in the level body frame (x forward, y left, z up) → ENU, for a vehicle with ENU yaw
/// `yaw_rad` (0 = facing East, counter-clockwise positive). Roll and pitch are left out: this is
/// for velocity commands in the level body frame.
pub fn vector_level_flu_to_enu(v: Vec3, yaw_rad: f64) -> Vec3 {
    let (s, c) = yaw_rad.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]]
}

/// True when all three components are finite (no NaN, no ±inf).
pub fn finite3(v: Vec3) -> bool {
    v.iter().all(|c| c.is_finite())
}

// ---------------------------------------------------------------------------------------------
// Orientations

/// MAVROS `transform_orientation_ned_enu` / `_enu_ned`: `NED_ENU_Q * q` (changes the world frame
/// the orientation is expressed in; the body frame is untouched).
pub fn orientation_ned_enu(q: Quat) -> Quat {
    NED_ENU_Q * q
}

/// MAVROS `transform_orientation_aircraft_baselink` / `_baselink_aircraft`:
/// `q * AIRCRAFT_BASELINK_Q` (changes the body frame FRD ↔ FLU; the world frame is untouched).
pub fn orientation_aircraft_baselink(q: Quat) -> Quat {
    q * AIRCRAFT_BASELINK_Q
}

/// Attitude of the aircraft (FRD body in NED) → attitude of base_link (FLU body in ENU), as
/// MAVROS `imu.cpp` does it: `transform_orientation_aircraft_baselink(
/// transform_orientation_ned_enu(q))` = `NED_ENU_Q * q * AIRCRAFT_BASELINK_Q`.
///
/// The sign is MAVROS's: level and facing north (NED identity) gives (0, 0, −√½, −√½), which is
/// the ENU yaw = π/2 rotation with both signs flipped (the same rotation). Nothing is normalised.
pub fn attitude_ned_frd_to_enu_flu(q_ned_aircraft: Quat) -> Quat {
    orientation_aircraft_baselink(orientation_ned_enu(q_ned_aircraft))
}

/// Inverse of [`attitude_ned_frd_to_enu_flu`]: base_link (FLU in ENU) → aircraft (FRD in NED),
/// as MAVROS does for outgoing attitudes: `transform_orientation_enu_ned(
/// transform_orientation_baselink_aircraft(q))`. Exact inverse, sign included (both static
/// quaternions square to −1).
pub fn attitude_enu_flu_to_ned_frd(q_enu_baselink: Quat) -> Quat {
    orientation_ned_enu(orientation_aircraft_baselink(q_enu_baselink))
}

// ---------------------------------------------------------------------------------------------
// Angles

/// Wrap an angle (rad) into (−π, π].
pub fn wrap_pi(a_rad: f64) -> f64 {
    let mut a = a_rad % (2.0 * PI);
    if a <= -PI {
        a += 2.0 * PI;
    } else if a > PI {
        a -= 2.0 * PI;
    }
    a
}

/// Yaw ENU (rad, 0 = facing East, counter-clockwise positive) → yaw NED (rad, 0 = facing North,
/// clockwise positive): `π/2 − yaw`, wrapped to (−π, π].
pub fn yaw_enu_to_ned(yaw_enu_rad: f64) -> f64 {
    wrap_pi(FRAC_PI_2 - yaw_enu_rad)
}

/// Yaw NED → yaw ENU (rad): `π/2 − yaw`, wrapped to (−π, π] (the map is its own inverse).
pub fn yaw_ned_to_enu(yaw_ned_rad: f64) -> f64 {
    wrap_pi(FRAC_PI_2 - yaw_ned_rad)
}

/// Yaw rate ENU/FLU (rad/s, about Up) → NED/FRD (rad/s, about Down): negated. MAVROS gets the same
/// from `transform_frame_ned_enu((0, 0, r)).z` (LOCAL_NED) or
/// `transform_frame_baselink_aircraft((0, 0, r)).z` (BODY_NED).
pub fn yaw_rate_enu_to_ned(rate_radps: f64) -> f64 {
    -rate_radps
}

/// Yaw rate NED/FRD → ENU/FLU (rad/s): negated.
pub fn yaw_rate_ned_to_enu(rate_radps: f64) -> f64 {
    -rate_radps
}

#[cfg(test)]
mod tests {
    use super::*;

    const EPS: f64 = 1e-12;

    fn close3(a: Vec3, b: Vec3, eps: f64) -> bool {
        a.iter().zip(b.iter()).all(|(x, y)| (x - y).abs() <= eps)
    }

    fn close4(a: Quat, b: Quat, eps: f64) -> bool {
        a.to_wxyz().iter().zip(b.to_wxyz().iter()).all(|(x, y)| (x - y).abs() <= eps)
    }

    /// Deterministic xorshift64* in [-1, 1): no rand dependency, same cases every run.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            let r = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
            (r >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        }
        fn unit_quat(&mut self) -> Quat {
            loop {
                let q = Quat::new(self.next(), self.next(), self.next(), self.next());
                let n = q.norm();
                if n > 0.1 {
                    return Quat::new(q.x / n, q.y / n, q.z / n, q.w / n);
                }
            }
        }
        fn vec3(&mut self) -> Vec3 {
            [self.next() * 10.0, self.next() * 10.0, self.next() * 10.0]
        }
    }

    #[test]
    fn vectors_hand_cases() {
        assert_eq!(vector_enu_to_ned([1.0, 2.0, 3.0]), [2.0, 1.0, -3.0]);
        assert_eq!(vector_ned_to_enu([2.0, 1.0, -3.0]), [1.0, 2.0, 3.0]);
        assert_eq!(vector_flu_to_frd([1.0, 0.5, 0.2]), [1.0, -0.5, -0.2]);
        assert_eq!(vector_frd_to_flu([1.0, -0.5, -0.2]), [1.0, 0.5, 0.2]);
        assert!(finite3([1.0, -2.0, 0.0]));
        assert!(!finite3([f64::NAN, 0.0, 0.0]) && !finite3([0.0, f64::INFINITY, 0.0]) && !finite3([0.0, 0.0, f64::NEG_INFINITY]));
    }

    #[test]
    fn level_body_to_enu_by_yaw() {
        let fwd_left_up = [1.0, 0.5, 0.2];
        // Facing east: forward is east, left is north.
        assert!(close3(vector_level_flu_to_enu(fwd_left_up, 0.0), [1.0, 0.5, 0.2], EPS));
        // Facing north: forward is north, left is west.
        assert!(close3(vector_level_flu_to_enu(fwd_left_up, FRAC_PI_2), [-0.5, 1.0, 0.2], EPS));
        // Facing south (the simulator's plume blows north; upwind is south): left is east.
        assert!(close3(vector_level_flu_to_enu(fwd_left_up, -FRAC_PI_2), [0.5, -1.0, 0.2], EPS));
        // The same as rotating by the yaw quaternion.
        for k in -10..=10 {
            let y = f64::from(k) * 0.37;
            assert!(close3(vector_level_flu_to_enu(fwd_left_up, y), Quat::from_yaw(y).rotate(fwd_left_up), EPS));
        }
    }

    #[test]
    fn static_quaternions_match_mavros_rpy_definitions() {
        // NED_ENU_Q = quaternion_from_rpy(π, 0, π/2), AIRCRAFT_BASELINK_Q = from_rpy(π, 0, 0).
        assert!(close4(Quat::from_rpy(PI, 0.0, FRAC_PI_2), NED_ENU_Q, 1e-15));
        assert!(close4(Quat::from_rpy(PI, 0.0, 0.0), AIRCRAFT_BASELINK_Q, 1e-15));
        // Both are half turns: q * q = −1.
        assert!(close4(NED_ENU_Q * NED_ENU_Q, Quat::new(0.0, 0.0, 0.0, -1.0), 1e-15));
        assert!(close4(AIRCRAFT_BASELINK_Q * AIRCRAFT_BASELINK_Q, Quat::new(0.0, 0.0, 0.0, -1.0), 0.0));
    }

    #[test]
    fn reflections_equal_the_static_rotations() {
        // MAVROS uses reflections for ENU↔NED vectors and the affine rotation for FLU↔FRD; both
        // must agree with rotating by the static quaternions.
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        for _ in 0..100 {
            let v = rng.vec3();
            assert!(close3(NED_ENU_Q.rotate(v), vector_ned_to_enu(v), 1e-12));
            assert!(close3(AIRCRAFT_BASELINK_Q.rotate(v), vector_frd_to_flu(v), 1e-12));
        }
    }

    #[test]
    fn mavlink_order() {
        let q = Quat::from_wxyz([0.9, 0.1, 0.2, 0.3]);
        assert_eq!((q.x, q.y, q.z, q.w), (0.1, 0.2, 0.3, 0.9));
        assert_eq!(q.to_wxyz(), [0.9, 0.1, 0.2, 0.3]);
        assert_eq!(Quat::default(), Quat::IDENTITY);
        assert!(q.same_rotation(-q, 0.0) && !q.same_rotation(q.conj(), 1e-3));
    }

    #[test]
    fn yaw_enu_ned() {
        assert!((yaw_enu_to_ned(0.0) - FRAC_PI_2).abs() < EPS); // facing east
        assert!((yaw_ned_to_enu(FRAC_PI_2)).abs() < EPS);
        assert!((yaw_ned_to_enu(0.0) - FRAC_PI_2).abs() < EPS); // facing north
        assert!((yaw_enu_to_ned(PI) - -FRAC_PI_2).abs() < EPS); // facing west
        assert!((yaw_enu_to_ned(-FRAC_PI_2) - PI).abs() < EPS); // facing south: wrapped to +π
        for k in -20..=20 {
            let y = f64::from(k) * 0.3;
            let back = yaw_ned_to_enu(yaw_enu_to_ned(y));
            assert!((back - wrap_pi(y)).abs() < 1e-12, "{y}");
            let w = yaw_enu_to_ned(y);
            assert!(w > -PI && w <= PI);
            assert!((Quat::from_yaw(y).yaw() - wrap_pi(y)).abs() < 1e-12, "{y}");
        }
        assert_eq!(yaw_rate_enu_to_ned(0.2), -0.2);
        assert_eq!(yaw_rate_ned_to_enu(-0.2), 0.2);
    }

    #[test]
    fn north_level_is_enu_yaw_half_pi() {
        let s = FRAC_1_SQRT_2; // cos(π/4) = sin(π/4)
        let q_enu = attitude_ned_frd_to_enu_flu(Quat::IDENTITY);
        // MAVROS's sign: NED_ENU_Q * AIRCRAFT_BASELINK_Q = (0, 0, −√½, −√½).
        assert!(close4(q_enu, Quat::new(0.0, 0.0, -s, -s), EPS), "{q_enu:?}");
        // The same rotation as ENU yaw π/2 (w = cos π/4, z = sin π/4).
        assert!(q_enu.same_rotation(Quat::new(0.0, 0.0, s, s), EPS));
        assert!(q_enu.same_rotation(Quat::from_rpy(0.0, 0.0, FRAC_PI_2), EPS));
        assert!((q_enu.yaw() - FRAC_PI_2).abs() < EPS);
        // And back, sign included.
        assert!(close4(attitude_enu_flu_to_ned_frd(q_enu), Quat::IDENTITY, EPS));
        assert!(attitude_enu_flu_to_ned_frd(Quat::new(0.0, 0.0, s, s)).same_rotation(Quat::IDENTITY, EPS));
    }

    #[test]
    fn nose_up_pitch_flips_sign_in_enu() {
        // NED/FRD pitch +10° is nose up (rotation about Right); in ENU/FLU the pitch axis is
        // Left, so nose up is −10°. Facing north → ENU yaw π/2.
        let p = 10f64.to_radians();
        let q_enu = attitude_ned_frd_to_enu_flu(Quat::from_rpy(0.0, p, 0.0));
        let rpy = q_enu.rpy();
        assert!(close3(rpy, [0.0, -p, FRAC_PI_2], 1e-12), "{rpy:?}");
        // Physically: the nose (body x) points up in both frames.
        let nose_enu = q_enu.rotate([1.0, 0.0, 0.0]);
        assert!(nose_enu[2] > 0.0 && (nose_enu[2] - p.sin()).abs() < EPS);
        assert!((nose_enu[1] - p.cos()).abs() < EPS); // north = ENU y
    }

    #[test]
    fn right_roll_90() {
        // NED roll +90°: right wing down. FLU roll +90° about Forward moves Left wing up: same.
        let q_enu = attitude_ned_frd_to_enu_flu(Quat::from_rpy(FRAC_PI_2, 0.0, 0.0));
        let rpy = q_enu.rpy();
        assert!(close3(rpy, [FRAC_PI_2, 0.0, FRAC_PI_2], 1e-9), "{rpy:?}");
        // The left wing (FLU +y) points up in ENU.
        let left = q_enu.rotate([0.0, 1.0, 0.0]);
        assert!(close3(left, [0.0, 0.0, 1.0], EPS), "{left:?}");
    }

    #[test]
    fn euler_general_rule() {
        // For moderate angles: ENU rpy = (roll, −pitch, π/2 − yaw).
        for &(r, p, y) in &[(0.1, 0.2, 0.3), (-0.4, 0.5, -2.0), (0.7, -0.3, 3.0)] {
            let rpy = attitude_ned_frd_to_enu_flu(Quat::from_rpy(r, p, y)).rpy();
            assert!(close3(rpy, [r, -p, yaw_ned_to_enu(y)], 1e-12), "{rpy:?}");
            let back = Quat::from_rpy(r, p, y).rpy();
            assert!(close3(back, [r, p, y], 1e-12));
        }
    }

    #[test]
    fn random_quaternion_round_trips() {
        let mut rng = Rng(12345);
        for _ in 0..1000 {
            let q = rng.unit_quat();
            let e = attitude_ned_frd_to_enu_flu(q);
            assert!((e.norm() - 1.0).abs() < 1e-12);
            assert!(close4(attitude_enu_flu_to_ned_frd(e), q, 1e-12));
            assert!(close4(attitude_ned_frd_to_enu_flu(attitude_enu_flu_to_ned_frd(q)), q, 1e-12));
            assert!(close4(q * q.conj(), Quat::IDENTITY, 1e-12));
            // Physical consistency: a body vector seen in the world is the same arrow.
            let v_frd = rng.vec3();
            let world_ned = q.rotate(v_frd);
            let world_enu = e.rotate(vector_frd_to_flu(v_frd));
            assert!(close3(world_enu, vector_ned_to_enu(world_ned), 1e-11));
            // The ZYX yaw follows the yaw rule whatever roll and pitch are.
            assert!((wrap_pi(e.yaw() - yaw_ned_to_enu(q.yaw()))).abs() < 1e-9);
        }
    }

    #[test]
    fn wrapping() {
        assert!((wrap_pi(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_pi(-PI) - PI).abs() < 1e-12);
        assert!((wrap_pi(0.5) - 0.5).abs() < EPS);
        assert!((wrap_pi(-7.0) - (-7.0 + 2.0 * PI)).abs() < 1e-12);
        assert!(Quat::IDENTITY.is_finite() && !Quat::new(f64::NAN, 0.0, 0.0, 1.0).is_finite());
    }
}
