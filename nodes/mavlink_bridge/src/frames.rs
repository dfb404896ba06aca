//! Frame conversions of the bridge, in one place (STYLE: "frame conversions in one small module with
//! its own tests, never inline").
//!
//! Frames, as MAVROS names them:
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
//!   `AIRCRAFT_BASELINK_Q` rotation (π about x), orientations by `NED_ENU_Q * q` (world side) and
//!   `q * AIRCRAFT_BASELINK_Q` (body side), with `NED_ENU_Q = quaternion_from_rpy(π, 0, π/2)`.
//! - `mavros/src/lib/ftf_quaternion_utils.cpp`: `quaternion_from_rpy` is YPR = ZYX
//!   (`Rz(yaw) * Ry(pitch) * Rx(roll)`), and `quaternion_get_yaw` the Wikipedia atan2 formula.
//! - `mavros/src/plugins/setpoint_velocity.cpp`: the velocity setpoint (type mask, frame,
//!   `mav_frame` parameter, yaw rate transform).
//! - `mavros/src/plugins/imu.cpp` (ATTITUDE_QUATERNION → `imu/data`, the orientation also used by
//!   `local_position/pose`), `mavros/src/plugins/local_position.cpp` (LOCAL_POSITION_NED) and
//!   `mavros/src/plugins/global_position.cpp` (`compass_hdg`, `rel_alt`).
//!
//! Vectors are plain `[f64; 3]`; quaternions are `[f64; 4]` in ROS order **(x, y, z, w)**, Hamilton
//! convention, active rotation from body to world (as `geometry_msgs/Quaternion` in a pose).
//! MAVLink's ATTITUDE_QUATERNION orders them (w, x, y, z): only [`attitude_quaternion_to_enu`]
//! reads that order.

use std::f64::consts::{FRAC_1_SQRT_2, FRAC_PI_2, PI};

use mavlink::dialects::ardupilotmega::{
    MavFrame, PositionTargetTypemask, ATTITUDE_DATA, ATTITUDE_QUATERNION_DATA,
    GLOBAL_POSITION_INT_DATA, LOCAL_POSITION_NED_DATA, SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use plume_interfaces::geometry_msgs::{Point, Quaternion, Vector3};

/// A 3-vector in the frame its name says (m, m/s or rad/s as documented where used).
pub type Vec3 = [f64; 3];

/// A unit quaternion in ROS order (x, y, z, w).
pub type Quat = [f64; 4];

/// The identity rotation (x, y, z, w).
pub const QUAT_IDENTITY: Quat = [0.0, 0.0, 0.0, 1.0];

/// MAVROS `NED_ENU_Q = quaternion_from_rpy(π, 0, π/2)`: the rotation that maps NED axes onto ENU
/// axes (and back: it is a half turn about (1, 1, 0)/√2, its own inverse as a rotation). Written
/// out exactly here — `Rz(π/2) * Rx(π)` = (x √½, y √½, z 0, w 0) — where MAVROS computes it in
/// floating point and carries ~1e-17 residues in w and z.
pub const NED_ENU_Q: Quat = [FRAC_1_SQRT_2, FRAC_1_SQRT_2, 0.0, 0.0];

/// MAVROS `AIRCRAFT_BASELINK_Q = quaternion_from_rpy(π, 0, 0)`: a half turn about the forward
/// axis, mapping FRD (aircraft) onto FLU (base_link) and back. Exact here: (1, 0, 0, 0).
pub const AIRCRAFT_BASELINK_Q: Quat = [1.0, 0.0, 0.0, 0.0];

/// Type mask MAVROS's setpoint_velocity sends: `(1 << 10) | (7 << 6) | (7 << 0)` — ignore
/// position x/y/z (bits 0–2), acceleration x/y/z (bits 6–8) and yaw (bit 10); use velocity
/// (bits 3–5 clear) and yaw rate (bit 11 clear). Force (bit 9) clear. = 0x5C7 = 1479.
pub const VELOCITY_TYPE_MASK: u16 = (1 << 10) | (7 << 6) | 7;

/// `GLOBAL_POSITION_INT.hdg` value for "unknown" (UINT16_MAX).
pub const HDG_UNKNOWN: u16 = u16::MAX;

/// Errors of this module (only the `mav_frame` parameter can be wrong: the conversions are total).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// The `mav_frame` parameter names a frame the velocity setpoint does not support.
    #[error(
        "mav_frame {0:?} not supported for velocity setpoints (LOCAL_NED, LOCAL_OFFSET_NED, BODY_NED, BODY_OFFSET_NED)"
    )]
    UnsupportedMavFrame(String),
}

// ---------------------------------------------------------------------------------------------
// Vectors
// ---------------------------------------------------------------------------------------------

/// World vector ENU → NED: `(y, x, −z)` (MAVROS `transform_frame_enu_ned`, by reflection).
pub fn enu_to_ned_vec(v: Vec3) -> Vec3 {
    [v[1], v[0], -v[2]]
}

/// World vector NED → ENU: `(y, x, −z)` (MAVROS `transform_frame_ned_enu`; the same map).
pub fn ned_to_enu_vec(v: Vec3) -> Vec3 {
    [v[1], v[0], -v[2]]
}

