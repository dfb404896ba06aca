//! The bridge's MAVLink side of the frame conventions: the velocity setpoint MAVROS's
//! setpoint_velocity sends and the telemetry conversions of its imu, local_position and
//! global_position plugins. The frames themselves (ENU/NED, FLU/FRD, quaternions, yaw) are in
//! `plume_frames`, shared with the other nodes.
//!
//! What this follows, from MAVROS 2.x (`mavlink/mavros`, tag 2.12.0):
//!
//! - `mavros/src/plugins/setpoint_velocity.cpp`: the velocity setpoint (type mask, frame,
//!   `mav_frame` parameter, yaw rate transform).
//! - `mavros/src/plugins/imu.cpp` (ATTITUDE_QUATERNION → `imu/data`, the orientation also used by
//!   `local_position/pose`), `mavros/src/plugins/local_position.cpp` (LOCAL_POSITION_NED) and
//!   `mavros/src/plugins/global_position.cpp` (`compass_hdg`, `rel_alt`).
//!
//! MAVLink's ATTITUDE_QUATERNION orders quaternions (w, x, y, z): only
//! [`attitude_quaternion_to_enu`] reads that order.

use mavlink::dialects::ardupilotmega::{
    MavFrame, PositionTargetTypemask, ATTITUDE_DATA, ATTITUDE_QUATERNION_DATA, GLOBAL_POSITION_INT_DATA, LOCAL_POSITION_NED_DATA,
    SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use plume_frames::{
    attitude_ned_frd_to_enu_flu, finite3, vector_enu_to_ned, vector_flu_to_frd, vector_frd_to_flu, vector_ned_to_enu, yaw_rate_enu_to_ned, Quat, Vec3,
};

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
    #[error("mav_frame {0:?} not supported for velocity setpoints (LOCAL_NED, LOCAL_OFFSET_NED, BODY_NED, BODY_OFFSET_NED)")]
    UnsupportedMavFrame(String),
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
/// `vector_flu_to_frd(linear)` (the baselink↔aircraft static transform only, no attitude
/// involved); the others take ENU and send `vector_enu_to_ned(linear)`. Yaw rate is negated in every case.
/// Callers check [`finite3`] first: non-finite input passes through unchanged.
pub fn velocity_setpoint(frame: SetpointFrame, linear: Vec3, angular_z: f64) -> SetpointLocalNed {
    let v = if frame.is_body() { vector_flu_to_frd(linear) } else { vector_enu_to_ned(linear) };
    SetpointLocalNed { vx: v[0], vy: v[1], vz: v[2], yaw_rate: yaw_rate_enu_to_ned(angular_z), type_mask: VELOCITY_TYPE_MASK, frame: frame.mav_frame_id() }
}

impl SetpointLocalNed {
    /// The MAVLink message body. `time_boot_ms` is the caller's (MAVROS sends the ROS stamp
    /// mapped to FCU boot time); position, acceleration and yaw are 0. Values are narrowed to
    /// `f32` as on the wire: a finite `f64` beyond `f32::MAX` would become ±inf, so callers limit
    /// velocities before this. Returns `None` if the frame number is not one of
    /// [`SetpointFrame`]'s (cannot happen for values built by [`velocity_setpoint`]).
    pub fn to_mavlink(&self, target_system: u8, target_component: u8, time_boot_ms: u32) -> Option<SET_POSITION_TARGET_LOCAL_NED_DATA> {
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
    Some(LocalPositionEnu { position_m: vector_ned_to_enu(p), velocity_mps: vector_ned_to_enu(v) })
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
/// `attitude_ned_frd_to_enu_flu`; rates `transform_frame_aircraft_baselink`). Not normalised, as in MAVROS.
/// Returns `None` for a non-finite or (near) zero quaternion, or non-finite rates.
pub fn attitude_quaternion_to_enu(m: &ATTITUDE_QUATERNION_DATA) -> Option<AttitudeEnu> {
    let q_ned = Quat::from_wxyz([f64::from(m.q1), f64::from(m.q2), f64::from(m.q3), f64::from(m.q4)]);
    let rates_frd = [f64::from(m.rollspeed), f64::from(m.pitchspeed), f64::from(m.yawspeed)];
    attitude_to_enu(q_ned, rates_frd)
}

/// ATTITUDE (roll, pitch, yaw in rad, aircraft FRD in NED; body rates FRD) → as
/// [`attitude_quaternion_to_enu`] (MAVROS `imu.cpp`, `handle_attitude`:
/// `quaternion_from_rpy(roll, pitch, yaw)`, then `attitude_ned_frd_to_enu_flu`).
pub fn attitude_euler_to_enu(m: &ATTITUDE_DATA) -> Option<AttitudeEnu> {
    let rpy = [f64::from(m.roll), f64::from(m.pitch), f64::from(m.yaw)];
    if !finite3(rpy) {
        return None;
    }
    let q_ned = Quat::from_rpy(rpy[0], rpy[1], rpy[2]);
    let rates_frd = [f64::from(m.rollspeed), f64::from(m.pitchspeed), f64::from(m.yawspeed)];
    attitude_to_enu(q_ned, rates_frd)
}

fn attitude_to_enu(q_ned: Quat, rates_frd: Vec3) -> Option<AttitudeEnu> {
    if !q_ned.is_finite() || q_ned.norm() < 1e-6 || !finite3(rates_frd) {
        return None;
    }
    Some(AttitudeEnu { orientation: attitude_ned_frd_to_enu_flu(q_ned), orientation_ned: q_ned, angular_velocity_flu: vector_frd_to_flu(rates_frd) })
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
    vector_ned_to_enu([f64::from(m.vx) / 100.0, f64::from(m.vy) / 100.0, f64::from(m.vz) / 100.0])
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_1_SQRT_2;

    fn close3(a: Vec3, b: Vec3, eps: f64) -> bool {
        a.iter().zip(b.iter()).all(|(x, y)| (x - y).abs() <= eps)
    }

    fn close4(a: Quat, b: Quat, eps: f64) -> bool {
        a.to_wxyz().iter().zip(b.to_wxyz().iter()).all(|(x, y)| (x - y).abs() <= eps)
    }

    #[test]
    fn frames_type_mask_is_0x5c7() {
        assert_eq!(VELOCITY_TYPE_MASK, 0x5C7);
        assert_eq!(VELOCITY_TYPE_MASK, 1479);
        let m = PositionTargetTypemask::from_bits_retain(VELOCITY_TYPE_MASK);
        use PositionTargetTypemask as T;
        assert!(m.contains(T::POSITION_TARGET_TYPEMASK_X_IGNORE | T::POSITION_TARGET_TYPEMASK_Y_IGNORE));
        assert!(m.contains(T::POSITION_TARGET_TYPEMASK_Z_IGNORE | T::POSITION_TARGET_TYPEMASK_YAW_IGNORE));
        assert!(m.contains(T::POSITION_TARGET_TYPEMASK_AX_IGNORE | T::POSITION_TARGET_TYPEMASK_AY_IGNORE));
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
        assert_eq!(sp, SetpointLocalNed { vx: 0.0, vy: 1.0, vz: -0.5, yaw_rate: -0.2, type_mask: 0x5C7, frame: 1 });
        let msg = sp.to_mavlink(1, 1, 1234).expect("valid frame");
        assert_eq!(msg.time_boot_ms, 1234);
        assert_eq!((msg.target_system, msg.target_component), (1, 1));
        assert_eq!((msg.vx, msg.vy, msg.vz, msg.yaw_rate), (0.0, 1.0, -0.5, -0.2f32));
        assert_eq!((msg.x, msg.y, msg.z, msg.afx, msg.afy, msg.afz, msg.yaw), (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0));
        assert_eq!(msg.type_mask.bits(), 0x5C7);
        assert_eq!(msg.coordinate_frame, MavFrame::MAV_FRAME_LOCAL_NED);
        assert_eq!(msg.coordinate_frame as u8, 1);
    }

    #[test]
    #[allow(deprecated)] // MAV_FRAME_BODY_NED, see SetpointFrame::mav_frame
    fn frames_velocity_setpoint_body_ned() {
        let frame = SetpointFrame::from_param("BODY_NED").expect("known frame");
        let sp = velocity_setpoint(frame, [1.0, 0.5, 0.2], 0.3);
        assert_eq!(sp, SetpointLocalNed { vx: 1.0, vy: -0.5, vz: -0.2, yaw_rate: -0.3, type_mask: 0x5C7, frame: 8 });
        let msg = sp.to_mavlink(1, 1, 0).expect("valid frame");
        assert_eq!(msg.coordinate_frame, MavFrame::MAV_FRAME_BODY_NED);
        assert_eq!(msg.coordinate_frame as u8, 8);
    }

    #[test]
    fn frames_mav_frame_param() {
        assert_eq!(SetpointFrame::from_param("LOCAL_NED"), Ok(SetpointFrame::LocalNed));
        assert_eq!(SetpointFrame::from_param("mav_frame_body_offset_ned"), Ok(SetpointFrame::BodyOffsetNed));
        assert_eq!(SetpointFrame::from_param("LOCAL_OFFSET_NED").map(SetpointFrame::mav_frame_id), Ok(7));
        assert!(matches!(SetpointFrame::from_param("GLOBAL"), Err(FrameError::UnsupportedMavFrame(_))));
        assert_eq!(SetpointFrame::default(), SetpointFrame::LocalNed);
        let bad = SetpointLocalNed { frame: 3, ..velocity_setpoint_local_ned([0.0; 3], 0.0) };
        assert!(bad.to_mavlink(1, 1, 0).is_none());
    }

    #[test]
    fn frames_local_position_ned_to_enu() {
        let m = LOCAL_POSITION_NED_DATA { time_boot_ms: 0, x: 2.0, y: 1.0, z: -3.0, vx: 0.5, vy: -1.0, vz: 0.25 };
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
        let m = ATTITUDE_QUATERNION_DATA { time_boot_ms: 0, q1: s, q2: 0.0, q3: 0.0, q4: s, rollspeed: 0.1, pitchspeed: 0.2, yawspeed: 0.3 };
        let a = attitude_quaternion_to_enu(&m).expect("valid");
        // ENU yaw 0 (east) → identity rotation, up to sign.
        assert!(a.orientation.same_rotation(Quat::IDENTITY, 1e-6), "{:?}", a.orientation);
        assert!(close3(a.angular_velocity_flu, [0.1, -0.2, -0.3], 1e-7));
        assert!(close4(a.orientation_ned, Quat::new(0.0, 0.0, f64::from(s), f64::from(s)), 0.0));
        let zero = ATTITUDE_QUATERNION_DATA { q1: 0.0, q4: 0.0, ..m };
        assert!(attitude_quaternion_to_enu(&zero).is_none());
        let nan = ATTITUDE_QUATERNION_DATA { q2: f32::NAN, ..m };
        assert!(attitude_quaternion_to_enu(&nan).is_none());
        let inf_rate = ATTITUDE_QUATERNION_DATA { yawspeed: f32::INFINITY, ..m };
        assert!(attitude_quaternion_to_enu(&inf_rate).is_none());
    }

    #[test]
    fn frames_attitude_euler_matches_quaternion() {
        let (r, p, y) = (0.1f32, -0.2f32, 1.0f32);
        let q = Quat::from_rpy(f64::from(r), f64::from(p), f64::from(y));
        let mq = ATTITUDE_QUATERNION_DATA { q1: q.w as f32, q2: q.x as f32, q3: q.y as f32, q4: q.z as f32, ..Default::default() };
        let me = ATTITUDE_DATA { roll: r, pitch: p, yaw: y, ..Default::default() };
        let a = attitude_quaternion_to_enu(&mq).expect("valid");
        let b = attitude_euler_to_enu(&me).expect("valid");
        assert!(a.orientation.same_rotation(b.orientation, 1e-6));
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
        let g = GLOBAL_POSITION_INT_DATA { vx: 100, vy: -50, vz: 20, ..Default::default() };
        assert_eq!(global_velocity_enu_mps(&g), [-0.5, 1.0, -0.2]);
    }
}
