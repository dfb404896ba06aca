//! SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT decoded into a checked [`Setpoint`], as the
//! firmware reads the type mask and the frame.

use super::*;

/// The heading part of a setpoint, ENU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum YawCmd {
    /// Keep the heading.
    Keep,
    /// Turn to this ENU heading, rad.
    Angle(f64),
    /// Turn at this ENU rate, rad/s (CCW positive).
    Rate(f64),
}

/// A setpoint after frame conversion, ENU from home.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Setpoint {
    Velocity { vel: [f64; 3], yaw: YawCmd },
    Position { pos: [f64; 3], yaw: YawCmd },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum SetpointError {
    #[error("NaN or infinite value in a used field")]
    NotFinite,
    #[error("value out of range")]
    OutOfRange,
    #[error("unsupported coordinate frame {0}")]
    UnsupportedFrame(u8),
    #[error("unsupported type_mask {0:#x} (acceleration-only or nothing)")]
    UnsupportedMask(u16),
}

impl SetpointError {
    /// ArduCopter "stops" (re-initialises GUIDED to hold) on a bad frame or mask; garbage values
    /// are simply dropped here.
    pub(super) fn stops(&self) -> bool {
        matches!(self, SetpointError::UnsupportedFrame(_) | SetpointError::UnsupportedMask(_))
    }
}

/// The raw fields common to both SET_POSITION_TARGET messages.
pub(super) struct RawSetpoint {
    pub(super) mask: u16,
    pub(super) vel_ned: [f32; 3],
    pub(super) yaw: f32,
    pub(super) yaw_rate: f32,
}

pub(super) const MASK_POS: u16 = 0b111;
pub(super) const MASK_VEL: u16 = 0b111_000;
pub(super) const MASK_YAW: u16 = 1024;
pub(super) const MASK_YAW_RATE: u16 = 2048;