/// Body vector FLU (base_link) → FRD (aircraft): `(x, −y, −z)` (MAVROS
/// `transform_frame_baselink_aircraft`, the `AIRCRAFT_BASELINK_Q` half turn written out).
pub fn flu_to_frd(v: Vec3) -> Vec3 {
    [v[0], -v[1], -v[2]]
}

/// Body vector FRD (aircraft) → FLU (base_link): `(x, −y, −z)` (MAVROS
/// `transform_frame_aircraft_baselink`).
pub fn frd_to_flu(v: Vec3) -> Vec3 {
    [v[0], -v[1], -v[2]]
}

/// True when all three components are finite (no NaN, no ±inf). Callers drop setpoints that fail.
pub fn finite3(v: Vec3) -> bool {
    v.iter().all(|c| c.is_finite())
}

// ---------------------------------------------------------------------------------------------
// Quaternions
// ---------------------------------------------------------------------------------------------

/// Hamilton product `a * b` (apply `b` first, then `a`), both (x, y, z, w).
pub fn quat_mul(a: Quat, b: Quat) -> Quat {
    let [ax, ay, az, aw] = a;
    let [bx, by, bz, bw] = b;
    [
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ]
}

/// Conjugate (the inverse of a unit quaternion).
pub fn quat_conj(q: Quat) -> Quat {
    [-q[0], -q[1], -q[2], q[3]]
}

