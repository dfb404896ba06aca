//! `/mavros/mount_control/command` (mavros_msgs/MountControl) → the FCU's gimbal, as MAVROS's
//! `mount_control` plugin: COMMAND_LONG DO_MOUNT_CONTROL (205) with p1 pitch, p2 roll, p3 yaw
//! (degrees), p4 altitude, p5 latitude, p6 longitude, p7 mount mode, sent without waiting for an
//! ack (MAVROS sends it fire-and-forget too). FCUs with a gimbal manager (PX4, ArduPilot 4.5+)
//! can instead be sent GIMBAL_MANAGER_SET_PITCHYAW (`mount.gimbal_manager`): pitch and yaw in
//! radians, yaw in the vehicle frame, roll and pitch locked, rates NaN (unused).
use mavlink::dialects::ardupilotmega::{GimbalManagerFlags, MavMessage, GIMBAL_MANAGER_SET_PITCHYAW_DATA};
use plume_interfaces::mavros_msgs::MountControl;

use crate::commands::{command_long_message, CommandError};

/// MAV_CMD_DO_MOUNT_CONTROL.
pub const MAV_CMD_DO_MOUNT_CONTROL: u16 = 205;
/// Angles beyond ±this many degrees are not a gimbal command: refused.
const MAX_ANGLE_DEG: f32 = 360.0;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MountError {
    #[error("mount_control/command {field} = {value}: must be finite and within ±360°; not sent")]
    BadAngle { field: &'static str, value: f32 },
    #[error("mount_control/command mode {0} is not a MAV_MOUNT_MODE (0..=6); not sent")]
    BadMode(u8),
    #[error(transparent)]
    Command(#[from] CommandError),
}

/// The MAVLink message for a MountControl request, to (`target_system`, `target_component`).
pub fn mount_message(m: &MountControl, gimbal_manager: bool, target_system: u8, target_component: u8) -> Result<MavMessage, MountError> {
    for (field, value) in [("pitch", m.pitch), ("roll", m.roll), ("yaw", m.yaw)] {
        if !value.is_finite() || value.abs() > MAX_ANGLE_DEG {
            return Err(MountError::BadAngle { field, value });
        }
    }
    if m.mode > 6 {
        return Err(MountError::BadMode(m.mode));
    }
    if gimbal_manager {
        let mut flags = GimbalManagerFlags::GIMBAL_MANAGER_FLAGS_ROLL_LOCK | GimbalManagerFlags::GIMBAL_MANAGER_FLAGS_PITCH_LOCK;
        match m.mode {
            MountControl::MAV_MOUNT_MODE_RETRACT => flags |= GimbalManagerFlags::GIMBAL_MANAGER_FLAGS_RETRACT,
            MountControl::MAV_MOUNT_MODE_NEUTRAL => flags |= GimbalManagerFlags::GIMBAL_MANAGER_FLAGS_NEUTRAL,
            _ => {}
        }
        return Ok(MavMessage::GIMBAL_MANAGER_SET_PITCHYAW(GIMBAL_MANAGER_SET_PITCHYAW_DATA {
            flags,
            pitch: m.pitch.to_radians(),
            yaw: m.yaw.to_radians(),
            pitch_rate: f32::NAN,
            yaw_rate: f32::NAN,
            target_system,
            target_component,
            gimbal_device_id: 0,
        }));
    }
    let params = [m.pitch, m.roll, m.yaw, m.altitude, m.latitude, m.longitude, f32::from(m.mode)];
    Ok(command_long_message(MAV_CMD_DO_MOUNT_CONTROL, target_system, target_component, 0, params)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::MavCmd;

    fn req(pitch: f32, mode: u8) -> MountControl {
        MountControl { mode, pitch, yaw: 10.0, ..Default::default() }
    }

    #[test]
    #[allow(deprecated)] // DO_MOUNT_CONTROL: what ArduPilot still takes and MAVROS sends
    fn do_mount_control() {
        let MavMessage::COMMAND_LONG(c) = mount_message(&req(-90.0, 2), false, 1, 1).unwrap() else { panic!() };
        assert_eq!(c.command, MavCmd::MAV_CMD_DO_MOUNT_CONTROL);
        assert_eq!([c.param1, c.param2, c.param3, c.param7], [-90.0, 0.0, 10.0, 2.0]);
        assert_eq!((c.target_system, c.target_component), (1, 1));
    }

    #[test]
    fn gimbal_manager() {
        let MavMessage::GIMBAL_MANAGER_SET_PITCHYAW(g) = mount_message(&req(-45.0, 2), true, 1, 154).unwrap() else { panic!() };
        assert!((g.pitch + std::f32::consts::FRAC_PI_4).abs() < 1e-6);
        assert!(g.pitch_rate.is_nan() && g.yaw_rate.is_nan());
        assert_eq!(g.target_component, 154);
        assert!(g.flags.contains(GimbalManagerFlags::GIMBAL_MANAGER_FLAGS_PITCH_LOCK));
        let MavMessage::GIMBAL_MANAGER_SET_PITCHYAW(n) = mount_message(&req(0.0, 1), true, 1, 1).unwrap() else { panic!() };
        assert!(n.flags.contains(GimbalManagerFlags::GIMBAL_MANAGER_FLAGS_NEUTRAL));
    }

    #[test]
    fn bad_requests() {
        assert!(matches!(mount_message(&req(f32::NAN, 2), false, 1, 1), Err(MountError::BadAngle { field: "pitch", .. })));
        assert!(matches!(mount_message(&req(1000.0, 2), true, 1, 1), Err(MountError::BadAngle { .. })));
        assert_eq!(mount_message(&req(0.0, 9), false, 1, 1), Err(MountError::BadMode(9)));
    }
}