pub(super) fn finite3(v: [f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

pub(super) fn norm3(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

pub(super) fn f3(v: [f32; 3]) -> [f64; 3] {
    [v[0] as f64, v[1] as f64, v[2] as f64]
}

/// Builds the setpoint from a position already converted to ENU (or `None` if ignored).
pub(super) fn finish_setpoint(
    raw: &RawSetpoint,
    pos_enu: Option<[f64; 3]>,
    body_frame: bool,
    state: &VehicleState,
    max_speed: f64,
) -> Result<Setpoint, SetpointError> {
    let m = raw.mask;
    let vel_used = m & MASK_VEL != MASK_VEL;
    let yaw_ned_now = yaw_enu_to_ned(state.yaw);
    let yaw = if m & MASK_YAW == 0 {
        let y = raw.yaw as f64;
        if !y.is_finite() {
            return Err(SetpointError::NotFinite);
        }
        if y.abs() > 4.0 * TAU {
            return Err(SetpointError::OutOfRange);
        }
        let y_ned = if body_frame { yaw_ned_now + y } else { y };
        YawCmd::Angle(yaw_ned_to_enu(y_ned))
    } else if m & MASK_YAW_RATE == 0 {
        let r = raw.yaw_rate as f64;
        if !r.is_finite() {
            return Err(SetpointError::NotFinite);
        }
        if r.abs() > MAX_SETPOINT_YAW_RATE_RADPS {
            return Err(SetpointError::OutOfRange);
        }
        YawCmd::Rate(-r)
    } else {
        YawCmd::Keep
    };
    if let Some(pos) = pos_enu {
        if !finite3(pos) {
            return Err(SetpointError::NotFinite);
        }
        if norm3(pos) > MAX_SETPOINT_DISTANCE_M {
            return Err(SetpointError::OutOfRange);
        }
        if vel_used && !finite3(f3(raw.vel_ned)) {
            return Err(SetpointError::NotFinite);
        }
        // Position (with or without a velocity feed-forward) is flown as a position target.
        return Ok(Setpoint::Position { pos, yaw });
    }
    if vel_used {
        let v = f3(raw.vel_ned);
        if !finite3(v) {
            return Err(SetpointError::NotFinite);
        }
        if norm3(v) > max_speed {
            return Err(SetpointError::OutOfRange);
        }
        let (n, e) = if body_frame { body_to_ne(v[0], v[1], yaw_ned_now) } else { (v[0], v[1]) };
        return Ok(Setpoint::Velocity { vel: ned_to_enu([n, e, v[2]]), yaw });
    }
    // Acceleration only (ArduCopter flies it; the simulator does not) or nothing at all.
    Err(SetpointError::UnsupportedMask(m))
}

/// SET_POSITION_TARGET_LOCAL_NED → ENU setpoint, with ArduCopter's frame and type_mask rules.
pub fn local_ned_setpoint(m: &apm::SET_POSITION_TARGET_LOCAL_NED_DATA, state: &VehicleState, max_speed_mps: f64) -> Result<Setpoint, SetpointError> {
    let frame = m.coordinate_frame as u8;
    let (offset, body) = match m.coordinate_frame {
        MavFrame::MAV_FRAME_LOCAL_NED => (false, false),
        MavFrame::MAV_FRAME_LOCAL_OFFSET_NED => (true, false),
        MavFrame::MAV_FRAME_BODY_NED | MavFrame::MAV_FRAME_BODY_OFFSET_NED => (true, true),
        _ => return Err(SetpointError::UnsupportedFrame(frame)),
    };
    let raw = RawSetpoint { mask: m.type_mask.bits(), vel_ned: [m.vx, m.vy, m.vz], yaw: m.yaw, yaw_rate: m.yaw_rate };
    let pos = if raw.mask & MASK_POS != MASK_POS {
        let p = f3([m.x, m.y, m.z]);
        if !finite3(p) {
            return Err(SetpointError::NotFinite);
        }
        let (n, e) = if body { body_to_ne(p[0], p[1], yaw_enu_to_ned(state.yaw)) } else { (p[0], p[1]) };
        let mut ned = [n, e, p[2]];
        if offset {
            let here = enu_to_ned(state.pos);
            for i in 0..3 {
                ned[i] += here[i];
            }
        }
        Some(ned_to_enu(ned))
    } else {
        None
    };
    finish_setpoint(&raw, pos, body, state, max_speed_mps)
}

/// SET_POSITION_TARGET_GLOBAL_INT → ENU setpoint (velocities NED, yaw absolute).
pub fn global_int_setpoint(
    m: &apm::SET_POSITION_TARGET_GLOBAL_INT_DATA,
    home: &Home,
    state: &VehicleState,
    max_speed_mps: f64,
) -> Result<Setpoint, SetpointError> {
    let amsl = match m.coordinate_frame {
        MavFrame::MAV_FRAME_GLOBAL | MavFrame::MAV_FRAME_GLOBAL_INT => true,
        MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT
        | MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        | MavFrame::MAV_FRAME_GLOBAL_TERRAIN_ALT
        | MavFrame::MAV_FRAME_GLOBAL_TERRAIN_ALT_INT => false,
        _ => return Err(SetpointError::UnsupportedFrame(m.coordinate_frame as u8)),
    };
    let raw = RawSetpoint { mask: m.type_mask.bits(), vel_ned: [m.vx, m.vy, m.vz], yaw: m.yaw, yaw_rate: m.yaw_rate };
    let pos = if raw.mask & MASK_POS != MASK_POS {
        let alt = m.alt as f64;
        if !alt.is_finite() {
            return Err(SetpointError::NotFinite);
        }
        let lat = m.lat_int as f64 * 1e-7;
        let lon = m.lon_int as f64 * 1e-7;
        if lat.abs() > 90.0 || lon.abs() > 180.0 {
            return Err(SetpointError::OutOfRange);
        }
        let alt_amsl = if amsl { alt } else { alt + home.altitude_m };
        Some(home.to_enu(lat, lon, alt_amsl))
    } else {
        None
    };
    finish_setpoint(&raw, pos, false, state, max_speed_mps)
}