/// Euclidean norm.
pub fn quat_norm(q: Quat) -> f64 {
    (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt()
}

/// Rotate vector `v` by unit quaternion `q` (`q v q*`), e.g. body → world.
pub fn quat_rotate(q: Quat, v: Vec3) -> Vec3 {
    let u = [q[0], q[1], q[2]];
    let w = q[3];
    let t = cross(u, v).map(|c| 2.0 * c);
    let ut = cross(u, t);
    [
        v[0] + w * t[0] + ut[0],
        v[1] + w * t[1] + ut[1],
        v[2] + w * t[2] + ut[2],
    ]
}

fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Quaternion from roll, pitch, yaw (rad), ZYX / YPR as MAVROS `quaternion_from_rpy` (and tf2
/// `setRPY`): `Rz(yaw) * Ry(pitch) * Rx(roll)`.
pub fn quat_from_rpy(roll_rad: f64, pitch_rad: f64, yaw_rad: f64) -> Quat {
    let (sr, cr) = (roll_rad * 0.5).sin_cos();
    let (sp, cp) = (pitch_rad * 0.5).sin_cos();
    let (sy, cy) = (yaw_rad * 0.5).sin_cos();
    [
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    ]
}

/// Roll, pitch, yaw (rad) of a unit quaternion, ZYX: roll, yaw in (−π, π], pitch in [−π/2, π/2]
/// (the tf2 `getRPY` ranges). MAVROS's `quaternion_to_rpy` uses Eigen `eulerAngles(2, 1, 0)`,
/// which returns the same rotation with other ranges (yaw in [0, π]); compare rotations, not
/// angles, across the two.
pub fn quat_to_rpy(q: Quat) -> Vec3 {
    let [x, y, z, w] = q;
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let yaw = quat_yaw(q);
    [roll, pitch, yaw]
}

/// Yaw (rad) of a quaternion, MAVROS `quaternion_get_yaw`: `atan2(2(wz + xy), 1 − 2(y² + z²))`.
pub fn quat_yaw(q: Quat) -> f64 {
    let [x, y, z, w] = q;
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

/// MAVROS `transform_orientation_ned_enu` / `_enu_ned`: `NED_ENU_Q * q` (changes the world frame
/// the orientation is expressed in; the body frame is untouched).
pub fn orientation_ned_enu(q: Quat) -> Quat {
    quat_mul(NED_ENU_Q, q)
}

/// MAVROS `transform_orientation_aircraft_baselink` / `_baselink_aircraft`:
/// `q * AIRCRAFT_BASELINK_Q` (changes the body frame FRD ↔ FLU; the world frame is untouched).
pub fn orientation_aircraft_baselink(q: Quat) -> Quat {
    quat_mul(q, AIRCRAFT_BASELINK_Q)
}

/// Attitude of the aircraft (FRD body in NED) → attitude of base_link (FLU body in ENU), as
/// MAVROS `imu.cpp` does it: `transform_orientation_aircraft_baselink(
/// transform_orientation_ned_enu(q))` = `NED_ENU_Q * q * AIRCRAFT_BASELINK_Q`.
///
/// The sign is MAVROS's: level and facing north (NED identity) gives (0, 0, −√½, −√½), which is
/// the ENU yaw = π/2 rotation with both signs flipped (the same rotation). Nothing is normalised.
pub fn ned_to_enu(q_ned_aircraft: Quat) -> Quat {
    orientation_aircraft_baselink(orientation_ned_enu(q_ned_aircraft))
}

/// Inverse of [`ned_to_enu`]: base_link (FLU in ENU) → aircraft (FRD in NED), as MAVROS does for
/// outgoing attitudes: `transform_orientation_enu_ned(transform_orientation_baselink_aircraft(q))`.
/// Exact inverse, sign included (both static quaternions square to −1).
pub fn enu_to_ned(q_enu_baselink: Quat) -> Quat {
    orientation_ned_enu(orientation_aircraft_baselink(q_enu_baselink))
}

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

// ---------------------------------------------------------------------------------------------
// geometry_msgs helpers
// ---------------------------------------------------------------------------------------------

/// `geometry_msgs/Vector3` → `[x, y, z]`.
pub fn vec3_from_msg(m: &Vector3) -> Vec3 {
    [m.x, m.y, m.z]
}

/// `[x, y, z]` → `geometry_msgs/Vector3`.
pub fn vec3_to_msg(v: Vec3) -> Vector3 {
    Vector3 {
        x: v[0],
        y: v[1],
        z: v[2],
    }
}

/// `geometry_msgs/Point` → `[x, y, z]`.
pub fn point_from_msg(m: &Point) -> Vec3 {
    [m.x, m.y, m.z]
}

/// `[x, y, z]` → `geometry_msgs/Point`.
pub fn point_to_msg(v: Vec3) -> Point {
    Point {
        x: v[0],
        y: v[1],
        z: v[2],
    }
}

/// `geometry_msgs/Quaternion` → `[x, y, z, w]`.
pub fn quat_from_msg(m: &Quaternion) -> Quat {
    [m.x, m.y, m.z, m.w]
}

/// `[x, y, z, w]` → `geometry_msgs/Quaternion`.
pub fn quat_to_msg(q: Quat) -> Quaternion {
    Quaternion {
        x: q[0],
        y: q[1],
        z: q[2],
        w: q[3],
    }
}

// ---------------------------------------------------------------------------------------------
// Velocity setpoint (MAVROS setpoint_velocity)
// ---------------------------------------------------------------------------------------------

/// Frame the velocity setpoint is sent in: MAVROS's `~/setpoint_velocity/mav_frame` parameter.
/// The two body frames take the twist as body FLU and send FRD; the others take ENU and send NED.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SetpointFrame {
    /// `MAV_FRAME_LOCAL_NED` (1), the MAVROS default.
    #[default]
    LocalNed,
    /// `MAV_FRAME_LOCAL_OFFSET_NED` (7).
    LocalOffsetNed,
    /// `MAV_FRAME_BODY_NED` (8).
    BodyNed,
    /// `MAV_FRAME_BODY_OFFSET_NED` (9).
    BodyOffsetNed,
}

impl SetpointFrame {
    /// Parse the `mav_frame` parameter as MAVROS spells it (`"LOCAL_NED"`, `"BODY_NED"`, …; the
    /// `MAV_FRAME_` prefix is accepted too, case-insensitive).
    pub fn from_param(s: &str) -> Result<Self, FrameError> {
        let up = s.trim().to_ascii_uppercase();
        let name = up.strip_prefix("MAV_FRAME_").unwrap_or(&up);
        match name {
            "LOCAL_NED" => Ok(Self::LocalNed),
            "LOCAL_OFFSET_NED" => Ok(Self::LocalOffsetNed),
            "BODY_NED" => Ok(Self::BodyNed),
            "BODY_OFFSET_NED" => Ok(Self::BodyOffsetNed),
            _ => Err(FrameError::UnsupportedMavFrame(s.to_string())),
        }
    }

    /// The `MAV_FRAME` number sent in `coordinate_frame`.
    pub fn mav_frame_id(self) -> u8 {
        match self {
            Self::LocalNed => 1,
            Self::LocalOffsetNed => 7,
            Self::BodyNed => 8,
            Self::BodyOffsetNed => 9,
        }
    }

    /// True for the body frames, where MAVROS converts FLU → FRD instead of ENU → NED.
    pub fn is_body(self) -> bool {
        matches!(self, Self::BodyNed | Self::BodyOffsetNed)
    }

    // MAVLink deprecated BODY_NED/BODY_OFFSET_NED (8/9) for BODY_FRD (12) in 2019, but MAVROS
    // still sends 8/9 and ArduPilot and PX4 still accept them: sent as MAVROS does.
    #[allow(deprecated)]
    fn mav_frame(self) -> MavFrame {
        match self {
            Self::LocalNed => MavFrame::MAV_FRAME_LOCAL_NED,
            Self::LocalOffsetNed => MavFrame::MAV_FRAME_LOCAL_OFFSET_NED,
            Self::BodyNed => MavFrame::MAV_FRAME_BODY_NED,
            Self::BodyOffsetNed => MavFrame::MAV_FRAME_BODY_OFFSET_NED,
        }
    }
}

/// The fields of a SET_POSITION_TARGET_LOCAL_NED velocity setpoint, in MAVLink frames (NED or
/// FRD per `frame`). Position, acceleration and yaw are sent as 0 and masked off.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SetpointLocalNed {
    /// Velocity x (m/s): North (LOCAL_NED) or Forward (BODY_NED).
    pub vx: f64,
    /// Velocity y (m/s): East or Right.
    pub vy: f64,
    /// Velocity z (m/s): Down.
    pub vz: f64,
    /// Yaw rate (rad/s), clockwise seen from above (about Down).
    pub yaw_rate: f64,
    /// Always [`VELOCITY_TYPE_MASK`] (0x5C7).
    pub type_mask: u16,
    /// `MAV_FRAME` number (1 = LOCAL_NED, 8 = BODY_NED, …).
    pub frame: u8,
}

/// MAVROS `setpoint_velocity` with the default `mav_frame = LOCAL_NED`: `linear_enu` (m/s, ENU,
/// `TwistStamped.twist.linear`) and `angular_z_enu` (rad/s about Up, `twist.angular.z`) →
/// `(vx, vy, vz) = (y, x, −z)`, `yaw_rate = −angular_z`, mask 0x5C7, frame 1.
pub fn velocity_setpoint_local_ned(linear_enu: Vec3, angular_z_enu: f64) -> SetpointLocalNed {
    velocity_setpoint(SetpointFrame::LocalNed, linear_enu, angular_z_enu)
}

/// MAVROS `setpoint_velocity` for any `mav_frame`: body frames take `linear` as FLU and send
/// `flu_to_frd(linear)` (the baselink↔aircraft static transform only, no attitude involved);
/// the others take ENU and send `enu_to_ned_vec(linear)`. Yaw rate is negated in every case.
/// Callers check [`finite3`] first: non-finite input passes through unchanged.
pub fn velocity_setpoint(frame: SetpointFrame, linear: Vec3, angular_z: f64) -> SetpointLocalNed {
    let v = if frame.is_body() {
        flu_to_frd(linear)
    } else {
        enu_to_ned_vec(linear)
    };
    SetpointLocalNed {
        vx: v[0],
        vy: v[1],
        vz: v[2],
        yaw_rate: yaw_rate_enu_to_ned(angular_z),
        type_mask: VELOCITY_TYPE_MASK,
        frame: frame.mav_frame_id(),
    }
}

impl SetpointLocalNed {
    /// The MAVLink message body. `time_boot_ms` is the caller's (MAVROS sends the ROS stamp
    /// mapped to FCU boot time); position, acceleration and yaw are 0. Values are narrowed to
    /// `f32` as on the wire: a finite `f64` beyond `f32::MAX` would become ±inf, so callers limit
    /// velocities before this. Returns `None` if the frame number is not one of
    /// [`SetpointFrame`]'s (cannot happen for values built by [`velocity_setpoint`]).
    pub fn to_mavlink(
        &self,
        target_system: u8,
        target_component: u8,
        time_boot_ms: u32,
    ) -> Option<SET_POSITION_TARGET_LOCAL_NED_DATA> {
        let frame = match self.frame {
            1 => SetpointFrame::LocalNed,
            7 => SetpointFrame::LocalOffsetNed,
            8 => SetpointFrame::BodyNed,
            9 => SetpointFrame::BodyOffsetNed,
            _ => return None,
        };
        Some(SET_POSITION_TARGET_LOCAL_NED_DATA {
            time_boot_ms,
            x: 0.0,
            y: 0.0,
            z: 0.0,
            vx: self.vx as f32,
            vy: self.vy as f32,
            vz: self.vz as f32,
            afx: 0.0,
            afy: 0.0,
            afz: 0.0,
            yaw: 0.0,
            yaw_rate: self.yaw_rate as f32,
            type_mask: PositionTargetTypemask::from_bits_retain(self.type_mask),
            target_system,
            target_component,
            coordinate_frame: frame.mav_frame(),
        })
    }
}

// ---------------------------------------------------------------------------------------------
// Telemetry (FCU → ROS)
// ---------------------------------------------------------------------------------------------

/// `local_position/pose` position and `local_position/velocity_local` linear velocity, ENU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalPositionEnu {
    /// Position (m), ENU, relative to the FCU's local origin.
    pub position_m: Vec3,
    /// Velocity (m/s), ENU.
    pub velocity_mps: Vec3,
}

/// LOCAL_POSITION_NED → ENU position and velocity (MAVROS `local_position.cpp`:
/// `transform_frame_ned_enu` on both). Returns `None` if any field is NaN/inf.
pub fn local_position_ned_to_enu(m: &LOCAL_POSITION_NED_DATA) -> Option<LocalPositionEnu> {
    let p = [f64::from(m.x), f64::from(m.y), f64::from(m.z)];
    let v = [f64::from(m.vx), f64::from(m.vy), f64::from(m.vz)];
    if !finite3(p) || !finite3(v) {
        return None;
    }
    Some(LocalPositionEnu {
        position_m: ned_to_enu_vec(p),
        velocity_mps: ned_to_enu_vec(v),
    })
}

/// Attitude in ROS conventions, for `imu/data` and `local_position/pose`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeEnu {
    /// Orientation of base_link (FLU) in ENU, (x, y, z, w).
    pub orientation: Quat,
    /// Orientation of the aircraft (FRD) in NED, (x, y, z, w), as received (MAVROS keeps it in
    /// its UAS data as the NED attitude; no topic of ours carries it).
    pub orientation_ned: Quat,
    /// Body angular velocity (rad/s), FLU.
    pub angular_velocity_flu: Vec3,
}

/// ATTITUDE_QUATERNION (q1..q4 = **w, x, y, z**, aircraft FRD in NED; body rates FRD, rad/s) →
/// base_link orientation in ENU and FLU body rates (MAVROS `imu.cpp`, `handle_attitude_quaternion`:
/// `Eigen::Quaterniond(q1, q2, q3, q4)` — Eigen's constructor is (w, x, y, z) — then
/// [`ned_to_enu`]; rates `transform_frame_aircraft_baselink`). Not normalised, as in MAVROS.
/// Returns `None` for a non-finite or (near) zero quaternion, or non-finite rates.
pub fn attitude_quaternion_to_enu(m: &ATTITUDE_QUATERNION_DATA) -> Option<AttitudeEnu> {
    let q_ned = [
        f64::from(m.q2),
        f64::from(m.q3),
        f64::from(m.q4),
        f64::from(m.q1),
    ];
    let rates_frd = [
        f64::from(m.rollspeed),
        f64::from(m.pitchspeed),
        f64::from(m.yawspeed),
    ];
    attitude_to_enu(q_ned, rates_frd)
}

/// ATTITUDE (roll, pitch, yaw in rad, aircraft FRD in NED; body rates FRD) → as
/// [`attitude_quaternion_to_enu`] (MAVROS `imu.cpp`, `handle_attitude`:
/// `quaternion_from_rpy(roll, pitch, yaw)`, then [`ned_to_enu`]).
pub fn attitude_euler_to_enu(m: &ATTITUDE_DATA) -> Option<AttitudeEnu> {
    let rpy = [f64::from(m.roll), f64::from(m.pitch), f64::from(m.yaw)];
    if !finite3(rpy) {
        return None;
    }
    let q_ned = quat_from_rpy(rpy[0], rpy[1], rpy[2]);
    let rates_frd = [
        f64::from(m.rollspeed),
        f64::from(m.pitchspeed),
        f64::from(m.yawspeed),
    ];
    attitude_to_enu(q_ned, rates_frd)
}

fn attitude_to_enu(q_ned: Quat, rates_frd: Vec3) -> Option<AttitudeEnu> {
    if !q_ned.iter().all(|c| c.is_finite()) || quat_norm(q_ned) < 1e-6 || !finite3(rates_frd) {
        return None;
    }
    Some(AttitudeEnu {
        orientation: ned_to_enu(q_ned),
        orientation_ned: q_ned,
        angular_velocity_flu: frd_to_flu(rates_frd),
    })
}

/// GLOBAL_POSITION_INT `hdg` (cdeg, 0..=35999, 65535 = unknown) → `global_position/compass_hdg`
/// (deg, clockwise from North), MAVROS `global_position.cpp`: `hdg / 1e2`, NaN when unknown.
/// `None` means "publish NaN"; also `None` for the out-of-range values 36000..=65534 (MAVROS would
/// publish them as 360.00..655.34).
pub fn compass_hdg_deg(hdg_cdeg: u16) -> Option<f64> {
    if hdg_cdeg > 35999 {
        None
    } else {
        Some(f64::from(hdg_cdeg) / 100.0)
    }
}

/// GLOBAL_POSITION_INT `relative_alt` (mm above home) → `global_position/rel_alt` (m), MAVROS
/// `relative_alt / 1e3`.
pub fn rel_alt_m(relative_alt_mm: i32) -> f64 {
    f64::from(relative_alt_mm) / 1e3
}

/// GLOBAL_POSITION_INT ground velocity (vx, vy, vz in cm/s, NED) → ENU (m/s), MAVROS
/// `global_position.cpp` (`gp_vel`: `transform_frame_ned_enu(v * 1e-2)`).
pub fn global_velocity_enu_mps(m: &GLOBAL_POSITION_INT_DATA) -> Vec3 {
    ned_to_enu_vec([
        f64::from(m.vx) / 100.0,
        f64::from(m.vy) / 100.0,
        f64::from(m.vz) / 100.0,
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    const EPS: f64 = 1e-12;

    fn close3(a: Vec3, b: Vec3, eps: f64) -> bool {
        a.iter().zip(b.iter()).all(|(x, y)| (x - y).abs() <= eps)
    }

    fn close4(a: Quat, b: Quat, eps: f64) -> bool {
        a.iter().zip(b.iter()).all(|(x, y)| (x - y).abs() <= eps)
    }

    /// Same rotation: q or −q.
    fn same_rotation(a: Quat, b: Quat, eps: f64) -> bool {
        close4(a, b, eps) || close4(a, b.map(|c| -c), eps)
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
                let q = [self.next(), self.next(), self.next(), self.next()];
                let n = quat_norm(q);
                if n > 0.1 {
                    return q.map(|c| c / n);
                }
            }
        }
        fn vec3(&mut self) -> Vec3 {
            [self.next() * 10.0, self.next() * 10.0, self.next() * 10.0]
        }
    }

    #[test]
    fn frames_enu_ned_vector_hand_case() {
        assert_eq!(enu_to_ned_vec([1.0, 2.0, 3.0]), [2.0, 1.0, -3.0]);
        assert_eq!(ned_to_enu_vec([2.0, 1.0, -3.0]), [1.0, 2.0, 3.0]);
    }

    #[test]
    fn frames_flu_frd_vector_hand_case() {
        assert_eq!(flu_to_frd([1.0, 0.5, 0.2]), [1.0, -0.5, -0.2]);
        assert_eq!(frd_to_flu([1.0, -0.5, -0.2]), [1.0, 0.5, 0.2]);
    }

    #[test]
    fn frames_static_quaternions_match_mavros_rpy_definitions() {
        // NED_ENU_Q = quaternion_from_rpy(π, 0, π/2), AIRCRAFT_BASELINK_Q = from_rpy(π, 0, 0).
        assert!(close4(quat_from_rpy(PI, 0.0, FRAC_PI_2), NED_ENU_Q, 1e-15));
        assert!(close4(
            quat_from_rpy(PI, 0.0, 0.0),
            AIRCRAFT_BASELINK_Q,
            1e-15
        ));
        // Both are half turns: q * q = −1.
        assert!(close4(
            quat_mul(NED_ENU_Q, NED_ENU_Q),
            [0.0, 0.0, 0.0, -1.0],
            1e-15
        ));
        assert!(close4(
            quat_mul(AIRCRAFT_BASELINK_Q, AIRCRAFT_BASELINK_Q),
            [0.0, 0.0, 0.0, -1.0],
            0.0
        ));
    }

    #[test]
    fn frames_reflections_equal_the_static_rotations() {
        // MAVROS uses reflections for ENU↔NED vectors and the affine rotation for FLU↔FRD; both
        // must agree with rotating by the static quaternions.
        let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
        for _ in 0..100 {
            let v = rng.vec3();
            assert!(close3(quat_rotate(NED_ENU_Q, v), ned_to_enu_vec(v), 1e-12));
            assert!(close3(
                quat_rotate(AIRCRAFT_BASELINK_Q, v),
                frd_to_flu(v),
                1e-12
            ));
        }
    }

    #[test]
    fn frames_yaw_enu_ned() {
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
        }
        assert_eq!(yaw_rate_enu_to_ned(0.2), -0.2);
        assert_eq!(yaw_rate_ned_to_enu(-0.2), 0.2);
    }

    #[test]
    fn frames_north_level_is_enu_yaw_half_pi() {
        let s = FRAC_1_SQRT_2; // cos(π/4) = sin(π/4)
        let q_enu = ned_to_enu(QUAT_IDENTITY);
        // MAVROS's sign: NED_ENU_Q * AIRCRAFT_BASELINK_Q = (0, 0, −√½, −√½).
        assert!(close4(q_enu, [0.0, 0.0, -s, -s], EPS), "{q_enu:?}");
        // The same rotation as ENU yaw π/2 (w = cos π/4, z = sin π/4).
        assert!(same_rotation(q_enu, [0.0, 0.0, s, s], EPS));
        assert!(same_rotation(
            q_enu,
            quat_from_rpy(0.0, 0.0, FRAC_PI_2),
            EPS
        ));
        assert!((quat_yaw(q_enu) - FRAC_PI_2).abs() < EPS);
        // And back, sign included.
        assert!(close4(enu_to_ned(q_enu), QUAT_IDENTITY, EPS));
        assert!(same_rotation(
            enu_to_ned([0.0, 0.0, s, s]),
            QUAT_IDENTITY,
            EPS
        ));
    }

    #[test]
    fn frames_nose_up_pitch_flips_sign_in_enu() {
        // NED/FRD pitch +10° is nose up (rotation about Right); in ENU/FLU the pitch axis is
        // Left, so nose up is −10°. Facing north → ENU yaw π/2.
        let p = 10f64.to_radians();
        let q_enu = ned_to_enu(quat_from_rpy(0.0, p, 0.0));
        let rpy = quat_to_rpy(q_enu);
        assert!(close3(rpy, [0.0, -p, FRAC_PI_2], 1e-12), "{rpy:?}");
        // Physically: the nose (body x) points up in both frames.
        let nose_enu = quat_rotate(q_enu, [1.0, 0.0, 0.0]);
        assert!(nose_enu[2] > 0.0 && (nose_enu[2] - p.sin()).abs() < EPS);
        assert!((nose_enu[1] - p.cos()).abs() < EPS); // north = ENU y
    }

    #[test]
    fn frames_right_roll_90() {
        // NED roll +90°: right wing down. FLU roll +90° about Forward moves Left wing up: same.
        let q_enu = ned_to_enu(quat_from_rpy(FRAC_PI_2, 0.0, 0.0));
        let rpy = quat_to_rpy(q_enu);
        assert!(close3(rpy, [FRAC_PI_2, 0.0, FRAC_PI_2], 1e-9), "{rpy:?}");
        // The left wing (FLU +y) points up in ENU.
        let left = quat_rotate(q_enu, [0.0, 1.0, 0.0]);
        assert!(close3(left, [0.0, 0.0, 1.0], EPS), "{left:?}");
    }

    #[test]
    fn frames_euler_general_rule() {
        // For moderate angles: ENU rpy = (roll, −pitch, π/2 − yaw).
        for &(r, p, y) in &[(0.1, 0.2, 0.3), (-0.4, 0.5, -2.0), (0.7, -0.3, 3.0)] {
            let rpy = quat_to_rpy(ned_to_enu(quat_from_rpy(r, p, y)));
            assert!(close3(rpy, [r, -p, yaw_ned_to_enu(y)], 1e-12), "{rpy:?}");
            let back = quat_to_rpy(quat_from_rpy(r, p, y));
            assert!(close3(back, [r, p, y], 1e-12));
        }
    }

    #[test]
    fn frames_random_quaternion_round_trips() {
        let mut rng = Rng(12345);
        for _ in 0..1000 {
            let q = rng.unit_quat();
            let e = ned_to_enu(q);
            assert!((quat_norm(e) - 1.0).abs() < 1e-12);
            assert!(close4(enu_to_ned(e), q, 1e-12));
            assert!(close4(ned_to_enu(enu_to_ned(q)), q, 1e-12));
            // Physical consistency: a body vector seen in the world is the same arrow.
            let v_frd = rng.vec3();
            let world_ned = quat_rotate(q, v_frd);
            let world_enu = quat_rotate(e, frd_to_flu(v_frd));
            assert!(close3(world_enu, ned_to_enu_vec(world_ned), 1e-11));
            // The ZYX yaw follows the yaw rule whatever roll and pitch are.
            let yaw_ned = quat_yaw(q);
            let yaw_enu = quat_yaw(e);
            assert!((wrap_pi(yaw_enu - yaw_ned_to_enu(yaw_ned))).abs() < 1e-9);
        }
    }

    #[test]
    fn frames_type_mask_is_0x5c7() {
        assert_eq!(VELOCITY_TYPE_MASK, 0x5C7);
        assert_eq!(VELOCITY_TYPE_MASK, 1479);
        let m = PositionTargetTypemask::from_bits_retain(VELOCITY_TYPE_MASK);
        use PositionTargetTypemask as T;
        assert!(
            m.contains(T::POSITION_TARGET_TYPEMASK_X_IGNORE | T::POSITION_TARGET_TYPEMASK_Y_IGNORE)
        );
        assert!(m.contains(
            T::POSITION_TARGET_TYPEMASK_Z_IGNORE | T::POSITION_TARGET_TYPEMASK_YAW_IGNORE
        ));
        assert!(m.contains(
            T::POSITION_TARGET_TYPEMASK_AX_IGNORE | T::POSITION_TARGET_TYPEMASK_AY_IGNORE
        ));
        assert!(m.contains(T::POSITION_TARGET_TYPEMASK_AZ_IGNORE));
        assert!(!m.intersects(
            T::POSITION_TARGET_TYPEMASK_VX_IGNORE
                | T::POSITION_TARGET_TYPEMASK_VY_IGNORE
                | T::POSITION_TARGET_TYPEMASK_VZ_IGNORE
                | T::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
                | T::POSITION_TARGET_TYPEMASK_FORCE_SET
        ));
    }

    #[test]
    fn frames_velocity_setpoint_local_ned() {
        let sp = velocity_setpoint_local_ned([1.0, 0.0, 0.5], 0.2);
        assert_eq!(
            sp,
            SetpointLocalNed {
                vx: 0.0,
                vy: 1.0,
                vz: -0.5,
                yaw_rate: -0.2,
                type_mask: 0x5C7,
                frame: 1
            }
        );
        let msg = sp.to_mavlink(1, 1, 1234).expect("valid frame");
        assert_eq!(msg.time_boot_ms, 1234);
        assert_eq!((msg.target_system, msg.target_component), (1, 1));
        assert_eq!(
            (msg.vx, msg.vy, msg.vz, msg.yaw_rate),
            (0.0, 1.0, -0.5, -0.2f32)
        );
        assert_eq!(
            (msg.x, msg.y, msg.z, msg.afx, msg.afy, msg.afz, msg.yaw),
            (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        );
        assert_eq!(msg.type_mask.bits(), 0x5C7);
        assert_eq!(msg.coordinate_frame, MavFrame::MAV_FRAME_LOCAL_NED);
        assert_eq!(msg.coordinate_frame as u8, 1);
    }

    #[test]
    #[allow(deprecated)] // MAV_FRAME_BODY_NED, see SetpointFrame::mav_frame
    fn frames_velocity_setpoint_body_ned() {
        let frame = SetpointFrame::from_param("BODY_NED").expect("known frame");
        let sp = velocity_setpoint(frame, [1.0, 0.5, 0.2], 0.3);
        assert_eq!(
            sp,
            SetpointLocalNed {
                vx: 1.0,
                vy: -0.5,
                vz: -0.2,
                yaw_rate: -0.3,
                type_mask: 0x5C7,
                frame: 8
            }
        );
        let msg = sp.to_mavlink(1, 1, 0).expect("valid frame");
        assert_eq!(msg.coordinate_frame, MavFrame::MAV_FRAME_BODY_NED);
        assert_eq!(msg.coordinate_frame as u8, 8);
    }

    #[test]
    fn frames_mav_frame_param() {
        assert_eq!(
            SetpointFrame::from_param("LOCAL_NED"),
            Ok(SetpointFrame::LocalNed)
        );
        assert_eq!(
            SetpointFrame::from_param("mav_frame_body_offset_ned"),
            Ok(SetpointFrame::BodyOffsetNed)
        );
        assert_eq!(
            SetpointFrame::from_param("LOCAL_OFFSET_NED").map(SetpointFrame::mav_frame_id),
            Ok(7)
        );
        assert!(matches!(
            SetpointFrame::from_param("GLOBAL"),
            Err(FrameError::UnsupportedMavFrame(_))
        ));
        assert_eq!(SetpointFrame::default(), SetpointFrame::LocalNed);
        let bad = SetpointLocalNed {
            frame: 3,
            ..velocity_setpoint_local_ned([0.0; 3], 0.0)
        };
        assert!(bad.to_mavlink(1, 1, 0).is_none());
    }

    #[test]
    fn frames_finite3() {
        assert!(finite3([1.0, -2.0, 0.0]));
        assert!(!finite3([f64::NAN, 0.0, 0.0]));
        assert!(!finite3([0.0, f64::INFINITY, 0.0]));
        assert!(!finite3([0.0, 0.0, f64::NEG_INFINITY]));
    }

    #[test]
    fn frames_local_position_ned_to_enu() {
        let m = LOCAL_POSITION_NED_DATA {
            time_boot_ms: 0,
            x: 2.0,
            y: 1.0,
            z: -3.0,
            vx: 0.5,
            vy: -1.0,
            vz: 0.25,
        };
        let e = local_position_ned_to_enu(&m).expect("finite");
        assert_eq!(e.position_m, [1.0, 2.0, 3.0]);
        assert_eq!(e.velocity_mps, [-1.0, 0.5, -0.25]);
        let bad = LOCAL_POSITION_NED_DATA { vz: f32::NAN, ..m };
        assert!(local_position_ned_to_enu(&bad).is_none());
    }

    #[test]
    fn frames_attitude_quaternion_wxyz_order() {
        // Facing east, level, in NED: yaw +90° → q = (w cos45, z sin45) in MAVLink order q1..q4.
        let s = FRAC_1_SQRT_2 as f32;
        let m = ATTITUDE_QUATERNION_DATA {
            time_boot_ms: 0,
            q1: s,
            q2: 0.0,
            q3: 0.0,
            q4: s,
            rollspeed: 0.1,
            pitchspeed: 0.2,
            yawspeed: 0.3,
        };
        let a = attitude_quaternion_to_enu(&m).expect("valid");
        // ENU yaw 0 (east) → identity rotation, up to sign.
        assert!(
            same_rotation(a.orientation, QUAT_IDENTITY, 1e-6),
            "{:?}",
            a.orientation
        );
        assert!(close3(a.angular_velocity_flu, [0.1, -0.2, -0.3], 1e-7));
        assert!(close4(
            a.orientation_ned,
            [0.0, 0.0, f64::from(s), f64::from(s)],
            0.0
        ));
        let zero = ATTITUDE_QUATERNION_DATA {
            q1: 0.0,
            q4: 0.0,
            ..m
        };
        assert!(attitude_quaternion_to_enu(&zero).is_none());
        let nan = ATTITUDE_QUATERNION_DATA { q2: f32::NAN, ..m };
        assert!(attitude_quaternion_to_enu(&nan).is_none());
        let inf_rate = ATTITUDE_QUATERNION_DATA {
            yawspeed: f32::INFINITY,
            ..m
        };
        assert!(attitude_quaternion_to_enu(&inf_rate).is_none());
    }

    #[test]
    fn frames_attitude_euler_matches_quaternion() {
        let (r, p, y) = (0.1f32, -0.2f32, 1.0f32);
        let q = quat_from_rpy(f64::from(r), f64::from(p), f64::from(y));
        let mq = ATTITUDE_QUATERNION_DATA {
            q1: q[3] as f32,
            q2: q[0] as f32,
            q3: q[1] as f32,
            q4: q[2] as f32,
            ..Default::default()
        };
        let me = ATTITUDE_DATA {
            roll: r,
            pitch: p,
            yaw: y,
            ..Default::default()
        };
        let a = attitude_quaternion_to_enu(&mq).expect("valid");
        let b = attitude_euler_to_enu(&me).expect("valid");
        assert!(same_rotation(a.orientation, b.orientation, 1e-6));
    }

    #[test]
    fn frames_compass_hdg_and_rel_alt() {
        assert_eq!(compass_hdg_deg(HDG_UNKNOWN), None);
        assert_eq!(compass_hdg_deg(65535), None);
        assert_eq!(compass_hdg_deg(0), Some(0.0));
        assert_eq!(compass_hdg_deg(9000), Some(90.0));
        assert_eq!(compass_hdg_deg(35999), Some(359.99));
        assert_eq!(compass_hdg_deg(36000), None);
        assert_eq!(rel_alt_m(12_345), 12.345);
        assert_eq!(rel_alt_m(-500), -0.5);
        let g = GLOBAL_POSITION_INT_DATA {
            vx: 100,
            vy: -50,
            vz: 20,
            ..Default::default()
        };
        assert_eq!(global_velocity_enu_mps(&g), [-0.5, 1.0, -0.2]);
    }

    #[test]
    fn frames_geometry_msgs_helpers() {
        let v = vec3_to_msg([1.0, 2.0, 3.0]);
        assert_eq!(vec3_from_msg(&v), [1.0, 2.0, 3.0]);
        let p = point_to_msg([4.0, 5.0, 6.0]);
        assert_eq!(point_from_msg(&p), [4.0, 5.0, 6.0]);
        let q = quat_to_msg([0.1, 0.2, 0.3, 0.9]);
        assert_eq!((q.x, q.y, q.z, q.w), (0.1, 0.2, 0.3, 0.9));
        assert_eq!(quat_from_msg(&q), [0.1, 0.2, 0.3, 0.9]);
        assert_eq!(quat_from_msg(&Quaternion::default()), QUAT_IDENTITY);
    }

    #[test]
    fn frames_wrap_pi() {
        assert!((wrap_pi(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_pi(-PI) - PI).abs() < 1e-12);
        assert!((wrap_pi(0.5) - 0.5).abs() < EPS);
        assert!((wrap_pi(-7.0) - (-7.0 + 2.0 * PI)).abs() < 1e-12);
    }
}
