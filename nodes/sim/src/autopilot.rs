//! The flight controller that stands in for ArduCopter (or PX4) SITL at the MAVLink level: pure
//! logic, no sockets. [`Autopilot::handle`] takes one decoded message and returns the replies;
//! [`Autopilot::tick`] returns the telemetry that is due, applies timeouts and runs the
//! takeoff / RTL / landing sequences. Both steer a [`Vehicle`] through [`Target`]s. The UDP side is
//! `mavlink_link`.
//!
//! Frames: the vehicle is local ENU (x east, y north, z up; yaw CCW from east); MAVLink is NED
//! (x north, y east, z down; yaw CW from north): `x_ned = y_enu`, `y_ned = x_enu`, `z_ned = −z_enu`,
//! `yaw_ned = π/2 − yaw_enu`, `yaw_rate_ned = −yaw_rate_enu` (see [`enu_to_ned`], [`yaw_enu_to_ned`]).
//!
//! # Modes (`flavour: ardupilot`, custom_mode = ArduCopter mode number)
//!
//! | mode | # | simulated as | armable |
//! |---|---|---|---|
//! | STABILIZE, ALT_HOLD, LOITER, POSHOLD | 0, 2, 5, 16 | hold position and heading | yes |
//! | BRAKE | 17 | hold position and heading | no |
//! | GUIDED | 4 | SET_POSITION_TARGET_* velocity / position targets, NAV_TAKEOFF | yes |
//! | RTL | 6 | climb to `rtl_altitude_m` (or stay higher), fly home, loiter 5 s, land, disarm | no |
//! | LAND | 9 | descend at the vehicle's land speed, disarm 1 s after touchdown | no |
//! | ACRO 1, AUTO 3, CIRCLE 7, DRIFT 11, SPORT 13, FLIP 14, AUTOTUNE 15, THROW 18, AVOID_ADSB 19, GUIDED_NOGPS 20, SMART_RTL 21, FLOWHOLD 22, FOLLOW 23, ZIGZAG 24, SYSTEMID 25, AUTOROTATE 26, AUTO_RTL 27, TURTLE 28 | | not simulated: refused (FAILED, "Flight mode change failed") | |
//!
//! HEARTBEAT: type QUADROTOR, autopilot ARDUPILOTMEGA, base_mode = CUSTOM_MODE_ENABLED |
//! STABILIZE_ENABLED | MANUAL_INPUT_ENABLED (+ GUIDED_ENABLED in AUTO, RTL, LOITER, AVOID_ADSB,
//! FOLLOW, GUIDED, CIRCLE, POSHOLD, BRAKE, SMART_RTL; + SAFETY_ARMED when armed), as
//! `GCS_MAVLINK_Copter::base_mode()` computes it; system_status STANDBY on the ground, ACTIVE in the air.
//!
//! # Modes (`flavour: px4`, custom_mode = main mode << 16 | sub mode << 24)
//!
//! | mode | main.sub | simulated as | armable |
//! |---|---|---|---|
//! | ALTCTL, POSCTL, AUTO.LOITER | 2, 3, 4.3 | hold position and heading (sticks centred) | yes |
//! | AUTO.TAKEOFF | 4.2 | climb to the takeoff altitude (2.5 m, MIS_TAKEOFF_ALT, unless NAV_TAKEOFF says), then AUTO.LOITER | yes |
//! | AUTO.RTL | 4.5 | as ArduCopter RTL (PX4's RTL_RETURN_ALT default is 60 m; we use `rtl_altitude_m`) | no |
//! | AUTO.LAND | 4.6 | as ArduCopter LAND, disarm 2 s after touchdown (COM_DISARM_LAND) | no |
//! | OFFBOARD | 6 | the last setpoint; entered only while setpoints stream faster than `offboard_min_rate_hz` over the last second; left for AUTO.LOITER after `offboard_timeout_s` without one | yes |
//! | MANUAL 1, ACRO 5, STABILIZED 7, RATTITUDE 8, AUTO.READY 4.1, AUTO.MISSION 4.4, AUTO.RTGS 4.7, AUTO.FOLLOW_TARGET 4.8, AUTO.PRECLAND 4.9 | | not simulated: refused (TEMPORARILY_REJECTED) | |
//!
//! PX4 HEARTBEAT: autopilot PX4, base_mode CUSTOM_MODE_ENABLED + the flags PX4 sets per mode
//! (manual modes MANUAL_INPUT|STABILIZE, AUTO/OFFBOARD AUTO|GUIDED|STABILIZE) + SAFETY_ARMED;
//! system_status STANDBY disarmed, ACTIVE armed. PX4 speaks MAVLink 1 until it hears MAVLink 2
//! ([`Autopilot::version_policy`]); ArduPilot speaks MAVLink 2.
//!
//! # Commands
//!
//! | input | ArduPilot | PX4 |
//! |---|---|---|
//! | SET_MODE (11) | base_mode must have CUSTOM_MODE_ENABLED (else DENIED); COMMAND_ACK with command = **11**, the message id, which is no MAV_CMD value ([`Outgoing::CommandAck`]) | custom_mode decoded PX4-style; acked as command 176, because PX4 turns SET_MODE into a DO_SET_MODE vehicle command and acks that |
//! | DO_SET_MODE (176) | p1 base mode, p2 custom mode | p1 base mode, p2 main mode, p3 sub mode |
//! | COMPONENT_ARM_DISARM (400) | p1 1 arm / 0 disarm, p2 21196 forces disarm in flight (2989 force arm: no effect here, the only check is the mode's); refusal FAILED ("Arm: Mode not armable") | refusal TEMPORARILY_REJECTED |
//! | NAV_TAKEOFF (22) | p7 m above home; GUIDED, armed, on the ground, else FAILED | p7 m AMSL (NaN: 2.5 m above home); armed and on the ground; switches to AUTO.TAKEOFF |
//! | NAV_LAND (21), NAV_RETURN_TO_LAUNCH (20) | LAND / RTL mode | AUTO.LAND / AUTO.RTL |
//! | DO_MOUNT_CONTROL (205) | p7 mode 2 (MAVLink targeting): pitch p1 ° (clamped 0…−90; yaw p3 ignored, 2-axis gimbal); 0 retract / 1 neutral: 0°; 3 RC: no change; 4–6 (ROI): UNSUPPORTED; else FAILED | same |
//! | DO_GIMBAL_MANAGER_PITCHYAW (1000), GIMBAL_MANAGER_SET_PITCHYAW | pitch p1 ° / `pitch` rad (NaN: unchanged); RETRACT / NEUTRAL flags: 0° | same |
//! | SET_MESSAGE_INTERVAL (511) | p1 message id, p2 µs (−1 off, 0 default); ids we do not stream: DENIED | same |
//! | REQUEST_MESSAGE (512), REQUEST_AUTOPILOT_CAPABILITIES (520), GET_HOME_POSITION (410) | ACCEPTED, then the message; unknown id: FAILED | same |
//! | anything else (COMMAND_LONG or COMMAND_INT) | UNSUPPORTED | UNSUPPORTED |
//!
//! COMMAND_INT carries the same commands with x, y, z in place of p5, p6, p7. REQUEST_DATA_STREAM
//! sets the stream rates (ALL, EXTENDED_STATUS, POSITION, EXTRA1, EXTRA3). TIMESYNC requests are
//! answered. Messages addressed to another system or component (non-zero and not ours) are
//! ignored and counted; so are message types the simulator does not handle.
//!
//! # Setpoints (SET_POSITION_TARGET_LOCAL_NED, SET_POSITION_TARGET_GLOBAL_INT)
//!
//! ArduCopter's rules (`handle_set_position_target_local_ned`): position is used unless all three
//! X/Y/Z ignore bits are set, likewise velocity and acceleration; position+velocity is flown as a
//! position target, velocity alone (MAVROS's 0x5C7 / 0xDC7) as a velocity target, position alone
//! as a position target; acceleration-only or nothing → "stop" (hold where it is). Frames:
//! LOCAL_NED (1) absolute from home; LOCAL_OFFSET_NED (7) position relative to the vehicle;
//! BODY_NED (8) and BODY_OFFSET_NED (9) position and velocity rotated by the vehicle's heading,
//! position relative to the vehicle, yaw relative to its heading; any other frame → stop. The
//! global message takes GLOBAL(_INT) (AMSL), GLOBAL_RELATIVE_ALT(_INT) and GLOBAL_TERRAIN_ALT(_INT)
//! (terrain = home altitude here). Yaw if not ignored, else yaw rate if not ignored, else keep the
//! heading. NaN/inf in a used field, |velocity| > `max_setpoint_speed_mps`, a position more than
//! 10 km away or |yaw rate| > 20 rad/s: rejected and counted, nothing changes.
//!
//! ArduPilot: setpoints act only in GUIDED (else dropped and counted); a setpoint cancels a
//! running takeoff (as ArduCopter's GUIDED does — do not stream before the takeoff completes);
//! while landed the vehicle stays on the ground whatever the velocity; velocity targets time out
//! after `guided_timeout_s` (GUID_TIMEOUT) to zero velocity; position targets do not time out.
//! PX4: setpoints are accepted in any mode (they feed the OFFBOARD stream check) and flown only in
//! OFFBOARD, also from the ground; they do not time out, losing the stream leaves OFFBOARD.
//!
//! # Automatic disarm
//!
//! Armed and on the ground (and not taking off): LAND / RTL disarm 1 s (ArduCopter's land
//! detector) or 2 s (PX4 COM_DISARM_LAND) after touchdown; otherwise after `disarm_delay_s`
//! (DISARM_DELAY / COM_DISARM_PRFLT, 10 s), PX4 after 2 s if it has flown since arming.
//!
//! # Telemetry (rates in [`AutopilotParams`]; changeable with SET_MESSAGE_INTERVAL / REQUEST_DATA_STREAM)
//!
//! HEARTBEAT; SYS_STATUS (a 4S 5 Ah battery draining with the modelled current); EXTENDED_SYS_STATE
//! (landed state); LOCAL_POSITION_NED; GLOBAL_POSITION_INT (lat/lon 1e7, alt mm AMSL, relative_alt
//! mm, vx/vy/vz cm/s NED, hdg cdeg 0…35999); ATTITUDE (roll, pitch, NED yaw, rates); ATTITUDE_QUATERNION;
//! MOUNT_ORIENTATION (pitch °, roll and yaw 0: a 2-axis gimbal; the `yaw_absolute` extension is not
//! sent because the crate is built without `mav2-message-extensions`). On request: AUTOPILOT_VERSION,
//! HOME_POSITION.
//!
//! # STATUSTEXT
//!
//! Texts ArduCopter itself sends are sent verbatim: "Arming motors", "Disarming motors",
//! "Arm: Mode not armable", "Flight mode change failed", "No such mode N". PX4's "Armed by external
//! command" / "Disarmed by external command" / "Disarmed by landing" likewise. Everything else the
//! simulator says (mode changes, takeoff, guided timeout, offboard loss…) starts with "SIM: ", so
//! nobody mistakes it for firmware behaviour. [`Autopilot::drain_events`] returns them all for the
//! node's log.
//!
//! Not simulated: parameters, missions, fences, failsafes (radio, battery, GCS), EKF, RC input,
//! CONDITION_YAW, DO_REPOSITION, DO_CHANGE_SPEED, message signing.

// The firmware being imitated still speaks SET_MODE, REQUEST_DATA_STREAM, DO_MOUNT_CONTROL,
// MOUNT_ORIENTATION and BODY_NED, which MAVLink marks deprecated; so do we, on purpose.
#![allow(deprecated)]

use std::collections::VecDeque;

use mavlink::dialects::ardupilotmega::{
    self as apm, MavAutopilot, MavCmd, MavDataStream, MavFrame, MavLandedState, MavMessage, MavModeFlag, MavProtocolCapability, MavResult, MavSeverity,
    MavState, MavSysStatusSensor, MavType, MavVtolState,
};
use mavlink::{MavHeader, Message};
use mavlink_wire::modes::{arducopter, mode_flag, px4_auto, px4_custom_mode, px4_main, VersionPolicy};
use serde::{Deserialize, Serialize};

use crate::geo::Home;
use crate::vehicle::{wrap_pi, Target, Vehicle, VehicleState};

use std::f64::consts::{FRAC_PI_2, TAU};

// ---------------------------------------------------------------------------------------------
// Defaults and constants
// ---------------------------------------------------------------------------------------------

/// ArduCopter GUID_TIMEOUT default: a GUIDED velocity target is zeroed 3 s after the last one.
pub const DEFAULT_GUIDED_TIMEOUT_S: f64 = 3.0;
/// PX4 COM_OF_LOSS_T default: OFFBOARD is lost 1 s after the last setpoint.
pub const DEFAULT_OFFBOARD_TIMEOUT_S: f64 = 1.0;
/// PX4 requires the offboard setpoint stream to run faster than 2 Hz before OFFBOARD can be
/// entered (PX4 offboard docs; DESIGN §4).
pub const DEFAULT_OFFBOARD_MIN_RATE_HZ: f64 = 2.0;
/// The window over which the offboard stream rate is measured.
const OFFBOARD_RATE_WINDOW_S: f64 = 1.0;
/// ArduCopter WPNAV_SPEED_UP default 250 cm/s: GUIDED takeoff climb rate.
pub const DEFAULT_TAKEOFF_SPEED_MPS: f64 = 2.5;
/// ArduCopter RTL_ALT default 1500 cm.
pub const DEFAULT_RTL_ALTITUDE_M: f64 = 15.0;
/// ArduCopter DISARM_DELAY and PX4 COM_DISARM_PRFLT default: disarm 10 s after arming if the
/// vehicle has not left the ground.
pub const DEFAULT_DISARM_DELAY_S: f64 = 10.0;
/// Setpoint sanity limit: no multirotor this simulates flies 50 m/s; larger values are garbage.
pub const DEFAULT_MAX_SETPOINT_SPEED_MPS: f64 = 50.0;
/// HEARTBEAT is always 1 Hz in both firmwares.
pub const DEFAULT_RATE_HEARTBEAT_HZ: f64 = 1.0;
/// SR_EXT_STAT 2 Hz, a common companion-link setting (SYS_STATUS, EXTENDED_SYS_STATE).
pub const DEFAULT_RATE_EXT_STAT_HZ: f64 = 2.0;
/// SR_POSITION 10 Hz: what MAVROS users set for a companion link (LOCAL_POSITION_NED,
/// GLOBAL_POSITION_INT); MAVROS's own `conn/stream_rate` default asks the same order.
pub const DEFAULT_RATE_POSITION_HZ: f64 = 10.0;
/// SR_EXTRA1 10 Hz (ATTITUDE; ATTITUDE_QUATERNION at the same rate here).
pub const DEFAULT_RATE_EXTRA1_HZ: f64 = 10.0;
/// MOUNT_ORIENTATION at 10 Hz: the mission reads the gimbal angle with every camera frame batch.
pub const DEFAULT_RATE_MOUNT_HZ: f64 = 10.0;

/// ArduCopter's land detector needs about 1 s of "landed" (LAND_DETECTOR_TRIGGER_SEC).
const ARDUCOPTER_LAND_DISARM_S: f64 = 1.0;
/// PX4 COM_DISARM_LAND default 2 s.
const PX4_LAND_DISARM_S: f64 = 2.0;
/// PX4 MIS_TAKEOFF_ALT default 2.5 m.
const PX4_DEFAULT_TAKEOFF_ALT_M: f64 = 2.5;
/// ArduCopter RTL_LOITER_TIME default 5000 ms above home before the final descent.
const RTL_LOITER_S: f64 = 5.0;
/// RTL leg "arrived" radius (ArduCopter WPNAV_RADIUS default 200 cm).
const RTL_ARRIVE_RADIUS_M: f64 = 2.0;
/// ...and slower than this (the vehicle has stopped there).
const RTL_ARRIVE_SPEED_MPS: f64 = 0.5;
/// Fraction of the kinematic stopping speed sqrt(2·a·d) a position leg flies at, leaving room for
/// the vehicle's velocity lag.
const APPROACH_MARGIN: f64 = 0.7;
/// A climb (takeoff, RTL climb) counts as done within this of the target altitude.
const CLIMB_DONE_TOLERANCE_M: f64 = 0.1;
/// Proportional gain of the takeoff altitude loop, 1/s (ArduCopter PSC_POSZ_P default 1).
const TAKEOFF_ALT_GAIN_PS: f64 = 1.0;
/// Highest takeoff altitude accepted, m: far above anything a plume mission flies.
const MAX_TAKEOFF_ALT_M: f64 = 1000.0;
/// A position setpoint further than this from home is garbage.
const MAX_SETPOINT_DISTANCE_M: f64 = 10_000.0;
/// A yaw rate setpoint beyond this is garbage (the vehicle itself is limited to ~1.6 rad/s).
const MAX_SETPOINT_YAW_RATE_RADPS: f64 = 20.0;
/// ArduPilot's magic param2 that forces a disarm in flight.
pub const FORCE_DISARM_MAGIC: f32 = 21196.0;
/// MAVLink message id of SET_MODE: ArduPilot's COMMAND_ACK for SET_MODE carries this.
pub const SET_MODE_MSG_ID: u16 = 11;
/// MAV_COMP_ID_GIMBAL: gimbal messages may be addressed to the gimbal component.
const MAV_COMP_ID_GIMBAL: u8 = 154;
/// Battery: a 4S LiPo of 5000 mAh, 4.2 V/cell full, 3.5 V/cell empty, 20 mΩ pack resistance.
const BATTERY_CELLS: f64 = 4.0;
const BATTERY_CAPACITY_MAH: f64 = 5000.0;
const CELL_FULL_V: f64 = 4.2;
const CELL_EMPTY_V: f64 = 3.5;
const PACK_RESISTANCE_OHM: f64 = 0.02;
/// Currents of a ~2 kg quad: avionics only, motors at idle on the ground, hover.
const CURRENT_DISARMED_A: f64 = 0.4;
const CURRENT_GROUND_IDLE_A: f64 = 3.0;
const CURRENT_HOVER_A: f64 = 15.0;
/// Firmware versions reported in AUTOPILOT_VERSION (major, minor, patch; type 255 = official).
const ARDUCOPTER_VERSION: u32 = (4 << 24) | (5 << 16) | (7 << 8) | 255;
const PX4_VERSION: u32 = (1 << 24) | (14 << 16) | (3 << 8) | 255;

// ---------------------------------------------------------------------------------------------
// Parameters
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Flavour {
    /// ArduCopter semantics (the paper's field setup).
    #[default]
    Ardupilot,
    /// PX4 semantics (the paper's simulation setup).
    Px4,
}

impl std::fmt::Display for Flavour {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Flavour::Ardupilot => "ardupilot",
            Flavour::Px4 => "px4",
        })
    }
}

/// | parameter | default | source |
/// |---|---|---|
/// | `flavour` | ardupilot | the paper's field vehicle |
/// | `system_id`, `component_id` | 1, 1 | SYSID_THISMAV / MAV_SYS_ID; MAV_COMP_ID_AUTOPILOT1 |
/// | `guided_timeout_s` | 3 | ArduCopter GUID_TIMEOUT |
/// | `offboard_timeout_s` | 1 | PX4 COM_OF_LOSS_T |
/// | `offboard_min_rate_hz` | 2 | PX4 offboard docs: stream > 2 Hz before and during OFFBOARD |
/// | `takeoff_speed_mps` | 2.5 | ArduCopter WPNAV_SPEED_UP 250 cm/s |
/// | `rtl_altitude_m` | 15 | ArduCopter RTL_ALT 1500 cm |
/// | `disarm_delay_s` | 10 | ArduCopter DISARM_DELAY, PX4 COM_DISARM_PRFLT (0 = never) |
/// | `max_setpoint_speed_mps` | 50 | sanity limit for setpoints |
/// | `rate_heartbeat_hz` | 1 | both firmwares |
/// | `rate_sys_status_hz`, `rate_extended_sys_state_hz` | 2, 2 | SR_EXT_STAT 2 |
/// | `rate_local_position_hz`, `rate_global_position_hz` | 10, 10 | SR_POSITION 10 (companion link) |
/// | `rate_attitude_hz`, `rate_attitude_quaternion_hz` | 10, 10 | SR_EXTRA1 10 |
/// | `rate_mount_orientation_hz` | 10 | the mission's gimbal read-back |
/// | `airborne_mode` | "" | the mode of a vehicle that starts airborne: "" = GUIDED (ArduPilot) / AUTO.LOITER (PX4); a hold mode such as LOITER lets a launch script hand over to GUIDED as the pilot does |
///
/// A rate of 0 turns the stream off (HEARTBEAT must stay on).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AutopilotParams {
    pub flavour: Flavour,
    pub system_id: u8,
    pub component_id: u8,
    pub guided_timeout_s: f64,
    pub offboard_timeout_s: f64,
    pub offboard_min_rate_hz: f64,
    pub takeoff_speed_mps: f64,
    pub rtl_altitude_m: f64,
    pub disarm_delay_s: f64,
    pub max_setpoint_speed_mps: f64,
    pub rate_heartbeat_hz: f64,
    pub rate_sys_status_hz: f64,
    pub rate_extended_sys_state_hz: f64,
    pub rate_local_position_hz: f64,
    pub rate_global_position_hz: f64,
    pub rate_attitude_hz: f64,
    pub rate_attitude_quaternion_hz: f64,
    pub rate_mount_orientation_hz: f64,
    pub airborne_mode: String,
}

impl Default for AutopilotParams {
    fn default() -> Self {
        AutopilotParams {
            flavour: Flavour::Ardupilot,
            system_id: 1,
            component_id: 1,
            guided_timeout_s: DEFAULT_GUIDED_TIMEOUT_S,
            offboard_timeout_s: DEFAULT_OFFBOARD_TIMEOUT_S,
            offboard_min_rate_hz: DEFAULT_OFFBOARD_MIN_RATE_HZ,
            takeoff_speed_mps: DEFAULT_TAKEOFF_SPEED_MPS,
            rtl_altitude_m: DEFAULT_RTL_ALTITUDE_M,
            disarm_delay_s: DEFAULT_DISARM_DELAY_S,
            max_setpoint_speed_mps: DEFAULT_MAX_SETPOINT_SPEED_MPS,
            rate_heartbeat_hz: DEFAULT_RATE_HEARTBEAT_HZ,
            rate_sys_status_hz: DEFAULT_RATE_EXT_STAT_HZ,
            rate_extended_sys_state_hz: DEFAULT_RATE_EXT_STAT_HZ,
            rate_local_position_hz: DEFAULT_RATE_POSITION_HZ,
            rate_global_position_hz: DEFAULT_RATE_POSITION_HZ,
            rate_attitude_hz: DEFAULT_RATE_EXTRA1_HZ,
            rate_attitude_quaternion_hz: DEFAULT_RATE_EXTRA1_HZ,
            rate_mount_orientation_hz: DEFAULT_RATE_MOUNT_HZ,
            airborne_mode: String::new(),
        }
    }
}

impl AutopilotParams {
    pub fn validate(&self) -> Result<(), String> {
        if self.system_id == 0 {
            return Err("autopilot.system_id must be 1..=255 (0 is the broadcast id)".into());
        }
        if self.component_id == 0 {
            return Err("autopilot.component_id must be 1..=255 (0 is MAV_COMP_ID_ALL)".into());
        }
        if !self.airborne_mode.is_empty() {
            match mode_by_name(self.flavour, &self.airborne_mode) {
                Some(m) if matches!(m.behaviour, Behaviour::Hold | Behaviour::Guided) => {}
                Some(_) => {
                    return Err(format!(
                        "autopilot.airborne_mode {}: not a mode that holds the vehicle (e.g. GUIDED, LOITER, BRAKE; PX4: AUTO.LOITER, POSCTL)",
                        self.airborne_mode
                    ))
                }
                None => return Err(format!("autopilot.airborne_mode {}: no such {} mode", self.airborne_mode, self.flavour)),
            }
        }
        let positive = [
            ("guided_timeout_s", self.guided_timeout_s),
            ("offboard_timeout_s", self.offboard_timeout_s),
            ("offboard_min_rate_hz", self.offboard_min_rate_hz),
            ("takeoff_speed_mps", self.takeoff_speed_mps),
            ("rtl_altitude_m", self.rtl_altitude_m),
            ("max_setpoint_speed_mps", self.max_setpoint_speed_mps),
            ("rate_heartbeat_hz", self.rate_heartbeat_hz),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("autopilot.{name} must be a finite number > 0, got {v}"));
            }
        }
        let non_negative = [
            ("disarm_delay_s", self.disarm_delay_s),
            ("rate_sys_status_hz", self.rate_sys_status_hz),
            ("rate_extended_sys_state_hz", self.rate_extended_sys_state_hz),
            ("rate_local_position_hz", self.rate_local_position_hz),
            ("rate_global_position_hz", self.rate_global_position_hz),
            ("rate_attitude_hz", self.rate_attitude_hz),
            ("rate_attitude_quaternion_hz", self.rate_attitude_quaternion_hz),
            ("rate_mount_orientation_hz", self.rate_mount_orientation_hz),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("autopilot.{name} must be a finite number >= 0, got {v}"));
            }
        }
        if self.rtl_altitude_m > MAX_TAKEOFF_ALT_M {
            return Err(format!("autopilot.rtl_altitude_m must be <= {MAX_TAKEOFF_ALT_M}, got {}", self.rtl_altitude_m));
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// Mode tables
// ---------------------------------------------------------------------------------------------

/// What a mode does in the simulator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Behaviour {
    /// Hold position and heading.
    Hold,
    /// ArduCopter GUIDED: setpoints, NAV_TAKEOFF.
    Guided,
    /// PX4 OFFBOARD.
    Offboard,
    /// PX4 AUTO.TAKEOFF.
    Takeoff,
    Rtl,
    Land,
    /// A real mode the simulator refuses to enter.
    NotSimulated,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ModeDef {
    pub name: &'static str,
    /// The HEARTBEAT custom_mode.
    pub custom_mode: u32,
    pub behaviour: Behaviour,
    pub armable: bool,
    /// base_mode flags the firmware sets in this mode (without CUSTOM_MODE_ENABLED / SAFETY_ARMED).
    base_flags: u8,
}

const F_MANUAL: u8 = mode_flag::MANUAL_INPUT_ENABLED;
const F_STABILIZE: u8 = mode_flag::STABILIZE_ENABLED;
const F_GUIDED: u8 = mode_flag::GUIDED_ENABLED;
const F_AUTO: u8 = mode_flag::AUTO_ENABLED;
const F_CUSTOM: u8 = mode_flag::CUSTOM_MODE_ENABLED;
const F_ARMED: u8 = mode_flag::SAFETY_ARMED;

const fn ac(name: &'static str, n: u32, behaviour: Behaviour, armable: bool, guided_flag: bool) -> ModeDef {
    ModeDef { name, custom_mode: n, behaviour, armable, base_flags: F_STABILIZE | F_MANUAL | if guided_flag { F_GUIDED } else { 0 } }
}

const fn px(name: &'static str, main: u8, sub: u8, behaviour: Behaviour, armable: bool) -> ModeDef {
    let base_flags = match main {
        px4_main::MANUAL | px4_main::ALTCTL | px4_main::POSCTL | px4_main::STABILIZED => F_MANUAL | F_STABILIZE,
        px4_main::ACRO | px4_main::RATTITUDE => F_MANUAL,
        _ => F_AUTO | F_GUIDED | F_STABILIZE,
    };
    ModeDef { name, custom_mode: px4_custom_mode(main, sub), behaviour, armable, base_flags }
}

use Behaviour::{Guided as G, Hold as H, Land as L, NotSimulated as N, Offboard as O, Rtl as R, Takeoff as T};

/// ArduCopter's modes as simulated (the numbers: `mavlink_wire::modes`, ArduCopter/mode.h
/// `Mode::Number`).
pub const ARDUCOPTER_MODES: &[ModeDef] = &[
    ac("STABILIZE", arducopter::STABILIZE, H, true, false),
    ac("ACRO", arducopter::ACRO, N, true, false),
    ac("ALT_HOLD", arducopter::ALT_HOLD, H, true, false),
    ac("AUTO", arducopter::AUTO, N, false, true),
    ac("GUIDED", arducopter::GUIDED, G, true, true),
    ac("LOITER", arducopter::LOITER, H, true, true),
    ac("RTL", arducopter::RTL, R, false, true),
    ac("CIRCLE", arducopter::CIRCLE, N, false, true),
    ac("LAND", arducopter::LAND, L, false, false),
    ac("DRIFT", arducopter::DRIFT, N, true, false),
    ac("SPORT", arducopter::SPORT, N, true, false),
    ac("FLIP", arducopter::FLIP, N, false, false),
    ac("AUTOTUNE", arducopter::AUTOTUNE, N, false, false),
    ac("POSHOLD", arducopter::POSHOLD, H, true, true),
    ac("BRAKE", arducopter::BRAKE, H, false, true),
    ac("THROW", arducopter::THROW, N, true, false),
    ac("AVOID_ADSB", arducopter::AVOID_ADSB, N, false, true),
    ac("GUIDED_NOGPS", arducopter::GUIDED_NOGPS, N, true, false),
    ac("SMART_RTL", arducopter::SMART_RTL, N, false, true),
    ac("FLOWHOLD", arducopter::FLOWHOLD, N, true, false),
    ac("FOLLOW", arducopter::FOLLOW, N, false, true),
    ac("ZIGZAG", arducopter::ZIGZAG, N, true, false),
    ac("SYSTEMID", arducopter::SYSTEMID, N, false, false),
    ac("AUTOROTATE", arducopter::AUTOROTATE, N, false, false),
    ac("AUTO_RTL", arducopter::AUTO_RTL, N, false, false),
    ac("TURTLE", arducopter::TURTLE, N, true, false),
];

/// PX4's modes as simulated (main / sub numbers: `mavlink_wire::modes`, px4_custom_mode.h),
/// named as QGroundControl shows them.
pub const PX4_MODES: &[ModeDef] = &[
    px("MANUAL", px4_main::MANUAL, 0, N, true),
    px("ALTCTL", px4_main::ALTCTL, 0, H, true),
    px("POSCTL", px4_main::POSCTL, 0, H, true),
    px("AUTO.READY", px4_main::AUTO, px4_auto::READY, N, true),
    px("AUTO.TAKEOFF", px4_main::AUTO, px4_auto::TAKEOFF, T, true),
    px("AUTO.LOITER", px4_main::AUTO, px4_auto::LOITER, H, true),
    px("AUTO.MISSION", px4_main::AUTO, px4_auto::MISSION, N, true),
    px("AUTO.RTL", px4_main::AUTO, px4_auto::RTL, R, false),
    px("AUTO.LAND", px4_main::AUTO, px4_auto::LAND, L, false),
    px("AUTO.RTGS", px4_main::AUTO, px4_auto::RTGS, N, false),
    px("AUTO.FOLLOW_TARGET", px4_main::AUTO, px4_auto::FOLLOW_TARGET, N, false),
    px("AUTO.PRECLAND", px4_main::AUTO, px4_auto::PRECLAND, N, false),
    px("ACRO", px4_main::ACRO, 0, N, true),
    px("OFFBOARD", px4_main::OFFBOARD, 0, O, true),
    px("STABILIZED", px4_main::STABILIZED, 0, N, true),
    px("RATTITUDE", px4_main::RATTITUDE, 0, N, true),
];

pub fn mode_table(flavour: Flavour) -> &'static [ModeDef] {
    match flavour {
        Flavour::Ardupilot => ARDUCOPTER_MODES,
        Flavour::Px4 => PX4_MODES,
    }
}

pub fn mode_by_name(flavour: Flavour, name: &str) -> Option<ModeDef> {
    mode_table(flavour).iter().copied().find(|m| m.name.eq_ignore_ascii_case(name))
}

pub fn mode_by_custom(flavour: Flavour, custom_mode: u32) -> Option<ModeDef> {
    mode_table(flavour).iter().copied().find(|m| m.custom_mode == custom_mode)
}

fn mode_named(flavour: Flavour, name: &str) -> ModeDef {
    // The names used internally are all in the tables (a test checks it).
    mode_by_name(flavour, name).unwrap_or(mode_table(flavour)[0])
}

// ---------------------------------------------------------------------------------------------
// Frames
// ---------------------------------------------------------------------------------------------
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

// ---------------------------------------------------------------------------------------------
// Setpoints
// ---------------------------------------------------------------------------------------------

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
    fn stops(&self) -> bool {
        matches!(self, SetpointError::UnsupportedFrame(_) | SetpointError::UnsupportedMask(_))
    }
}

/// The raw fields common to both SET_POSITION_TARGET messages.
struct RawSetpoint {
    mask: u16,
    vel_ned: [f32; 3],
    yaw: f32,
    yaw_rate: f32,
}

const MASK_POS: u16 = 0b111;
const MASK_VEL: u16 = 0b111_000;
const MASK_YAW: u16 = 1024;
const MASK_YAW_RATE: u16 = 2048;

fn finite3(v: [f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn norm3(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

fn f3(v: [f32; 3]) -> [f64; 3] {
    [v[0] as f64, v[1] as f64, v[2] as f64]
}

/// Builds the setpoint from a position already converted to ENU (or `None` if ignored).
fn finish_setpoint(raw: &RawSetpoint, pos_enu: Option<[f64; 3]>, body_frame: bool, state: &VehicleState, max_speed: f64) -> Result<Setpoint, SetpointError> {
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

// ---------------------------------------------------------------------------------------------
// Outputs, events, counters
// ---------------------------------------------------------------------------------------------

/// Something the autopilot sends.
// MavMessage is 280 bytes whatever it holds; boxing it would only add an allocation per message.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum Outgoing {
    /// A message the mavlink crate encodes.
    Message(MavMessage),
    /// COMMAND_ACK (id 77). Its `command` is a u16 on the wire; ArduPilot acks the SET_MODE
    /// *message* with command = 11, which is no MAV_CMD value, and mavlink 0.21's `MavCmd` enum
    /// cannot hold it (nor decode it: an unknown enum value is a parse error). So every ack is
    /// carried as plain numbers and the link frames it by hand (`mavlink_wire::frame::encode_command_ack`).
    CommandAck { command: u16, result: MavResult },
}

impl Outgoing {
    pub fn message_id(&self) -> u32 {
        match self {
            Outgoing::Message(m) => m.message_id(),
            Outgoing::CommandAck { .. } => 77,
        }
    }
}

/// A COMMAND_LONG / COMMAND_INT whose command id the dialect does not know (it cannot be decoded
/// into a `MavMessage`); the link extracts these fields by hand.
pub use mavlink_wire::frame::CommandFields as UnknownCommand;

#[derive(Debug, Clone, PartialEq)]
pub struct AutopilotEvent {
    pub time_s: f64,
    pub severity: MavSeverity,
    pub text: String,
}

#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct AutopilotCounters {
    /// Every message passed to `handle` (including the ignored ones).
    pub messages_handled: u64,
    /// Addressed to another system or component.
    pub ignored_wrong_target: u64,
    /// Message types the simulator does not handle.
    pub ignored_unknown: u64,
    /// NaN/inf/out of range/unsupported frame or type_mask.
    pub rejected_setpoints: u64,
    /// Valid setpoints that did not steer (ArduPilot outside GUIDED; PX4 outside OFFBOARD).
    pub setpoints_not_applied: u64,
    pub setpoints_applied: u64,
    /// COMMAND_LONG / COMMAND_INT / SET_MODE received (addressed to us).
    pub commands: u64,
    /// Commands answered with anything but ACCEPTED.
    pub nacked_commands: u64,
    pub guided_timeouts: u64,
    pub offboard_losses: u64,
}

// ---------------------------------------------------------------------------------------------
// Telemetry streams
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum StreamId {
    Heartbeat,
    SysStatus,
    ExtendedSysState,
    LocalPositionNed,
    GlobalPositionInt,
    Attitude,
    AttitudeQuaternion,
    MountOrientation,
}

const STREAMS: [(StreamId, u32); 8] = [
    (StreamId::Heartbeat, 0),
    (StreamId::SysStatus, 1),
    (StreamId::ExtendedSysState, 245),
    (StreamId::LocalPositionNed, 32),
    (StreamId::GlobalPositionInt, 33),
    (StreamId::Attitude, 30),
    (StreamId::AttitudeQuaternion, 31),
    (StreamId::MountOrientation, 265),
];

const MSG_AUTOPILOT_VERSION: u32 = 148;
const MSG_HOME_POSITION: u32 = 242;

#[derive(Debug, Clone, Copy)]
struct Stream {
    id: StreamId,
    msg_id: u32,
    default_interval_s: Option<f64>,
    interval_s: Option<f64>,
    next_due_s: f64,
}

fn interval_of(rate_hz: f64) -> Option<f64> {
    (rate_hz > 0.0).then(|| 1.0 / rate_hz)
}

// ---------------------------------------------------------------------------------------------
// The autopilot
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq)]
enum GuidedTarget {
    /// Hold `hold` (GUIDED entry, stop, after takeoff).
    None,
    Velocity {
        vel: [f64; 3],
        yaw: YawCmd,
        rx_s: f64,
    },
    Position {
        pos: [f64; 3],
        yaw: YawCmd,
    },
    /// Velocity target timed out: zero velocity.
    TimedOut,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum RtlPhase {
    Climb,
    Return,
    Loiter { since_s: f64 },
    Descend,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Takeoff {
    alt_m: f64,
    xy: [f64; 2],
}

#[derive(Debug)]
pub struct Autopilot {
    p: AutopilotParams,
    home: Home,
    initialised: bool,
    boot_s: Option<f64>,
    mode: ModeDef,
    armed: bool,
    flown_since_arm: bool,
    ground_since_s: Option<f64>,
    hold_pos: [f64; 3],
    hold_yaw: f64,
    guided: GuidedTarget,
    takeoff: Option<Takeoff>,
    rtl_phase: RtlPhase,
    rtl_alt_m: f64,
    land_xy: [f64; 2],
    /// PX4: receive times of recent setpoints and the last one.
    sp_times: VecDeque<f64>,
    last_sp: Option<(f64, Setpoint)>,
    streams: Vec<Stream>,
    consumed_mah: f64,
    current_a: f64,
    last_tick_s: Option<f64>,
    last_att: Option<(f64, f64, f64)>,
    att_rates: (f64, f64),
    counters: AutopilotCounters,
    events: Vec<AutopilotEvent>,
    texts: Vec<Outgoing>,
}

fn ack(command: u16, result: MavResult) -> Outgoing {
    Outgoing::CommandAck { command, result }
}

/// A command decoded from COMMAND_LONG or COMMAND_INT.
struct Cmd {
    command: MavCmd,
    p: [f32; 7],
}

impl Autopilot {
    pub fn new(p: &AutopilotParams, home: &Home) -> Result<Autopilot, String> {
        p.validate()?;
        home.validate()?;
        let rates = [
            p.rate_heartbeat_hz,
            p.rate_sys_status_hz,
            p.rate_extended_sys_state_hz,
            p.rate_local_position_hz,
            p.rate_global_position_hz,
            p.rate_attitude_hz,
            p.rate_attitude_quaternion_hz,
            p.rate_mount_orientation_hz,
        ];
        let streams = STREAMS
            .iter()
            .zip(rates)
            .map(|(&(id, msg_id), r)| Stream { id, msg_id, default_interval_s: interval_of(r), interval_s: interval_of(r), next_due_s: 0.0 })
            .collect();
        let start = match p.flavour {
            Flavour::Ardupilot => mode_named(Flavour::Ardupilot, "STABILIZE"),
            Flavour::Px4 => mode_named(Flavour::Px4, "AUTO.LOITER"),
        };
        Ok(Autopilot {
            p: p.clone(),
            home: home.clone(),
            initialised: false,
            boot_s: None,
            mode: start,
            armed: false,
            flown_since_arm: false,
            ground_since_s: None,
            hold_pos: [0.0; 3],
            hold_yaw: 0.0,
            guided: GuidedTarget::None,
            takeoff: None,
            rtl_phase: RtlPhase::Climb,
            rtl_alt_m: p.rtl_altitude_m,
            land_xy: [0.0; 2],
            sp_times: VecDeque::new(),
            last_sp: None,
            streams,
            consumed_mah: 0.0,
            current_a: CURRENT_DISARMED_A,
            last_tick_s: None,
            last_att: None,
            att_rates: (0.0, 0.0),
            counters: AutopilotCounters::default(),
            events: Vec::new(),
            texts: Vec::new(),
        })
    }

    /// (Re)starts the flight controller around the vehicle as it is now: on the ground →
    /// disarmed in STABILIZE (ArduPilot) / AUTO.LOITER (PX4); in the air → armed, holding in
    /// GUIDED (ArduPilot, the paper's start condition) / AUTO.LOITER (PX4). Called on the first
    /// `handle`/`tick` if never called; call it again after teleporting the vehicle.
    pub fn reset(&mut self, now_s: f64, vehicle: &mut Vehicle) {
        let s = *vehicle.state();
        self.initialised = true;
        self.boot_s.get_or_insert(now_s);
        self.takeoff = None;
        self.guided = GuidedTarget::None;
        self.sp_times.clear();
        self.last_sp = None;
        self.ground_since_s = None;
        self.flown_since_arm = false;
        self.armed = !s.on_ground;
        let name = match (self.p.flavour, s.on_ground) {
            (Flavour::Ardupilot, true) => "STABILIZE",
            (_, false) if !self.p.airborne_mode.is_empty() => self.p.airborne_mode.as_str(),
            (Flavour::Ardupilot, false) => "GUIDED",
            (Flavour::Px4, _) => "AUTO.LOITER",
        };
        self.mode = mode_named(self.p.flavour, name);
        self.capture_hold(&s);
        for st in &mut self.streams {
            st.next_due_s = now_s;
        }
        self.last_tick_s = Some(now_s);
        self.apply(now_s, vehicle);
        self.event(
            now_s,
            MavSeverity::MAV_SEVERITY_INFO,
            format!("SIM: autopilot ready, {} {}", self.mode.name, if self.armed { "armed" } else { "disarmed" }),
            false,
        );
    }

    fn ensure_init(&mut self, now_s: f64, vehicle: &mut Vehicle) {
        if !self.initialised {
            self.reset(now_s, vehicle);
        }
    }

    pub fn params(&self) -> &AutopilotParams {
        &self.p
    }
    pub fn flavour(&self) -> Flavour {
        self.p.flavour
    }
    /// Our header for the link (sequence numbers are the link's business).
    pub fn header(&self) -> MavHeader {
        MavHeader { system_id: self.p.system_id as u32, component_id: self.p.component_id, sequence: 0 }
    }
    pub fn version_policy(&self) -> VersionPolicy {
        match self.p.flavour {
            Flavour::Ardupilot => VersionPolicy::V2,
            Flavour::Px4 => VersionPolicy::Auto,
        }
    }
    pub fn mode(&self) -> ModeDef {
        self.mode
    }
    pub fn mode_name(&self) -> &'static str {
        self.mode.name
    }
    /// The HEARTBEAT custom_mode (the ArduCopter mode number, or PX4's encoded main/sub mode).
    pub fn custom_mode(&self) -> u32 {
        self.mode.custom_mode
    }
    pub fn armed(&self) -> bool {
        self.armed
    }
    pub fn counters(&self) -> &AutopilotCounters {
        &self.counters
    }
    /// Battery state of charge, % (0…100).
    pub fn battery_remaining_pct(&self) -> f64 {
        (100.0 * (1.0 - self.consumed_mah / BATTERY_CAPACITY_MAH)).clamp(0.0, 100.0)
    }
    /// Human-readable events since the last call (everything sent as STATUSTEXT and more).
    pub fn drain_events(&mut self) -> Vec<AutopilotEvent> {
        std::mem::take(&mut self.events)
    }

    fn event(&mut self, now_s: f64, severity: MavSeverity, text: String, statustext: bool) {
        if statustext {
            let t: &str = &text;
            // STATUSTEXT holds 50 bytes; cut on a character boundary.
            let mut end = t.len().min(50);
            while !t.is_char_boundary(end) {
                end -= 1;
            }
            self.texts.push(Outgoing::Message(MavMessage::STATUSTEXT(apm::STATUSTEXT_DATA { severity, text: t[..end].into() })));
        }
        self.events.push(AutopilotEvent { time_s: now_s, severity, text });
    }

    fn say(&mut self, now_s: f64, severity: MavSeverity, text: impl Into<String>) {
        self.event(now_s, severity, text.into(), true);
    }

    fn time_boot_ms(&self, now_s: f64) -> u32 {
        let ms = ((now_s - self.boot_s.unwrap_or(now_s)) * 1000.0).max(0.0) as u64;
        (ms % (1u64 << 32)) as u32
    }

    fn capture_hold(&mut self, s: &VehicleState) {
        self.hold_pos = if s.on_ground { [s.pos[0], s.pos[1], 0.0] } else { s.pos };
        self.hold_yaw = s.yaw;
    }

    fn px4(&self) -> bool {
        self.p.flavour == Flavour::Px4
    }

    fn refused(&self) -> MavResult {
        match self.p.flavour {
            Flavour::Ardupilot => MavResult::MAV_RESULT_FAILED,
            Flavour::Px4 => MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
        }
    }

    // --- modes --------------------------------------------------------------------------------

    fn enter_mode(&mut self, now_s: f64, m: ModeDef, s: &VehicleState) {
        let old = self.mode;
        self.mode = m;
        self.takeoff = None;
        self.guided = GuidedTarget::None;
        self.capture_hold(s);
        match m.behaviour {
            Behaviour::Rtl => {
                self.rtl_phase = RtlPhase::Climb;
                self.rtl_alt_m = self.p.rtl_altitude_m.max(s.pos[2]);
                self.land_xy = [s.pos[0], s.pos[1]];
            }
            Behaviour::Land => {
                self.land_xy = [s.pos[0], s.pos[1]];
                self.ground_since_s = None;
            }
            Behaviour::Offboard => {
                if let Some((_, sp)) = self.last_sp {
                    self.guided = guided_from(sp, now_s);
                }
            }
            Behaviour::Takeoff if self.armed && s.on_ground => {
                self.takeoff = Some(Takeoff { alt_m: PX4_DEFAULT_TAKEOFF_ALT_M, xy: [s.pos[0], s.pos[1]] });
            }
            _ => {}
        }
        if old != m {
            self.say(now_s, MavSeverity::MAV_SEVERITY_INFO, format!("SIM: mode {} -> {}", old.name, m.name));
        }
    }

    /// A mode change asked by MAVLink. `m` is None for a number that is no mode.
    fn request_mode(&mut self, now_s: f64, requested: u32, m: Option<ModeDef>, s: &VehicleState) -> MavResult {
        let Some(m) = m else {
            match self.p.flavour {
                Flavour::Ardupilot => self.say(now_s, MavSeverity::MAV_SEVERITY_WARNING, format!("No such mode {requested}")),
                Flavour::Px4 => self.say(now_s, MavSeverity::MAV_SEVERITY_WARNING, format!("SIM: no such mode {requested:#010x}")),
            }
            return self.refused();
        };
        if m == self.mode {
            return MavResult::MAV_RESULT_ACCEPTED;
        }
        if m.behaviour == Behaviour::NotSimulated {
            if !self.px4() {
                self.say(now_s, MavSeverity::MAV_SEVERITY_WARNING, "Flight mode change failed");
            }
            self.say(now_s, MavSeverity::MAV_SEVERITY_WARNING, format!("SIM: mode {} is not simulated", m.name));
            return self.refused();
        }
        if m.behaviour == Behaviour::Offboard && !self.offboard_stream_ok(now_s) {
            self.say(now_s, MavSeverity::MAV_SEVERITY_WARNING, "SIM: OFFBOARD refused, no setpoint stream");
            return MavResult::MAV_RESULT_TEMPORARILY_REJECTED;
        }
        self.enter_mode(now_s, m, s);
        MavResult::MAV_RESULT_ACCEPTED
    }

    fn offboard_stream_ok(&mut self, now_s: f64) -> bool {
        self.prune_sp_times(now_s);
        let fresh = self.last_sp.is_some_and(|(t, _)| now_s - t <= self.p.offboard_timeout_s);
        fresh && (self.sp_times.len() as f64 / OFFBOARD_RATE_WINDOW_S) > self.p.offboard_min_rate_hz
    }

    fn prune_sp_times(&mut self, now_s: f64) {
        while self.sp_times.front().is_some_and(|&t| now_s - t > OFFBOARD_RATE_WINDOW_S) {
            self.sp_times.pop_front();
        }
    }

    // --- arming -------------------------------------------------------------------------------

    fn arm(&mut self, now_s: f64, s: &VehicleState) -> MavResult {
        if self.armed {
            return MavResult::MAV_RESULT_ACCEPTED;
        }
        if !self.mode.armable {
            if self.px4() {
                self.say(now_s, MavSeverity::MAV_SEVERITY_CRITICAL, format!("SIM: arming denied in {}", self.mode.name));
            } else {
                self.say(now_s, MavSeverity::MAV_SEVERITY_CRITICAL, "Arm: Mode not armable");
            }
            return self.refused();
        }
        self.armed = true;
        self.flown_since_arm = false;
        self.ground_since_s = None;
        self.capture_hold(s);
        self.guided = GuidedTarget::None;
        if self.mode.behaviour == Behaviour::Takeoff && s.on_ground {
            self.takeoff = Some(Takeoff { alt_m: PX4_DEFAULT_TAKEOFF_ALT_M, xy: [s.pos[0], s.pos[1]] });
        }
        if let (Behaviour::Offboard, Some((_, sp))) = (self.mode.behaviour, self.last_sp) {
            self.guided = guided_from(sp, now_s);
        }
        let text = if self.px4() { "Armed by external command" } else { "Arming motors" };
        self.say(now_s, MavSeverity::MAV_SEVERITY_INFO, text);
        MavResult::MAV_RESULT_ACCEPTED
    }

    fn disarm(&mut self, now_s: f64, why: &str) {
        self.armed = false;
        self.takeoff = None;
        self.guided = GuidedTarget::None;
        self.ground_since_s = None;
        let text = match (self.p.flavour, why) {
            (Flavour::Ardupilot, _) => "Disarming motors".to_string(),
            (Flavour::Px4, "command") => "Disarmed by external command".to_string(),
            (Flavour::Px4, "landed") => "Disarmed by landing".to_string(),
            (Flavour::Px4, other) => format!("SIM: disarmed ({other})"),
        };
        self.say(now_s, MavSeverity::MAV_SEVERITY_INFO, text);
    }

    fn arm_disarm(&mut self, now_s: f64, p1: f32, p2: f32, s: &VehicleState) -> MavResult {
        if p1 == 1.0 {
            return self.arm(now_s, s);
        }
        if p1 == 0.0 {
            if !self.armed {
                return MavResult::MAV_RESULT_ACCEPTED;
            }
            if !s.on_ground && p2 != FORCE_DISARM_MAGIC {
                self.event(now_s, MavSeverity::MAV_SEVERITY_WARNING, "SIM: disarm refused in flight (param2 21196 forces it)".into(), false);
                return self.refused();
            }
            self.disarm(now_s, "command");
            return MavResult::MAV_RESULT_ACCEPTED;
        }
        MavResult::MAV_RESULT_UNSUPPORTED
    }

    // --- commands -----------------------------------------------------------------------------

    fn takeoff_cmd(&mut self, now_s: f64, p7: f32, s: &VehicleState) -> MavResult {
        let p7 = p7 as f64;
        if self.px4() {
            if !self.armed || !s.on_ground {
                self.event(now_s, MavSeverity::MAV_SEVERITY_WARNING, "SIM: takeoff refused (needs armed, on the ground)".into(), false);
                return MavResult::MAV_RESULT_TEMPORARILY_REJECTED;
            }
            // PX4: param7 is AMSL; NaN asks for the default takeoff altitude.
            let alt = if p7.is_finite() { p7 - self.home.altitude_m } else { PX4_DEFAULT_TAKEOFF_ALT_M };
            if !(alt > 0.0 && alt <= MAX_TAKEOFF_ALT_M) {
                return MavResult::MAV_RESULT_DENIED;
            }
            let m = mode_named(Flavour::Px4, "AUTO.TAKEOFF");
            self.enter_mode(now_s, m, s);
            self.takeoff = Some(Takeoff { alt_m: alt, xy: [s.pos[0], s.pos[1]] });
            self.say(now_s, MavSeverity::MAV_SEVERITY_INFO, format!("SIM: takeoff to {alt:.1} m"));
            return MavResult::MAV_RESULT_ACCEPTED;
        }
        // ArduCopter Mode::do_user_takeoff: GUIDED, armed, landed, climbing.
        if self.mode.behaviour != Behaviour::Guided || !self.armed || !s.on_ground {
            self.event(now_s, MavSeverity::MAV_SEVERITY_WARNING, "SIM: takeoff refused (needs GUIDED, armed, on the ground)".into(), false);
            return MavResult::MAV_RESULT_FAILED;
        }
        if !(p7.is_finite() && p7 > s.pos[2] && p7 <= MAX_TAKEOFF_ALT_M) {
            return MavResult::MAV_RESULT_FAILED;
        }
        self.takeoff = Some(Takeoff { alt_m: p7, xy: [s.pos[0], s.pos[1]] });
        self.guided = GuidedTarget::None;
        self.say(now_s, MavSeverity::MAV_SEVERITY_INFO, format!("SIM: takeoff to {p7:.1} m"));
        MavResult::MAV_RESULT_ACCEPTED
    }

    fn mount_control(&mut self, pitch_deg: f32, mode: f32, vehicle: &mut Vehicle) -> MavResult {
        match mode as i32 {
            _ if !mode.is_finite() || mode.fract() != 0.0 => MavResult::MAV_RESULT_FAILED,
            0 | 1 => {
                vehicle.set_gimbal_pitch(0.0);
                MavResult::MAV_RESULT_ACCEPTED
            }
            2 => {
                if !pitch_deg.is_finite() {
                    return MavResult::MAV_RESULT_DENIED;
                }
                vehicle.set_gimbal_pitch(pitch_deg as f64);
                MavResult::MAV_RESULT_ACCEPTED
            }
            3 => MavResult::MAV_RESULT_ACCEPTED,
            4..=6 => MavResult::MAV_RESULT_UNSUPPORTED,
            _ => MavResult::MAV_RESULT_FAILED,
        }
    }

    fn gimbal_pitch_yaw(&mut self, pitch_deg: f64, flags: u32, vehicle: &mut Vehicle) -> MavResult {
        const RETRACT: u32 = 1;
        const NEUTRAL: u32 = 2;
        if flags & (RETRACT | NEUTRAL) != 0 {
            vehicle.set_gimbal_pitch(0.0);
        } else if pitch_deg.is_finite() {
            vehicle.set_gimbal_pitch(pitch_deg);
        }
        MavResult::MAV_RESULT_ACCEPTED
    }

    fn set_message_interval(&mut self, now_s: f64, msg_id: f32, interval_us: f32) -> MavResult {
        if !(msg_id.is_finite() && interval_us.is_finite()) {
            return MavResult::MAV_RESULT_DENIED;
        }
        let id = msg_id as u32;
        let Some(st) = self.streams.iter_mut().find(|s| s.msg_id == id) else {
            return MavResult::MAV_RESULT_DENIED;
        };
        st.interval_s = if interval_us < 0.0 {
            None
        } else if interval_us == 0.0 {
            st.default_interval_s
        } else {
            Some((interval_us as f64 * 1e-6).max(1e-3))
        };
        st.next_due_s = now_s;
        MavResult::MAV_RESULT_ACCEPTED
    }

    fn request_data_stream(&mut self, now_s: f64, d: &apm::REQUEST_DATA_STREAM_DATA) {
        let ids: &[StreamId] = match d.req_stream_id {
            MavDataStream::MAV_DATA_STREAM_ALL => &[
                StreamId::SysStatus,
                StreamId::ExtendedSysState,
                StreamId::LocalPositionNed,
                StreamId::GlobalPositionInt,
                StreamId::Attitude,
                StreamId::AttitudeQuaternion,
                StreamId::MountOrientation,
            ],
            MavDataStream::MAV_DATA_STREAM_EXTENDED_STATUS => &[StreamId::SysStatus, StreamId::ExtendedSysState],
            MavDataStream::MAV_DATA_STREAM_POSITION => &[StreamId::LocalPositionNed, StreamId::GlobalPositionInt],
            MavDataStream::MAV_DATA_STREAM_EXTRA1 => &[StreamId::Attitude, StreamId::AttitudeQuaternion],
            MavDataStream::MAV_DATA_STREAM_EXTRA3 => &[StreamId::MountOrientation],
            _ => &[],
        };
        let interval = if d.start_stop == 0 || d.req_message_rate == 0 { None } else { Some(1.0 / d.req_message_rate as f64) };
        for st in self.streams.iter_mut().filter(|s| ids.contains(&s.id)) {
            st.interval_s = interval;
            st.next_due_s = now_s;
        }
    }

    /// A message that REQUEST_MESSAGE (or its older cousins) can ask for.
    fn requested_message(&mut self, now_s: f64, msg_id: u32, vehicle: &Vehicle) -> Option<MavMessage> {
        if msg_id == MSG_AUTOPILOT_VERSION {
            return Some(self.autopilot_version());
        }
        if msg_id == MSG_HOME_POSITION {
            return Some(self.home_position());
        }
        let id = STREAMS.iter().find(|(_, m)| *m == msg_id)?.0;
        Some(self.build(id, now_s, vehicle))
    }

    fn command(&mut self, now_s: f64, c: &Cmd, vehicle: &mut Vehicle) -> (MavResult, Vec<Outgoing>) {
        let s = *vehicle.state();
        let p = c.p;
        let mut extra = Vec::new();
        let result = match c.command {
            MavCmd::MAV_CMD_DO_SET_MODE => {
                if (p[0] as u32) & F_CUSTOM as u32 == 0 || !p[0].is_finite() || !p[1].is_finite() {
                    MavResult::MAV_RESULT_DENIED
                } else if self.px4() {
                    let (main, sub) = (p[1] as u8, if p[2].is_finite() { p[2] as u8 } else { 0 });
                    let cm = px4_custom_mode(main, sub);
                    self.request_mode(now_s, cm, mode_by_custom(Flavour::Px4, cm), &s)
                } else {
                    let n = p[1] as u32;
                    self.request_mode(now_s, n, mode_by_custom(Flavour::Ardupilot, n), &s)
                }
            }
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => self.arm_disarm(now_s, p[0], p[1], &s),
            MavCmd::MAV_CMD_NAV_TAKEOFF => self.takeoff_cmd(now_s, p[6], &s),
            MavCmd::MAV_CMD_NAV_LAND => {
                let m = mode_named(self.p.flavour, if self.px4() { "AUTO.LAND" } else { "LAND" });
                self.request_mode(now_s, m.custom_mode, Some(m), &s)
            }
            MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH => {
                let m = mode_named(self.p.flavour, if self.px4() { "AUTO.RTL" } else { "RTL" });
                self.request_mode(now_s, m.custom_mode, Some(m), &s)
            }
            MavCmd::MAV_CMD_DO_MOUNT_CONTROL => self.mount_control(p[0], p[6], vehicle),
            MavCmd::MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW => {
                let flags = if p[4].is_finite() && p[4] >= 0.0 { p[4] as u32 } else { 0 };
                self.gimbal_pitch_yaw(p[0] as f64, flags, vehicle)
            }
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => self.set_message_interval(now_s, p[0], p[1]),
            MavCmd::MAV_CMD_REQUEST_MESSAGE => match p[0].is_finite().then(|| self.requested_message(now_s, p[0] as u32, vehicle)).flatten() {
                Some(m) => {
                    extra.push(Outgoing::Message(m));
                    MavResult::MAV_RESULT_ACCEPTED
                }
                None => MavResult::MAV_RESULT_FAILED,
            },
            MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => {
                extra.push(Outgoing::Message(self.autopilot_version()));
                MavResult::MAV_RESULT_ACCEPTED
            }
            MavCmd::MAV_CMD_GET_HOME_POSITION => {
                extra.push(Outgoing::Message(self.home_position()));
                MavResult::MAV_RESULT_ACCEPTED
            }
            _ => MavResult::MAV_RESULT_UNSUPPORTED,
        };
        (result, extra)
    }

    fn finish_command(&mut self, command: u16, result: MavResult, extra: Vec<Outgoing>) -> Vec<Outgoing> {
        if result != MavResult::MAV_RESULT_ACCEPTED {
            self.counters.nacked_commands += 1;
        }
        let mut out = vec![ack(command, result)];
        out.extend(extra);
        out.append(&mut self.texts);
        out
    }

    // --- setpoints ----------------------------------------------------------------------------

    fn setpoint(&mut self, now_s: f64, sp: Result<Setpoint, SetpointError>, vehicle: &mut Vehicle) {
        let sp = match sp {
            Ok(sp) => sp,
            Err(e) => {
                self.counters.rejected_setpoints += 1;
                if e.stops() && !self.px4() && self.mode.behaviour == Behaviour::Guided {
                    // ArduCopter: "input is not valid so stop" (mode_guided.init).
                    self.capture_hold(vehicle.state());
                    self.guided = GuidedTarget::None;
                    self.takeoff = None;
                }
                return;
            }
        };
        if self.px4() {
            self.sp_times.push_back(now_s);
            self.prune_sp_times(now_s);
            self.last_sp = Some((now_s, sp));
            if self.mode.behaviour == Behaviour::Offboard {
                self.counters.setpoints_applied += 1;
                self.guided = guided_from(sp, now_s);
            } else {
                self.counters.setpoints_not_applied += 1;
            }
            return;
        }
        if self.mode.behaviour != Behaviour::Guided {
            self.counters.setpoints_not_applied += 1;
            return;
        }
        self.counters.setpoints_applied += 1;
        self.takeoff = None;
        if let Setpoint::Velocity { yaw: YawCmd::Keep, .. } | Setpoint::Position { yaw: YawCmd::Keep, .. } = sp {
            if let GuidedTarget::Velocity { yaw: YawCmd::Rate(_), .. } = self.guided {
                self.hold_yaw = vehicle.state().yaw;
            }
        }
        self.guided = guided_from(sp, now_s);
    }

    // --- the public entry points ---------------------------------------------------------------

    /// One message from the link. Returns the replies (COMMAND_ACK first, then any requested
    /// message, then STATUSTEXTs).
    pub fn handle(&mut self, now_s: f64, header: &MavHeader, msg: &MavMessage, vehicle: &mut Vehicle) -> Vec<Outgoing> {
        self.ensure_init(now_s, vehicle);
        self.counters.messages_handled += 1;
        if header.system_id == self.p.system_id as u32 && header.component_id == self.p.component_id {
            // Our own frames echoed back (a loop in the routing): never act on them.
            self.counters.ignored_wrong_target += 1;
            return Vec::new();
        }
        if self.addressed_elsewhere(msg) {
            self.counters.ignored_wrong_target += 1;
            return Vec::new();
        }
        let out = match msg {
            MavMessage::HEARTBEAT(_) => Vec::new(),
            MavMessage::COMMAND_LONG(c) => {
                self.counters.commands += 1;
                let cmd = Cmd { command: c.command, p: [c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7] };
                let (r, extra) = self.command(now_s, &cmd, vehicle);
                self.finish_command(c.command as u16, r, extra)
            }
            MavMessage::COMMAND_INT(c) => {
                self.counters.commands += 1;
                let cmd = Cmd { command: c.command, p: [c.param1, c.param2, c.param3, c.param4, c.x as f32, c.y as f32, c.z] };
                let (r, extra) = self.command(now_s, &cmd, vehicle);
                self.finish_command(c.command as u16, r, extra)
            }
            MavMessage::SET_MODE(m) => {
                self.counters.commands += 1;
                let s = *vehicle.state();
                let r = if m.base_mode.bits() & F_CUSTOM == 0 {
                    MavResult::MAV_RESULT_DENIED
                } else {
                    self.request_mode(now_s, m.custom_mode, mode_by_custom(self.p.flavour, m.custom_mode), &s)
                };
                let command = if self.px4() { MavCmd::MAV_CMD_DO_SET_MODE as u16 } else { SET_MODE_MSG_ID };
                self.finish_command(command, r, Vec::new())
            }
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(m) => {
                let sp = local_ned_setpoint(m, vehicle.state(), self.p.max_setpoint_speed_mps);
                self.setpoint(now_s, sp, vehicle);
                Vec::new()
            }
            MavMessage::SET_POSITION_TARGET_GLOBAL_INT(m) => {
                let sp = global_int_setpoint(m, &self.home, vehicle.state(), self.p.max_setpoint_speed_mps);
                self.setpoint(now_s, sp, vehicle);
                Vec::new()
            }
            MavMessage::GIMBAL_MANAGER_SET_PITCHYAW(m) => {
                self.gimbal_pitch_yaw((m.pitch as f64).to_degrees(), m.flags.bits(), vehicle);
                Vec::new()
            }
            MavMessage::REQUEST_DATA_STREAM(d) => {
                self.request_data_stream(now_s, d);
                Vec::new()
            }
            MavMessage::TIMESYNC(t) if t.tc1 == 0 => {
                let now_ns = (self.time_boot_ms(now_s) as i64) * 1_000_000;
                vec![Outgoing::Message(MavMessage::TIMESYNC(apm::TIMESYNC_DATA { tc1: now_ns, ts1: t.ts1 }))]
            }
            MavMessage::TIMESYNC(_) => Vec::new(),
            _ => {
                self.counters.ignored_unknown += 1;
                Vec::new()
            }
        };
        self.apply(now_s, vehicle);
        let mut out = out;
        out.append(&mut self.texts);
        out
    }

    /// A COMMAND_LONG / COMMAND_INT whose command id the dialect lacks: UNSUPPORTED, as both
    /// firmwares answer unknown commands (nothing if addressed elsewhere).
    pub fn handle_unknown_command(&mut self, header: &MavHeader, c: &UnknownCommand) -> Vec<Outgoing> {
        self.counters.messages_handled += 1;
        let ours = |t: u8, me: u8| t == 0 || t == me;
        if header.system_id == self.p.system_id as u32 && header.component_id == self.p.component_id {
            self.counters.ignored_wrong_target += 1;
            return Vec::new();
        }
        if !ours(c.target_system, self.p.system_id) || !ours(c.target_component, self.p.component_id) {
            self.counters.ignored_wrong_target += 1;
            return Vec::new();
        }
        self.counters.commands += 1;
        self.finish_command(c.command, MavResult::MAV_RESULT_UNSUPPORTED, Vec::new())
    }

    fn addressed_elsewhere(&self, msg: &MavMessage) -> bool {
        if let Some(ts) = msg.target_system_id() {
            if ts != 0 && ts != self.p.system_id {
                return true;
            }
        }
        if let Some(tc) = msg.target_component_id() {
            let gimbal = matches!(msg, MavMessage::GIMBAL_MANAGER_SET_PITCHYAW(_)) && tc == MAV_COMP_ID_GIMBAL;
            if tc != 0 && tc != self.p.component_id && !gimbal {
                return true;
            }
        }
        false
    }

    /// Advance to `now_s`: timeouts, sequences, battery, and the telemetry that is due.
    pub fn tick(&mut self, now_s: f64, vehicle: &mut Vehicle) -> Vec<Outgoing> {
        self.ensure_init(now_s, vehicle);
        let s = *vehicle.state();
        let dt = self.last_tick_s.map_or(0.0, |t| (now_s - t).max(0.0));
        self.last_tick_s = Some(now_s);
        self.update_battery(dt, &s);
        self.update_attitude_rates(now_s, &s);
        self.timeouts(now_s, &s);
        self.sequences(now_s, &s);
        self.auto_disarm(now_s, &s);
        self.apply(now_s, vehicle);
        let mut out = Vec::new();
        for i in 0..self.streams.len() {
            let st = self.streams[i];
            let Some(iv) = st.interval_s else { continue };
            if now_s + 1e-9 >= st.next_due_s {
                out.push(Outgoing::Message(self.build(st.id, now_s, vehicle)));
                let next = st.next_due_s + iv;
                self.streams[i].next_due_s = if next <= now_s { now_s + iv } else { next };
            }
        }
        out.append(&mut self.texts);
        out
    }

    fn timeouts(&mut self, now_s: f64, s: &VehicleState) {
        match self.mode.behaviour {
            Behaviour::Guided => {
                if let GuidedTarget::Velocity { rx_s, .. } = self.guided {
                    if now_s - rx_s > self.p.guided_timeout_s {
                        self.guided = GuidedTarget::TimedOut;
                        self.hold_yaw = s.yaw;
                        self.counters.guided_timeouts += 1;
                        self.say(
                            now_s,
                            MavSeverity::MAV_SEVERITY_WARNING,
                            format!("SIM: guided velocity timeout ({:.1} s), stopping", self.p.guided_timeout_s),
                        );
                    }
                }
            }
            Behaviour::Offboard => {
                let last = self.last_sp.map(|(t, _)| t);
                if last.is_none_or(|t| now_s - t > self.p.offboard_timeout_s) {
                    self.counters.offboard_losses += 1;
                    self.say(now_s, MavSeverity::MAV_SEVERITY_WARNING, "SIM: offboard setpoints lost, holding");
                    let m = mode_named(Flavour::Px4, "AUTO.LOITER");
                    self.enter_mode(now_s, m, s);
                }
            }
            _ => {}
        }
    }

    fn sequences(&mut self, now_s: f64, s: &VehicleState) {
        if !self.armed {
            return;
        }
        if let Some(t) = self.takeoff {
            if s.pos[2] >= t.alt_m - CLIMB_DONE_TOLERANCE_M {
                self.takeoff = None;
                self.hold_pos = [t.xy[0], t.xy[1], t.alt_m];
                self.guided = GuidedTarget::None;
                self.say(now_s, MavSeverity::MAV_SEVERITY_INFO, format!("SIM: takeoff complete at {:.1} m", t.alt_m));
                if self.mode.behaviour == Behaviour::Takeoff {
                    let hold = (self.hold_pos, self.hold_yaw);
                    let m = mode_named(Flavour::Px4, "AUTO.LOITER");
                    self.enter_mode(now_s, m, s);
                    (self.hold_pos, self.hold_yaw) = hold;
                }
            }
        }
        if self.mode.behaviour == Behaviour::Rtl {
            let home_dist = (s.pos[0] * s.pos[0] + s.pos[1] * s.pos[1]).sqrt();
            match self.rtl_phase {
                RtlPhase::Climb if s.pos[2] >= self.rtl_alt_m - CLIMB_DONE_TOLERANCE_M * 2.0 => {
                    self.rtl_phase = RtlPhase::Return;
                }
                RtlPhase::Return if home_dist < RTL_ARRIVE_RADIUS_M && s.vel[0].hypot(s.vel[1]) < RTL_ARRIVE_SPEED_MPS => {
                    self.rtl_phase = RtlPhase::Loiter { since_s: now_s };
                }
                RtlPhase::Loiter { since_s } if now_s - since_s >= RTL_LOITER_S => {
                    self.rtl_phase = RtlPhase::Descend;
                    self.ground_since_s = None;
                    self.say(now_s, MavSeverity::MAV_SEVERITY_INFO, "SIM: RTL final descent");
                }
                _ => {}
            }
        }
    }

    fn auto_disarm(&mut self, now_s: f64, s: &VehicleState) {
        if !self.armed {
            return;
        }
        if !s.on_ground {
            self.flown_since_arm = true;
            self.ground_since_s = None;
            return;
        }
        if self.takeoff.is_some() {
            self.ground_since_s = None;
            return;
        }
        let since = *self.ground_since_s.get_or_insert(now_s);
        let landing = matches!(self.mode.behaviour, Behaviour::Land) || (self.mode.behaviour == Behaviour::Rtl && self.rtl_phase == RtlPhase::Descend);
        let limit = match (self.p.flavour, landing, self.flown_since_arm) {
            (Flavour::Ardupilot, true, _) => Some(ARDUCOPTER_LAND_DISARM_S),
            (Flavour::Px4, true, _) | (Flavour::Px4, _, true) => Some(PX4_LAND_DISARM_S),
            _ => (self.p.disarm_delay_s > 0.0).then_some(self.p.disarm_delay_s),
        };
        if let Some(limit) = limit {
            if now_s - since >= limit {
                let why = if landing || self.flown_since_arm { "landed" } else { "auto preflight disarm" };
                self.disarm(now_s, why);
            }
        }
    }

    /// Steer the vehicle for the current state.
    fn apply(&mut self, now_s: f64, vehicle: &mut Vehicle) {
        let s = *vehicle.state();
        if !self.armed {
            vehicle.set_target(Target::Idle);
            return;
        }
        let hold = Target::Hold { pos: self.hold_pos, yaw: self.hold_yaw };
        let t = if let Some(tk) = self.takeoff {
            let k = self.p_gain(vehicle);
            let vz = (TAKEOFF_ALT_GAIN_PS * (tk.alt_m - s.pos[2])).clamp(-vehicle.params().descent_max_mps, self.p.takeoff_speed_mps);
            Target::Velocity { vel: [k * (tk.xy[0] - s.pos[0]), k * (tk.xy[1] - s.pos[1]), vz], yaw_rate: None, yaw: self.hold_yaw }
        } else {
            match self.mode.behaviour {
                Behaviour::Hold | Behaviour::NotSimulated | Behaviour::Takeoff => hold,
                Behaviour::Guided | Behaviour::Offboard => {
                    if s.on_ground && self.mode.behaviour == Behaviour::Guided {
                        // ArduCopter GUIDED while landed: motors idle, whatever the target.
                        Target::Hold { pos: [s.pos[0], s.pos[1], 0.0], yaw: s.yaw }
                    } else {
                        self.guided_target(&s, vehicle)
                    }
                }
                Behaviour::Rtl => {
                    let speed = approach_speed(vehicle, &s, [0.0, 0.0]);
                    match self.rtl_phase {
                        RtlPhase::Climb => Target::Position { pos: [self.land_xy[0], self.land_xy[1], self.rtl_alt_m], yaw: self.hold_yaw, speed },
                        RtlPhase::Return | RtlPhase::Loiter { .. } => Target::Position { pos: [0.0, 0.0, self.rtl_alt_m], yaw: self.hold_yaw, speed },
                        RtlPhase::Descend => Target::Land { xy: [0.0, 0.0], yaw: self.hold_yaw },
                    }
                }
                Behaviour::Land => Target::Land { xy: self.land_xy, yaw: self.hold_yaw },
            }
        };
        let _ = now_s;
        vehicle.set_target(t);
    }

    fn p_gain(&self, vehicle: &Vehicle) -> f64 {
        vehicle.params().position_gain_ps
    }

    fn guided_target(&mut self, s: &VehicleState, vehicle: &Vehicle) -> Target {
        let yaw_of = |me: &mut Self, y: YawCmd| -> (Option<f64>, f64) {
            match y {
                YawCmd::Keep => (None, me.hold_yaw),
                YawCmd::Angle(a) => {
                    me.hold_yaw = a;
                    (None, a)
                }
                YawCmd::Rate(r) => {
                    me.hold_yaw = s.yaw;
                    (Some(r), s.yaw)
                }
            }
        };
        match self.guided {
            GuidedTarget::None => Target::Hold { pos: self.hold_pos, yaw: self.hold_yaw },
            GuidedTarget::TimedOut => Target::Velocity { vel: [0.0; 3], yaw_rate: None, yaw: self.hold_yaw },
            GuidedTarget::Velocity { vel, yaw, .. } => {
                let (yaw_rate, yaw) = yaw_of(self, yaw);
                Target::Velocity { vel, yaw_rate, yaw }
            }
            GuidedTarget::Position { pos, yaw } => {
                let (_, y) = yaw_of(self, yaw);
                let yaw = if let YawCmd::Rate(_) = yaw { s.yaw } else { y };
                Target::Position { pos, yaw, speed: approach_speed(vehicle, s, [pos[0], pos[1]]) }
            }
        }
    }

    fn update_battery(&mut self, dt: f64, s: &VehicleState) {
        self.current_a = match (self.armed, s.on_ground) {
            (false, _) => CURRENT_DISARMED_A,
            (true, true) => CURRENT_GROUND_IDLE_A,
            (true, false) => CURRENT_HOVER_A,
        };
        self.consumed_mah += self.current_a * dt / 3.6;
    }

    fn update_attitude_rates(&mut self, now_s: f64, s: &VehicleState) {
        if let Some((t, r, p)) = self.last_att {
            let dt = now_s - t;
            if dt > 1e-6 {
                self.att_rates = ((s.roll - r) / dt, (s.pitch - p) / dt);
            }
        }
        self.last_att = Some((now_s, s.roll, s.pitch));
    }

    // --- message builders -----------------------------------------------------------------------

    fn landed_state(&self, s: &VehicleState) -> MavLandedState {
        if self.takeoff.is_some() {
            MavLandedState::MAV_LANDED_STATE_TAKEOFF
        } else if s.on_ground {
            MavLandedState::MAV_LANDED_STATE_ON_GROUND
        } else if self.armed && (self.mode.behaviour == Behaviour::Land || (self.mode.behaviour == Behaviour::Rtl && self.rtl_phase == RtlPhase::Descend)) {
            MavLandedState::MAV_LANDED_STATE_LANDING
        } else {
            MavLandedState::MAV_LANDED_STATE_IN_AIR
        }
    }

    /// The HEARTBEAT as the firmware would send it now.
    pub fn heartbeat(&self, vehicle: &Vehicle) -> MavMessage {
        let mut base = F_CUSTOM | self.mode.base_flags;
        if self.armed {
            base |= F_ARMED;
        }
        let s = vehicle.state();
        let active = match self.p.flavour {
            Flavour::Ardupilot => !s.on_ground,
            Flavour::Px4 => self.armed,
        };
        MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
            custom_mode: self.mode.custom_mode,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: match self.p.flavour {
                Flavour::Ardupilot => MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
                Flavour::Px4 => MavAutopilot::MAV_AUTOPILOT_PX4,
            },
            base_mode: MavModeFlag::from_bits_retain(base),
            system_status: if active { MavState::MAV_STATE_ACTIVE } else { MavState::MAV_STATE_STANDBY },
            mavlink_version: 3,
        })
    }

    fn build(&mut self, id: StreamId, now_s: f64, vehicle: &Vehicle) -> MavMessage {
        let s = *vehicle.state();
        let t = self.time_boot_ms(now_s);
        let yaw_ned = yaw_enu_to_ned(s.yaw);
        match id {
            StreamId::Heartbeat => self.heartbeat(vehicle),
            StreamId::SysStatus => {
                let sensors = MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_GYRO
                    | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_ACCEL
                    | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_MAG
                    | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
                    | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_GPS
                    | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
                    | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
                    | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_YAW_POSITION
                    | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
                    | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
                    | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
                    | MavSysStatusSensor::MAV_SYS_STATUS_AHRS
                    | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_BATTERY
                    | MavSysStatusSensor::MAV_SYS_STATUS_PREARM_CHECK;
                let remaining = self.battery_remaining_pct();
                let volts = BATTERY_CELLS * (CELL_EMPTY_V + (CELL_FULL_V - CELL_EMPTY_V) * remaining / 100.0) - self.current_a * PACK_RESISTANCE_OHM;
                MavMessage::SYS_STATUS(apm::SYS_STATUS_DATA {
                    onboard_control_sensors_present: sensors,
                    onboard_control_sensors_enabled: sensors,
                    onboard_control_sensors_health: sensors,
                    load: 200,
                    voltage_battery: (volts * 1000.0).round().clamp(0.0, 65_534.0) as u16,
                    current_battery: (self.current_a * 100.0).round().clamp(0.0, 32_767.0) as i16,
                    battery_remaining: remaining.round() as i8,
                    ..Default::default()
                })
            }
            StreamId::ExtendedSysState => MavMessage::EXTENDED_SYS_STATE(apm::EXTENDED_SYS_STATE_DATA {
                vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
                landed_state: self.landed_state(&s),
            }),
            StreamId::LocalPositionNed => {
                let p = enu_to_ned(s.pos);
                let v = enu_to_ned(s.vel);
                MavMessage::LOCAL_POSITION_NED(apm::LOCAL_POSITION_NED_DATA {
                    time_boot_ms: t,
                    x: p[0] as f32,
                    y: p[1] as f32,
                    z: p[2] as f32,
                    vx: v[0] as f32,
                    vy: v[1] as f32,
                    vz: v[2] as f32,
                })
            }
            StreamId::GlobalPositionInt => {
                let (lat, lon, alt) = self.home.to_geodetic(s.pos);
                let v = enu_to_ned(s.vel);
                let cms = |x: f64| (x * 100.0).round().clamp(-32_767.0, 32_767.0) as i16;
                MavMessage::GLOBAL_POSITION_INT(apm::GLOBAL_POSITION_INT_DATA {
                    time_boot_ms: t,
                    lat: (lat * 1e7).round() as i32,
                    lon: (lon * 1e7).round() as i32,
                    alt: (alt * 1000.0).round() as i32,
                    relative_alt: (s.pos[2] * 1000.0).round() as i32,
                    vx: cms(v[0]),
                    vy: cms(v[1]),
                    vz: cms(v[2]),
                    hdg: heading_cdeg(yaw_ned),
                })
            }
            StreamId::Attitude => MavMessage::ATTITUDE(apm::ATTITUDE_DATA {
                time_boot_ms: t,
                roll: s.roll as f32,
                pitch: s.pitch as f32,
                yaw: yaw_ned as f32,
                rollspeed: self.att_rates.0 as f32,
                pitchspeed: self.att_rates.1 as f32,
                yawspeed: (-s.yaw_rate) as f32,
            }),
            StreamId::AttitudeQuaternion => {
                let q = quaternion_from_euler(s.roll, s.pitch, yaw_ned);
                MavMessage::ATTITUDE_QUATERNION(apm::ATTITUDE_QUATERNION_DATA {
                    time_boot_ms: t,
                    q1: q[0] as f32,
                    q2: q[1] as f32,
                    q3: q[2] as f32,
                    q4: q[3] as f32,
                    rollspeed: self.att_rates.0 as f32,
                    pitchspeed: self.att_rates.1 as f32,
                    yawspeed: (-s.yaw_rate) as f32,
                })
            }
            StreamId::MountOrientation => {
                MavMessage::MOUNT_ORIENTATION(apm::MOUNT_ORIENTATION_DATA { time_boot_ms: t, roll: 0.0, pitch: s.gimbal_pitch_deg as f32, yaw: 0.0 })
            }
        }
    }

    fn autopilot_version(&self) -> MavMessage {
        let caps = MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
            | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMPONENT_IMPLEMENTS_GIMBAL_MANAGER;
        MavMessage::AUTOPILOT_VERSION(apm::AUTOPILOT_VERSION_DATA {
            capabilities: caps,
            uid: self.p.system_id as u64,
            flight_sw_version: match self.p.flavour {
                Flavour::Ardupilot => ARDUCOPTER_VERSION,
                Flavour::Px4 => PX4_VERSION,
            },
            ..Default::default()
        })
    }

    fn home_position(&self) -> MavMessage {
        MavMessage::HOME_POSITION(apm::HOME_POSITION_DATA {
            latitude: (self.home.latitude_deg * 1e7).round() as i32,
            longitude: (self.home.longitude_deg * 1e7).round() as i32,
            altitude: (self.home.altitude_m * 1000.0).round() as i32,
            q: [1.0, 0.0, 0.0, 0.0],
            ..Default::default()
        })
    }
}

/// Horizontal speed for a position leg: the vehicle's limit, or less so that it can still stop at
/// the target with its acceleration limit (ArduCopter's position controller plans a trajectory
/// that never overshoots; the simple vehicle model would, at 10 m/s).
fn approach_speed(vehicle: &Vehicle, s: &VehicleState, target_xy: [f64; 2]) -> f64 {
    let p = vehicle.params();
    let d = (target_xy[0] - s.pos[0]).hypot(target_xy[1] - s.pos[1]);
    (APPROACH_MARGIN * (2.0 * p.accel_xy_mps2 * d).sqrt()).clamp(0.5, p.speed_xy_max_mps)
}

fn guided_from(sp: Setpoint, now_s: f64) -> GuidedTarget {
    match sp {
        Setpoint::Velocity { vel, yaw } => GuidedTarget::Velocity { vel, yaw, rx_s: now_s },
        Setpoint::Position { pos, yaw } => GuidedTarget::Position { pos, yaw },
    }
}

/// NED yaw → GLOBAL_POSITION_INT hdg, centidegrees 0…35999.
pub fn heading_cdeg(yaw_ned: f64) -> u16 {
    let deg = yaw_ned.to_degrees().rem_euclid(360.0);
    ((deg * 100.0).round() as u32 % 36_000) as u16
}

/// ZYX Euler (roll, pitch, yaw; NED/FRD) → quaternion [w, x, y, z].
pub fn quaternion_from_euler(roll: f64, pitch: f64, yaw: f64) -> [f64; 4] {
    let (sr, cr) = (roll / 2.0).sin_cos();
    let (sp, cp) = (pitch / 2.0).sin_cos();
    let (sy, cy) = (yaw / 2.0).sin_cos();
    [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::VehicleParams;
    use mavlink::dialects::ardupilotmega::PositionTargetTypemask;
    use std::f64::consts::PI;

    const GCS: MavHeader = MavHeader { system_id: 255, component_id: 190, sequence: 0 };
    const DT: f64 = 0.01;

    struct Sim {
        ap: Autopilot,
        v: Vehicle,
        t: f64,
        out: Vec<Outgoing>,
    }

    impl Sim {
        fn new(flavour: Flavour, pos: [f64; 3], yaw: f64) -> Sim {
            let p = AutopilotParams { flavour, ..Default::default() };
            let mut v = Vehicle::new(&VehicleParams::default(), pos, yaw);
            let mut ap = Autopilot::new(&p, &Home::default()).unwrap();
            ap.reset(0.0, &mut v);
            Sim { ap, v, t: 0.0, out: Vec::new() }
        }
        fn send(&mut self, m: MavMessage) -> Vec<Outgoing> {
            self.ap.handle(self.t, &GCS, &m, &mut self.v)
        }
        fn run(&mut self, seconds: f64) {
            for _ in 0..(seconds / DT).round() as usize {
                self.t += DT;
                self.v.step(DT);
                let o = self.ap.tick(self.t, &mut self.v);
                self.out.extend(o);
            }
        }
        /// Run while streaming `m` at `hz`.
        fn stream(&mut self, m: &MavMessage, hz: f64, seconds: f64) {
            let every = (1.0 / hz / DT).round().max(1.0) as usize;
            for i in 0..(seconds / DT).round() as usize {
                if i % every == 0 {
                    let o = self.send(m.clone());
                    self.out.extend(o);
                }
                self.run(DT);
            }
        }
        fn texts(&self) -> Vec<String> {
            self.out
                .iter()
                .filter_map(|o| match o {
                    Outgoing::Message(MavMessage::STATUSTEXT(t)) => t.text.to_str().ok().map(str::to_string),
                    _ => None,
                })
                .collect()
        }
        fn z(&self) -> f64 {
            self.v.state().pos[2]
        }
        fn guided_armed_flying(&mut self, alt: f32) {
            assert_eq!(acked(&self.send(set_mode_msg(4)), 11), MavResult::MAV_RESULT_ACCEPTED);
            assert_eq!(acked(&self.send(arm(true)), 400), MavResult::MAV_RESULT_ACCEPTED);
            assert_eq!(acked(&self.send(long(MavCmd::MAV_CMD_NAV_TAKEOFF, [0., 0., 0., 0., 0., 0., alt])), 22), MavResult::MAV_RESULT_ACCEPTED);
            self.run(12.0);
            assert!((self.z() - alt as f64).abs() < 0.2, "z {}", self.z());
        }
    }

    fn long(command: MavCmd, p: [f32; 7]) -> MavMessage {
        MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
            param1: p[0],
            param2: p[1],
            param3: p[2],
            param4: p[3],
            param5: p[4],
            param6: p[5],
            param7: p[6],
            command,
            target_system: 1,
            target_component: 1,
            confirmation: 0,
        })
    }

    fn arm(on: bool) -> MavMessage {
        long(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [if on { 1.0 } else { 0.0 }, 0., 0., 0., 0., 0., 0.])
    }

    fn set_mode_msg(custom_mode: u32) -> MavMessage {
        MavMessage::SET_MODE(apm::SET_MODE_DATA { custom_mode, target_system: 1, base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED })
    }

    fn do_set_mode(p1: f32, p2: f32, p3: f32) -> MavMessage {
        long(MavCmd::MAV_CMD_DO_SET_MODE, [p1, p2, p3, 0., 0., 0., 0.])
    }

    /// The result of the ack for `command` in `out` (panics if there is none).
    fn acked(out: &[Outgoing], command: u16) -> MavResult {
        out.iter()
            .find_map(|o| match o {
                Outgoing::CommandAck { command: c, result } if *c == command => Some(*result),
                _ => None,
            })
            .unwrap_or_else(|| panic!("no ack for {command} in {out:?}"))
    }

    fn vel_sp(frame: MavFrame, mask: u16, v: [f32; 3], yaw: f32, yaw_rate: f32) -> apm::SET_POSITION_TARGET_LOCAL_NED_DATA {
        apm::SET_POSITION_TARGET_LOCAL_NED_DATA {
            vx: v[0],
            vy: v[1],
            vz: v[2],
            yaw,
            yaw_rate,
            type_mask: PositionTargetTypemask::from_bits_retain(mask),
            target_system: 1,
            target_component: 1,
            coordinate_frame: frame,
            ..Default::default()
        }
    }

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        (0..3).all(|i| (a[i] - b[i]).abs() < 1e-5)
    }

    fn heartbeat_of(sim: &Sim) -> apm::HEARTBEAT_DATA {
        match sim.ap.heartbeat(&sim.v) {
            MavMessage::HEARTBEAT(h) => h,
            other => panic!("{other:?}"),
        }
    }

    // --- tables, params -------------------------------------------------------------------------

    #[test]
    fn mode_tables() {
        let expect = [
            ("STABILIZE", 0),
            ("ACRO", 1),
            ("ALT_HOLD", 2),
            ("AUTO", 3),
            ("GUIDED", 4),
            ("LOITER", 5),
            ("RTL", 6),
            ("CIRCLE", 7),
            ("LAND", 9),
            ("DRIFT", 11),
            ("SPORT", 13),
            ("FLIP", 14),
            ("AUTOTUNE", 15),
            ("POSHOLD", 16),
            ("BRAKE", 17),
            ("THROW", 18),
            ("AVOID_ADSB", 19),
            ("GUIDED_NOGPS", 20),
            ("SMART_RTL", 21),
            ("FLOWHOLD", 22),
            ("FOLLOW", 23),
            ("ZIGZAG", 24),
            ("SYSTEMID", 25),
            ("AUTOROTATE", 26),
            ("AUTO_RTL", 27),
            ("TURTLE", 28),
        ];
        assert_eq!(ARDUCOPTER_MODES.len(), expect.len());
        for (name, n) in expect {
            assert_eq!(mode_by_name(Flavour::Ardupilot, name).map(|m| m.custom_mode), Some(n), "{name}");
            assert_eq!(mode_by_custom(Flavour::Ardupilot, n).map(|m| m.name), Some(name));
        }
        assert!(mode_by_custom(Flavour::Ardupilot, 8).is_none());
        // every simulated mode carries the number and name of mavlink_wire's firmware tables
        for (sim, wire) in [(ARDUCOPTER_MODES, mavlink_wire::modes::ARDUCOPTER_MODES), (PX4_MODES, mavlink_wire::modes::PX4_MODES)] {
            for m in sim {
                assert!(wire.contains(&(m.custom_mode, m.name)), "{} {}", m.name, m.custom_mode);
            }
        }
        // PX4 encoding: main << 16 | sub << 24
        assert_eq!(mode_by_name(Flavour::Px4, "OFFBOARD").map(|m| m.custom_mode), Some(0x0006_0000));
        assert_eq!(mode_by_name(Flavour::Px4, "POSCTL").map(|m| m.custom_mode), Some(0x0003_0000));
        assert_eq!(mode_by_name(Flavour::Px4, "AUTO.TAKEOFF").map(|m| m.custom_mode), Some(0x0204_0000));
        assert_eq!(mode_by_name(Flavour::Px4, "AUTO.LOITER").map(|m| m.custom_mode), Some(0x0304_0000));
        assert_eq!(mode_by_name(Flavour::Px4, "AUTO.MISSION").map(|m| m.custom_mode), Some(0x0404_0000));
        assert_eq!(mode_by_name(Flavour::Px4, "AUTO.RTL").map(|m| m.custom_mode), Some(0x0504_0000));
        assert_eq!(mode_by_name(Flavour::Px4, "AUTO.LAND").map(|m| m.custom_mode), Some(0x0604_0000));
        // the names used internally exist
        for n in ["STABILIZE", "GUIDED", "LAND", "RTL"] {
            assert!(mode_by_name(Flavour::Ardupilot, n).is_some());
        }
        for n in ["AUTO.LOITER", "AUTO.TAKEOFF", "AUTO.LAND", "AUTO.RTL"] {
            assert!(mode_by_name(Flavour::Px4, n).is_some());
        }
    }

    #[test]
    fn params_validate_and_parse() {
        assert!(AutopilotParams::default().validate().is_ok());
        let bad = AutopilotParams { guided_timeout_s: f64::NAN, ..Default::default() };
        assert!(bad.validate().unwrap_err().contains("guided_timeout_s"));
        assert!(AutopilotParams { system_id: 0, ..Default::default() }.validate().is_err());
        assert!(AutopilotParams { rate_heartbeat_hz: 0.0, ..Default::default() }.validate().is_err());
        assert!(AutopilotParams { rate_attitude_hz: 0.0, ..Default::default() }.validate().is_ok());
        let p: AutopilotParams = serde_json::from_str(r#"{"flavour": "px4", "guided_timeout_s": 2.0}"#).unwrap();
        assert_eq!(p.flavour, Flavour::Px4);
        assert_eq!(p.guided_timeout_s, 2.0);
        assert!(serde_json::from_str::<AutopilotParams>(r#"{"guided_timout_s": 2.0}"#).is_err());
        assert!(serde_json::from_str::<AutopilotParams>(r#"{"flavour": "inav"}"#).is_err());
    }

    // --- frames -----------------------------------------------------------------------------------

    #[test]
    fn ned_enu_by_hand() {
        // 1 m north, 2 m east, 3 m up  ==  ENU (2, 1, 3)  ==  NED (1, 2, −3)
        assert_eq!(enu_to_ned([2.0, 1.0, 3.0]), [1.0, 2.0, -3.0]);
        assert_eq!(ned_to_enu([1.0, 2.0, -3.0]), [2.0, 1.0, 3.0]);
        // facing east: ENU yaw 0 == NED yaw +90°; facing north: ENU +90° == NED 0
        assert!((yaw_enu_to_ned(0.0) - FRAC_PI_2).abs() < 1e-12);
        assert!(yaw_enu_to_ned(FRAC_PI_2).abs() < 1e-12);
        // facing west: ENU π == NED −90° (270°)
        assert!((yaw_enu_to_ned(PI) + FRAC_PI_2).abs() < 1e-12);
        // facing south: ENU −90° == NED 180°
        assert!((yaw_enu_to_ned(-FRAC_PI_2).abs() - PI).abs() < 1e-12);
        for y in [-3.0, -1.0, 0.0, 0.5, 2.0, 3.1] {
            assert!((yaw_ned_to_enu(yaw_enu_to_ned(y)) - y).abs() < 1e-12);
        }
        assert_eq!(heading_cdeg(0.0), 0);
        assert_eq!(heading_cdeg(-FRAC_PI_2), 27_000);
        assert_eq!(heading_cdeg(-1e-9), 0);
        assert_eq!(heading_cdeg(PI), 18_000);
        // body forward while facing east (NED yaw 90°) is east
        let (n, e) = body_to_ne(1.0, 0.0, FRAC_PI_2);
        assert!(n.abs() < 1e-12 && (e - 1.0).abs() < 1e-12);
        // body right while facing east is south
        let (n, e) = body_to_ne(0.0, 1.0, FRAC_PI_2);
        assert!((n + 1.0).abs() < 1e-12 && e.abs() < 1e-12);
        let q = quaternion_from_euler(0.0, 0.0, FRAC_PI_2);
        assert!((q[0] - 0.5f64.sqrt()).abs() < 1e-9 && (q[3] - 0.5f64.sqrt()).abs() < 1e-9 && q[1].abs() < 1e-12);
    }

    #[test]
    fn setpoint_masks_and_frames() {
        let v = Vehicle::new(&VehicleParams::default(), [10.0, 20.0, 5.0], FRAC_PI_2); // facing north
        let s = *v.state();
        // MAVROS velocity: 0x5C7, LOCAL_NED, vx_ned = 1 (north) vy_ned = 2 (east) vz_ned = −0.5 (up), yaw rate 0.1 (CW)
        let m = vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0x5C7, [1.0, 2.0, -0.5], 0.0, 0.1);
        match local_ned_setpoint(&m, &s, 50.0).unwrap() {
            Setpoint::Velocity { vel, yaw: YawCmd::Rate(r) } => {
                assert!(close(vel, [2.0, 1.0, 0.5]), "{vel:?}");
                assert!((r + 0.1).abs() < 1e-7, "ENU rate is −NED rate: {r}");
            }
            other => panic!("{other:?}"),
        }
        // 0xDC7: yaw rate ignored too → keep heading
        let m = vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0xDC7, [1.0, 0.0, 0.0], 0.0, 0.1);
        assert!(matches!(local_ned_setpoint(&m, &s, 50.0), Ok(Setpoint::Velocity { yaw: YawCmd::Keep, .. })));
        // yaw used: NED yaw 0 (north) → ENU π/2
        let m = vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0x9C7, [0.0; 3], 0.0, 0.0);
        match local_ned_setpoint(&m, &s, 50.0).unwrap() {
            Setpoint::Velocity { yaw: YawCmd::Angle(a), .. } => assert!((a - FRAC_PI_2).abs() < 1e-9),
            other => panic!("{other:?}"),
        }
        // BODY_NED velocity: forward 1 while facing north → north → ENU (0, 1, 0); right 1 → east
        let m = vel_sp(MavFrame::MAV_FRAME_BODY_NED, 0xDC7, [1.0, 1.0, 0.0], 0.0, 0.0);
        match local_ned_setpoint(&m, &s, 50.0).unwrap() {
            Setpoint::Velocity { vel, .. } => assert!(close(vel, [1.0, 1.0, 0.0]), "{vel:?}"),
            other => panic!("{other:?}"),
        }
        // facing east (ENU yaw 0): body forward 1 → ENU (1, 0, 0); body right 1 → south (0, −1, 0)
        let east = *Vehicle::new(&VehicleParams::default(), [0.0, 0.0, 5.0], 0.0).state();
        let m = vel_sp(MavFrame::MAV_FRAME_BODY_NED, 0xDC7, [1.0, 0.0, 0.0], 0.0, 0.0);
        assert!(matches!(local_ned_setpoint(&m, &east, 50.0), Ok(Setpoint::Velocity { vel, .. }) if close(vel, [1.0, 0.0, 0.0])));
        let m = vel_sp(MavFrame::MAV_FRAME_BODY_OFFSET_NED, 0xDC7, [0.0, 1.0, 0.0], 0.0, 0.0);
        assert!(matches!(local_ned_setpoint(&m, &east, 50.0), Ok(Setpoint::Velocity { vel, .. }) if close(vel, [0.0, -1.0, 0.0])));
        // LOCAL_OFFSET_NED velocity is as LOCAL_NED
        let m = vel_sp(MavFrame::MAV_FRAME_LOCAL_OFFSET_NED, 0xDC7, [1.0, 0.0, 0.0], 0.0, 0.0);
        assert!(matches!(local_ned_setpoint(&m, &east, 50.0), Ok(Setpoint::Velocity { vel, .. }) if close(vel, [0.0, 1.0, 0.0])));
        // position only (0xDF8): LOCAL_NED absolute; NED (3, 4, −6) → ENU (4, 3, 6)
        let mut m = vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0xDF8, [0.0; 3], 0.0, 0.0);
        (m.x, m.y, m.z) = (3.0, 4.0, -6.0);
        assert!(matches!(local_ned_setpoint(&m, &s, 50.0), Ok(Setpoint::Position { pos, .. }) if close(pos, [4.0, 3.0, 6.0])));
        // LOCAL_OFFSET_NED position: relative to the vehicle at ENU (10, 20, 5)
        m.coordinate_frame = MavFrame::MAV_FRAME_LOCAL_OFFSET_NED;
        assert!(matches!(local_ned_setpoint(&m, &s, 50.0), Ok(Setpoint::Position { pos, .. }) if close(pos, [14.0, 23.0, 11.0])));
        // BODY_OFFSET_NED position, facing north: forward 3 → north 3, right 4 → east 4
        m.coordinate_frame = MavFrame::MAV_FRAME_BODY_OFFSET_NED;
        assert!(matches!(local_ned_setpoint(&m, &s, 50.0), Ok(Setpoint::Position { pos, .. }) if close(pos, [14.0, 23.0, 11.0])));
        // body-frame yaw is relative: facing north (NED 0), yaw +π/2 → east → ENU 0
        let mut m = vel_sp(MavFrame::MAV_FRAME_BODY_NED, 0x9C7, [0.0; 3], FRAC_PI_2 as f32, 0.0);
        assert!(matches!(local_ned_setpoint(&m, &s, 50.0), Ok(Setpoint::Velocity { yaw: YawCmd::Angle(a), .. }) if a.abs() < 1e-6));
        // unsupported frame, acceleration only, nothing at all
        m.coordinate_frame = MavFrame::MAV_FRAME_LOCAL_ENU;
        assert_eq!(local_ned_setpoint(&m, &s, 50.0), Err(SetpointError::UnsupportedFrame(4)));
        let m = vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0b1100_0011_1111, [0.0; 3], 0.0, 0.0);
        assert!(matches!(local_ned_setpoint(&m, &s, 50.0), Err(SetpointError::UnsupportedMask(_))));
        let m = vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0xFFF, [0.0; 3], 0.0, 0.0);
        assert!(matches!(local_ned_setpoint(&m, &s, 50.0), Err(SetpointError::UnsupportedMask(_))));
        // garbage
        for (v, e) in [
            ([f32::NAN, 0.0, 0.0], SetpointError::NotFinite),
            ([0.0, f32::INFINITY, 0.0], SetpointError::NotFinite),
            ([40.0, 40.0, 0.0], SetpointError::OutOfRange),
        ] {
            let m = vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0x5C7, v, 0.0, 0.0);
            assert_eq!(local_ned_setpoint(&m, &s, 50.0), Err(e));
        }
        let m = vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0x5C7, [0.0; 3], 0.0, f32::NAN);
        assert_eq!(local_ned_setpoint(&m, &s, 50.0), Err(SetpointError::NotFinite));
        let m = vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0x5C7, [0.0; 3], 0.0, 100.0);
        assert_eq!(local_ned_setpoint(&m, &s, 50.0), Err(SetpointError::OutOfRange));
        // NaN in an ignored field does not matter
        let m = vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0xDC7, [1.0, 0.0, 0.0], f32::NAN, f32::NAN);
        assert!(local_ned_setpoint(&m, &s, 50.0).is_ok());
    }

    #[test]
    fn global_setpoint() {
        let home = Home::default();
        let s = *Vehicle::new(&VehicleParams::default(), [0.0, 0.0, 5.0], 0.0).state();
        let (lat, lon, _) = home.to_geodetic([30.0, -40.0, 0.0]);
        let m = apm::SET_POSITION_TARGET_GLOBAL_INT_DATA {
            lat_int: (lat * 1e7).round() as i32,
            lon_int: (lon * 1e7).round() as i32,
            alt: 12.0,
            type_mask: PositionTargetTypemask::from_bits_retain(0xDF8),
            coordinate_frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            ..Default::default()
        };
        match global_int_setpoint(&m, &home, &s, 50.0).unwrap() {
            Setpoint::Position { pos, .. } => {
                assert!((pos[0] - 30.0).abs() < 0.02 && (pos[1] + 40.0).abs() < 0.02 && (pos[2] - 12.0).abs() < 1e-6, "{pos:?}");
            }
            other => panic!("{other:?}"),
        }
        let m = apm::SET_POSITION_TARGET_GLOBAL_INT_DATA { alt: home.altitude_m as f32 + 12.0, coordinate_frame: MavFrame::MAV_FRAME_GLOBAL_INT, ..m };
        assert!(matches!(global_int_setpoint(&m, &home, &s, 50.0), Ok(Setpoint::Position { pos, .. }) if (pos[2] - 12.0).abs() < 1e-3));
        let m = apm::SET_POSITION_TARGET_GLOBAL_INT_DATA { coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED, ..m };
        assert!(global_int_setpoint(&m, &home, &s, 50.0).is_err());
    }

    // --- modes, acks, arming ----------------------------------------------------------------------

    #[test]
    fn heartbeat_ardupilot() {
        let mut sim = Sim::new(Flavour::Ardupilot, [0.0; 3], 0.0);
        let h = heartbeat_of(&sim);
        assert_eq!(h.custom_mode, 0);
        assert_eq!(h.mavtype, MavType::MAV_TYPE_QUADROTOR);
        assert_eq!(h.autopilot, MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA);
        assert_eq!(h.base_mode.bits(), F_CUSTOM | F_STABILIZE | F_MANUAL);
        assert_eq!(h.system_status, MavState::MAV_STATE_STANDBY);
        sim.send(set_mode_msg(4));
        sim.send(arm(true));
        let h = heartbeat_of(&sim);
        assert_eq!(h.custom_mode, 4);
        assert_eq!(h.base_mode.bits(), F_CUSTOM | F_STABILIZE | F_MANUAL | F_GUIDED | F_ARMED);
        // the heartbeat goes out at 1 Hz
        sim.run(3.0);
        let n = sim.out.iter().filter(|o| matches!(o, Outgoing::Message(MavMessage::HEARTBEAT(_)))).count();
        assert!((3..=4).contains(&n), "{n}");
    }

    #[test]
    fn set_mode_acks_with_message_id_11() {
        let mut sim = Sim::new(Flavour::Ardupilot, [0.0; 3], 0.0);
        let out = sim.send(set_mode_msg(4));
        assert_eq!(out.first(), Some(&Outgoing::CommandAck { command: 11, result: MavResult::MAV_RESULT_ACCEPTED }));
        assert_eq!(sim.ap.mode_name(), "GUIDED");
        // DO_SET_MODE is acked as 176
        let out = sim.send(do_set_mode(1.0, 5.0, 0.0));
        assert_eq!(out.first(), Some(&Outgoing::CommandAck { command: 176, result: MavResult::MAV_RESULT_ACCEPTED }));
        assert_eq!(sim.ap.custom_mode(), 5);
        // no CUSTOM_MODE_ENABLED flag: DENIED
        let out = sim.send(MavMessage::SET_MODE(apm::SET_MODE_DATA { custom_mode: 4, target_system: 1, base_mode: MavModeFlag::empty() }));
        assert_eq!(acked(&out, 11), MavResult::MAV_RESULT_DENIED);
        assert_eq!(acked(&sim.send(do_set_mode(0.0, 4.0, 0.0)), 176), MavResult::MAV_RESULT_DENIED);
        // a mode we do not simulate, and a number that is no mode
        let out = sim.send(set_mode_msg(3));
        assert_eq!(acked(&out, 11), MavResult::MAV_RESULT_FAILED);
        assert_eq!(sim.ap.mode_name(), "LOITER");
        assert!(out.iter().any(|o| matches!(o, Outgoing::Message(MavMessage::STATUSTEXT(t)) if t.text.to_str() == Ok("Flight mode change failed"))));
        let out = sim.send(set_mode_msg(8));
        assert_eq!(acked(&out, 11), MavResult::MAV_RESULT_FAILED);
        assert!(out.iter().any(|o| matches!(o, Outgoing::Message(MavMessage::STATUSTEXT(t)) if t.text.to_str() == Ok("No such mode 8"))));
        assert_eq!(sim.ap.counters().nacked_commands, 4);
        assert_eq!(sim.ap.counters().commands, 6);
    }

    #[test]
    fn arming_rules() {
        let mut sim = Sim::new(Flavour::Ardupilot, [0.0; 3], 0.0);
        // RTL is not armable
        sim.send(set_mode_msg(6));
        let out = sim.send(arm(true));
        assert_eq!(acked(&out, 400), MavResult::MAV_RESULT_FAILED);
        assert!(!sim.ap.armed());
        assert!(out.iter().any(|o| matches!(o, Outgoing::Message(MavMessage::STATUSTEXT(t)) if t.text.to_str() == Ok("Arm: Mode not armable"))));
        // LOITER is
        sim.send(set_mode_msg(5));
        let out = sim.send(arm(true));
        assert_eq!(acked(&out, 400), MavResult::MAV_RESULT_ACCEPTED);
        assert!(out.iter().any(|o| matches!(o, Outgoing::Message(MavMessage::STATUSTEXT(t)) if t.text.to_str() == Ok("Arming motors"))));
        assert!(sim.ap.armed());
        // arming again is fine
        assert_eq!(acked(&sim.send(arm(true)), 400), MavResult::MAV_RESULT_ACCEPTED);
        // param1 neither 0 nor 1
        assert_eq!(acked(&sim.send(long(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [0.5, 0., 0., 0., 0., 0., 0.])), 400), MavResult::MAV_RESULT_UNSUPPORTED);
        // disarm on the ground
        assert_eq!(acked(&sim.send(arm(false)), 400), MavResult::MAV_RESULT_ACCEPTED);
        assert!(!sim.ap.armed());
        // in flight: refused unless forced
        let mut sim = Sim::new(Flavour::Ardupilot, [0.0, 0.0, 10.0], 0.0);
        assert!(sim.ap.armed());
        assert_eq!(sim.ap.mode_name(), "GUIDED");
        assert_eq!(acked(&sim.send(arm(false)), 400), MavResult::MAV_RESULT_FAILED);
        assert!(sim.ap.armed());
        let forced = long(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [0., FORCE_DISARM_MAGIC, 0., 0., 0., 0., 0.]);
        assert_eq!(acked(&sim.send(forced), 400), MavResult::MAV_RESULT_ACCEPTED);
        assert!(!sim.ap.armed());
        assert_eq!(sim.v.target(), Target::Idle);
        sim.run(3.0);
        assert!(sim.v.state().on_ground, "falls");
    }

    #[test]
    fn auto_disarm_without_takeoff() {
        let mut sim = Sim::new(Flavour::Ardupilot, [0.0; 3], 0.0);
        sim.send(set_mode_msg(4));
        sim.send(arm(true));
        sim.run(9.5);
        assert!(sim.ap.armed());
        sim.run(1.0);
        assert!(!sim.ap.armed());
        assert!(sim.texts().iter().any(|t| t == "Disarming motors"));
    }

    #[test]
    fn takeoff_rules_and_climb() {
        let mut sim = Sim::new(Flavour::Ardupilot, [3.0, 4.0, 0.0], 0.3);
        let takeoff = long(MavCmd::MAV_CMD_NAV_TAKEOFF, [0., 0., 0., 0., 0., 0., 5.0]);
        // not GUIDED
        sim.send(set_mode_msg(5));
        sim.send(arm(true));
        assert_eq!(acked(&sim.send(takeoff.clone()), 22), MavResult::MAV_RESULT_FAILED);
        // GUIDED but disarmed
        sim.send(arm(false));
        sim.send(set_mode_msg(4));
        assert_eq!(acked(&sim.send(takeoff.clone()), 22), MavResult::MAV_RESULT_FAILED);
        // bad altitudes
        sim.send(arm(true));
        for alt in [f32::NAN, -1.0, 0.0, 5000.0] {
            assert_eq!(acked(&sim.send(long(MavCmd::MAV_CMD_NAV_TAKEOFF, [0., 0., 0., 0., 0., 0., alt])), 22), MavResult::MAV_RESULT_FAILED);
        }
        assert_eq!(acked(&sim.send(takeoff.clone()), 22), MavResult::MAV_RESULT_ACCEPTED);
        sim.run(1.0);
        assert!(sim.z() > 0.3 && sim.v.state().vel[2] > 0.5, "climbing: {:?}", sim.v.state());
        // in the air: no second takeoff
        assert_eq!(acked(&sim.send(takeoff), 22), MavResult::MAV_RESULT_FAILED);
        sim.run(9.0);
        let s = *sim.v.state();
        assert!((s.pos[2] - 5.0).abs() < 0.15, "{s:?}");
        assert!((s.pos[0] - 3.0).abs() < 0.05 && (s.pos[1] - 4.0).abs() < 0.05);
        assert!((s.yaw - 0.3).abs() < 0.01);
        assert!(sim.texts().iter().any(|t| t.starts_with("SIM: takeoff complete")));
        // holds there, does not disarm
        sim.run(12.0);
        assert!(sim.ap.armed() && (sim.z() - 5.0).abs() < 0.15);
    }

    #[test]
    fn guided_velocity_and_timeout() {
        let mut sim = Sim::new(Flavour::Ardupilot, [0.0; 3], 0.0);
        sim.guided_armed_flying(5.0);
        let sp = MavMessage::SET_POSITION_TARGET_LOCAL_NED(vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0x5C7, [1.0, 0.0, 0.0], 0.0, 0.0));
        // 8 s: the I term takes a few seconds to learn the drag at 1 m/s (vehicle.rs)
        sim.stream(&sp, 20.0, 8.0);
        let s = *sim.v.state();
        assert!((s.vel[1] - 1.0).abs() < 0.05 && s.vel[0].abs() < 0.05, "north at 1 m/s: {s:?}");
        let y_at_stop = s.pos[1];
        // stop streaming: keeps going for guided_timeout_s, then stops
        sim.run(2.5);
        assert!(sim.v.state().vel[1] > 0.9);
        sim.run(1.0);
        assert!(sim.texts().iter().any(|t| t.contains("guided velocity timeout")));
        assert_eq!(sim.ap.counters().guided_timeouts, 1);
        sim.run(3.0);
        assert!(norm3(sim.v.state().vel) < 0.1, "{:?}", sim.v.state());
        // the I term learned the drag of 1 m/s and unlearns it over a few seconds
        sim.run(4.0);
        let s = *sim.v.state();
        assert!(norm3(s.vel) < 0.02, "{s:?}");
        let travelled = s.pos[1] - y_at_stop;
        assert!(travelled > 2.9 && travelled < 4.5, "{travelled}");
        assert!((s.pos[2] - 5.0).abs() < 0.2);
        assert!(sim.ap.counters().setpoints_applied >= 159);
    }

    #[test]
    fn setpoints_only_in_guided_and_garbage_counted() {
        let mut sim = Sim::new(Flavour::Ardupilot, [0.0, 0.0, 10.0], 0.0);
        sim.send(set_mode_msg(5)); // LOITER
        let sp = MavMessage::SET_POSITION_TARGET_LOCAL_NED(vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0x5C7, [2.0, 0.0, 0.0], 0.0, 0.0));
        sim.stream(&sp, 20.0, 2.0);
        assert!(norm3(sim.v.state().vel) < 0.01);
        assert_eq!(sim.ap.counters().setpoints_not_applied, 40);
        sim.send(set_mode_msg(4));
        for v in [[f32::NAN, 0.0, 0.0], [0.0, 0.0, f32::NEG_INFINITY], [60.0, 0.0, 0.0]] {
            sim.send(MavMessage::SET_POSITION_TARGET_LOCAL_NED(vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0x5C7, v, 0.0, 0.0)));
        }
        sim.run(1.0);
        assert_eq!(sim.ap.counters().rejected_setpoints, 3);
        assert!(norm3(sim.v.state().vel) < 0.01);
        // a bad frame in GUIDED stops: after a velocity, hold where it is
        sim.send(sp.clone());
        sim.run(1.0);
        assert!(sim.v.state().vel[1] > 0.5);
        sim.send(MavMessage::SET_POSITION_TARGET_LOCAL_NED(vel_sp(MavFrame::MAV_FRAME_GLOBAL, 0x5C7, [2.0, 0.0, 0.0], 0.0, 0.0)));
        assert!(matches!(sim.v.target(), Target::Hold { .. }));
        assert_eq!(sim.ap.counters().rejected_setpoints, 4);
    }

    #[test]
    fn setpoints_on_the_ground_do_not_take_off() {
        let mut sim = Sim::new(Flavour::Ardupilot, [0.0; 3], 0.0);
        sim.send(set_mode_msg(4));
        sim.send(arm(true));
        let up = MavMessage::SET_POSITION_TARGET_LOCAL_NED(vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0x5C7, [0.0, 0.0, -1.0], 0.0, 0.0));
        sim.stream(&up, 20.0, 2.0);
        assert_eq!(sim.z(), 0.0);
    }

    #[test]
    fn position_target_and_yaw() {
        let mut sim = Sim::new(Flavour::Ardupilot, [0.0, 0.0, 10.0], 0.0);
        let mut m = vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0x9F8, [0.0; 3], 0.0, 0.0); // position + yaw
        (m.x, m.y, m.z) = (5.0, -3.0, -12.0);
        sim.send(MavMessage::SET_POSITION_TARGET_LOCAL_NED(m));
        sim.run(20.0);
        let s = *sim.v.state();
        assert!(close([s.pos[0], s.pos[1], s.pos[2]].map(|x| (x * 10.0).round() / 10.0), [-3.0, 5.0, 12.0]), "{s:?}");
        assert!((s.yaw - FRAC_PI_2).abs() < 0.02, "faces north: {}", s.yaw);
        // position targets do not time out
        assert_eq!(sim.ap.counters().guided_timeouts, 0);
        // yaw rate: NED +0.2 rad/s (clockwise) = ENU −0.2
        let m = vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0x5C7, [0.0; 3], 0.0, 0.2);
        sim.stream(&MavMessage::SET_POSITION_TARGET_LOCAL_NED(m), 20.0, 2.0);
        assert!((sim.v.state().yaw_rate + 0.2).abs() < 0.01, "{}", sim.v.state().yaw_rate);
    }

    #[test]
    fn wrong_target_ignored() {
        let mut sim = Sim::new(Flavour::Ardupilot, [0.0; 3], 0.0);
        let MavMessage::COMMAND_LONG(mut c) = arm(true) else { unreachable!() };
        c.target_system = 2;
        assert!(sim.send(MavMessage::COMMAND_LONG(c.clone())).is_empty());
        c.target_system = 1;
        c.target_component = 191;
        assert!(sim.send(MavMessage::COMMAND_LONG(c.clone())).is_empty());
        let out =
            sim.send(MavMessage::SET_MODE(apm::SET_MODE_DATA { custom_mode: 4, target_system: 7, base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED }));
        assert!(out.is_empty());
        assert_eq!(sim.ap.counters().ignored_wrong_target, 3);
        assert!(!sim.ap.armed());
        assert_eq!(sim.ap.mode_name(), "STABILIZE");
        // broadcast ids are ours
        c.target_system = 0;
        c.target_component = 0;
        assert_eq!(acked(&sim.send(MavMessage::COMMAND_LONG(c)), 400), MavResult::MAV_RESULT_ACCEPTED);
        // our own frames echoed back
        let me = sim.ap.header();
        assert!(sim.ap.handle(0.0, &me, &arm(false), &mut sim.v).is_empty());
        assert!(sim.ap.armed());
        // messages we do not handle
        sim.send(MavMessage::PARAM_REQUEST_LIST(apm::PARAM_REQUEST_LIST_DATA { target_system: 1, target_component: 1 }));
        assert_eq!(sim.ap.counters().ignored_unknown, 1);
        // commands unknown to the dialect
        let out = sim.ap.handle_unknown_command(&GCS, &UnknownCommand { command: 60_000, target_system: 1, target_component: 1 });
        assert_eq!(out, vec![Outgoing::CommandAck { command: 60_000, result: MavResult::MAV_RESULT_UNSUPPORTED }]);
        assert!(sim.ap.handle_unknown_command(&GCS, &UnknownCommand { command: 60_000, target_system: 9, target_component: 1 }).is_empty());
    }

    #[test]
    fn unsupported_and_informational_commands() {
        let mut sim = Sim::new(Flavour::Ardupilot, [0.0; 3], 0.0);
        assert_eq!(acked(&sim.send(long(MavCmd::MAV_CMD_DO_CHANGE_SPEED, [0.; 7])), 178), MavResult::MAV_RESULT_UNSUPPORTED);
        // REQUEST_MESSAGE: ack then the message
        let out = sim.send(long(MavCmd::MAV_CMD_REQUEST_MESSAGE, [148.0, 0., 0., 0., 0., 0., 0.]));
        assert_eq!(out[0], ack(512, MavResult::MAV_RESULT_ACCEPTED));
        assert!(matches!(&out[1], Outgoing::Message(MavMessage::AUTOPILOT_VERSION(v)) if v.flight_sw_version >> 24 == 4));
        let out = sim.send(long(MavCmd::MAV_CMD_REQUEST_MESSAGE, [242.0, 0., 0., 0., 0., 0., 0.]));
        assert!(matches!(&out[1], Outgoing::Message(MavMessage::HOME_POSITION(h)) if h.latitude == 447_275_000));
        let out = sim.send(long(MavCmd::MAV_CMD_REQUEST_MESSAGE, [32.0, 0., 0., 0., 0., 0., 0.]));
        assert!(matches!(&out[1], Outgoing::Message(MavMessage::LOCAL_POSITION_NED(_))));
        assert_eq!(acked(&sim.send(long(MavCmd::MAV_CMD_REQUEST_MESSAGE, [9999.0, 0., 0., 0., 0., 0., 0.])), 512), MavResult::MAV_RESULT_FAILED);
        assert_eq!(acked(&sim.send(long(MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, [1.0, 0., 0., 0., 0., 0., 0.])), 520), MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(acked(&sim.send(long(MavCmd::MAV_CMD_GET_HOME_POSITION, [0.; 7])), 410), MavResult::MAV_RESULT_ACCEPTED);
        // COMMAND_INT: same commands
        let ci = MavMessage::COMMAND_INT(apm::COMMAND_INT_DATA {
            command: MavCmd::MAV_CMD_DO_SET_MODE,
            param1: 1.0,
            param2: 4.0,
            target_system: 1,
            target_component: 1,
            ..Default::default()
        });
        assert_eq!(acked(&sim.send(ci), 176), MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(sim.ap.mode_name(), "GUIDED");
        // TIMESYNC request answered
        let out = sim.send(MavMessage::TIMESYNC(apm::TIMESYNC_DATA { tc1: 0, ts1: 123 }));
        assert!(matches!(&out[..], [Outgoing::Message(MavMessage::TIMESYNC(t))] if t.ts1 == 123));
    }

    #[test]
    fn message_intervals() {
        let mut sim = Sim::new(Flavour::Ardupilot, [0.0; 3], 0.0);
        sim.run(2.0);
        let count = |sim: &Sim, id: u32| sim.out.iter().filter(|o| o.message_id() == id).count();
        let n = count(&sim, 32);
        assert!((19..=21).contains(&n), "LOCAL_POSITION_NED at 10 Hz: {n}");
        assert!((3..=5).contains(&count(&sim, 1)), "SYS_STATUS at 2 Hz");
        // 50 Hz, off, back to default
        assert_eq!(acked(&sim.send(long(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, [32.0, 20_000.0, 0., 0., 0., 0., 0.])), 511), MavResult::MAV_RESULT_ACCEPTED);
        sim.out.clear();
        sim.run(1.0);
        assert!((49..=51).contains(&count(&sim, 32)), "{}", count(&sim, 32));
        sim.send(long(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, [32.0, -1.0, 0., 0., 0., 0., 0.]));
        sim.out.clear();
        sim.run(1.0);
        assert_eq!(count(&sim, 32), 0);
        sim.send(long(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, [32.0, 0.0, 0., 0., 0., 0., 0.]));
        sim.out.clear();
        sim.run(1.0);
        assert!((9..=11).contains(&count(&sim, 32)));
        assert_eq!(acked(&sim.send(long(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, [77.0, 1000.0, 0., 0., 0., 0., 0.])), 511), MavResult::MAV_RESULT_DENIED);
        // REQUEST_DATA_STREAM: EXTRA1 at 4 Hz
        sim.send(MavMessage::REQUEST_DATA_STREAM(apm::REQUEST_DATA_STREAM_DATA {
            req_message_rate: 4,
            target_system: 1,
            target_component: 1,
            req_stream_id: MavDataStream::MAV_DATA_STREAM_EXTRA1,
            start_stop: 1,
        }));
        sim.out.clear();
        sim.run(2.0);
        assert!((7..=9).contains(&count(&sim, 30)), "{}", count(&sim, 30));
    }

    #[test]
    fn telemetry_contents() {
        let mut sim = Sim::new(Flavour::Ardupilot, [3.0, 4.0, 10.0], FRAC_PI_2); // facing north
        sim.send(MavMessage::SET_POSITION_TARGET_LOCAL_NED(vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0xDC7, [0.0, 1.0, 0.0], 0.0, 0.0))); // east 1 m/s
        sim.run(3.0);
        let s = *sim.v.state();
        let last = |sim: &Sim, id: u32| sim.out.iter().rev().find(|o| o.message_id() == id).cloned();
        let Some(Outgoing::Message(MavMessage::LOCAL_POSITION_NED(l))) = last(&sim, 32) else { panic!() };
        assert!((l.x as f64 - s.pos[1]).abs() < 0.05 && (l.y as f64 - s.pos[0]).abs() < 0.05 && (l.z as f64 + s.pos[2]).abs() < 0.01);
        // east in ENU is NED y; within 3 s (the GUIDED timeout) the velocity is near, not at, 1 m/s
        assert!((l.vy as f64 - s.vel[0]).abs() < 0.01 && l.vy > 0.85 && l.vx.abs() < 0.05, "{l:?}");
        let Some(Outgoing::Message(MavMessage::GLOBAL_POSITION_INT(g))) = last(&sim, 33) else { panic!() };
        assert!((g.relative_alt - 10_000).abs() < 20);
        assert!((g.alt - 300_000).abs() < 20, "alt mm AMSL: {}", g.alt);
        assert!((f64::from(g.vy) - 100.0 * s.vel[0]).abs() <= 2.0 && g.vy > 85 && g.vx.abs() <= 5 && g.vz.abs() <= 1, "{g:?}");
        assert!(g.hdg < 100 || g.hdg > 35_900, "north: {}", g.hdg);
        let home = Home::default();
        let p = home.to_enu(g.lat as f64 * 1e-7, g.lon as f64 * 1e-7, home.altitude_m);
        assert!((p[0] - s.pos[0]).abs() < 0.1 && (p[1] - s.pos[1]).abs() < 0.1);
        let Some(Outgoing::Message(MavMessage::ATTITUDE(a))) = last(&sim, 30) else { panic!() };
        assert!(a.yaw.abs() < 0.01, "NED yaw of north is 0: {}", a.yaw);
        let Some(Outgoing::Message(MavMessage::ATTITUDE_QUATERNION(q))) = last(&sim, 31) else { panic!() };
        assert!((q.q1 * q.q1 + q.q2 * q.q2 + q.q3 * q.q3 + q.q4 * q.q4 - 1.0).abs() < 1e-5);
        let Some(Outgoing::Message(MavMessage::SYS_STATUS(b))) = last(&sim, 1) else { panic!() };
        assert!(b.voltage_battery > 14_000 && b.voltage_battery < 16_900 && b.battery_remaining >= 99, "{b:?}");
        let Some(Outgoing::Message(MavMessage::EXTENDED_SYS_STATE(e))) = last(&sim, 245) else { panic!() };
        assert_eq!(e.landed_state, MavLandedState::MAV_LANDED_STATE_IN_AIR);
        // the battery drains while hovering
        let before = sim.ap.battery_remaining_pct();
        sim.run(60.0);
        let drained = before - sim.ap.battery_remaining_pct();
        assert!(drained > 4.0 && drained < 6.0, "15 A for a minute of 5 Ah: {drained}");
    }

    #[test]
    fn gimbal_commands() {
        let mut sim = Sim::new(Flavour::Ardupilot, [0.0, 0.0, 10.0], 0.0);
        let mc = |pitch: f32, mode: f32| long(MavCmd::MAV_CMD_DO_MOUNT_CONTROL, [pitch, 0., 30.0, 0., 0., 0., mode]);
        assert_eq!(acked(&sim.send(mc(-45.0, 2.0)), 205), MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(sim.v.gimbal_target_deg(), -45.0);
        assert_eq!(acked(&sim.send(mc(-120.0, 2.0)), 205), MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(sim.v.gimbal_target_deg(), -90.0);
        assert_eq!(acked(&sim.send(mc(-10.0, 4.0)), 205), MavResult::MAV_RESULT_UNSUPPORTED);
        assert_eq!(acked(&sim.send(mc(-10.0, 99.0)), 205), MavResult::MAV_RESULT_FAILED);
        assert_eq!(sim.v.gimbal_target_deg(), -90.0);
        assert_eq!(acked(&sim.send(mc(-10.0, 1.0)), 205), MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(sim.v.gimbal_target_deg(), 0.0);
        sim.send(MavMessage::GIMBAL_MANAGER_SET_PITCHYAW(apm::GIMBAL_MANAGER_SET_PITCHYAW_DATA {
            flags: apm::GimbalManagerFlags::empty(),
            pitch: -FRAC_PI_2 as f32 / 3.0,
            yaw: f32::NAN,
            target_system: 1,
            target_component: MAV_COMP_ID_GIMBAL,
            ..Default::default()
        }));
        assert!((sim.v.gimbal_target_deg() + 30.0).abs() < 1e-4);
        assert_eq!(
            acked(&sim.send(long(MavCmd::MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, [-60.0, 10.0, f32::NAN, f32::NAN, 0., 0., 0.])), 1000),
            MavResult::MAV_RESULT_ACCEPTED
        );
        assert_eq!(sim.v.gimbal_target_deg(), -60.0);
        sim.run(2.0);
        let Some(Outgoing::Message(MavMessage::MOUNT_ORIENTATION(m))) = sim.out.iter().rev().find(|o| o.message_id() == 265).cloned() else { panic!() };
        assert!((m.pitch + 60.0).abs() < 1e-3 && m.yaw == 0.0);
    }

    #[test]
    fn land_and_rtl() {
        let mut sim = Sim::new(Flavour::Ardupilot, [5.0, 5.0, 3.0], 0.0);
        assert_eq!(acked(&sim.send(long(MavCmd::MAV_CMD_NAV_LAND, [0.; 7])), 21), MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(sim.ap.mode_name(), "LAND");
        sim.run(8.0);
        assert!(sim.v.state().on_ground);
        sim.run(1.5);
        assert!(!sim.ap.armed(), "disarmed after touchdown");
        assert!(sim.texts().iter().any(|t| t == "Disarming motors"));
        // RTL from 30 m east at 8 m: climb to 15, fly home, loiter, land, disarm
        let mut sim = Sim::new(Flavour::Ardupilot, [30.0, 0.0, 8.0], 0.0);
        assert_eq!(acked(&sim.send(long(MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH, [0.; 7])), 20), MavResult::MAV_RESULT_ACCEPTED);
        sim.run(4.0);
        assert!(sim.z() > 10.0 && sim.v.state().pos[0] > 28.0, "climbs first: {:?}", sim.v.state().pos);
        sim.run(8.0);
        let p = sim.v.state().pos;
        assert!(p[0].abs() < 2.5 && (p[2] - 15.0).abs() < 0.3, "home at RTL_ALT: {p:?}");
        sim.run(44.0);
        assert!(sim.v.state().on_ground && !sim.ap.armed());
        assert!(sim.v.state().pos[0].abs() < 0.5);
    }

    // --- PX4 -------------------------------------------------------------------------------------

    fn px4_mode(name: &str) -> MavMessage {
        let m = mode_by_name(Flavour::Px4, name).unwrap();
        do_set_mode(1.0 + 4.0 + 8.0 + 16.0, ((m.custom_mode >> 16) & 0xFF) as f32, (m.custom_mode >> 24) as f32)
    }

    #[test]
    fn px4_heartbeat_ack_and_version() {
        let mut sim = Sim::new(Flavour::Px4, [0.0; 3], 0.0);
        assert_eq!(sim.ap.version_policy(), VersionPolicy::Auto);
        let h = heartbeat_of(&sim);
        assert_eq!(h.autopilot, MavAutopilot::MAV_AUTOPILOT_PX4);
        assert_eq!(h.custom_mode, 0x0304_0000);
        assert_eq!(h.base_mode.bits(), F_CUSTOM | F_AUTO | F_GUIDED | F_STABILIZE);
        assert_eq!(h.system_status, MavState::MAV_STATE_STANDBY);
        // SET_MODE is acked as DO_SET_MODE (176)
        let out = sim.send(set_mode_msg(px4_custom_mode(3, 0)));
        assert_eq!(out[0], ack(176, MavResult::MAV_RESULT_ACCEPTED));
        assert_eq!(sim.ap.mode_name(), "POSCTL");
        assert_eq!(acked(&sim.send(px4_mode("AUTO.MISSION")), 176), MavResult::MAV_RESULT_TEMPORARILY_REJECTED);
        assert_eq!(acked(&sim.send(px4_mode("AUTO.LOITER")), 176), MavResult::MAV_RESULT_ACCEPTED);
        let out = sim.send(arm(true));
        assert_eq!(acked(&out, 400), MavResult::MAV_RESULT_ACCEPTED);
        assert!(out.iter().any(|o| matches!(o, Outgoing::Message(MavMessage::STATUSTEXT(t)) if t.text.to_str() == Ok("Armed by external command"))));
        assert_eq!(heartbeat_of(&sim).system_status, MavState::MAV_STATE_ACTIVE);
        assert_eq!(Sim::new(Flavour::Ardupilot, [0.0; 3], 0.0).ap.version_policy(), VersionPolicy::V2);
    }

    #[test]
    fn px4_takeoff_is_amsl_and_ends_in_loiter() {
        let mut sim = Sim::new(Flavour::Px4, [0.0; 3], 0.0);
        let home_alt = Home::default().altitude_m as f32;
        let takeoff = long(MavCmd::MAV_CMD_NAV_TAKEOFF, [0., 0., 0., 0., f32::NAN, f32::NAN, home_alt + 4.0]);
        assert_eq!(acked(&sim.send(takeoff.clone()), 22), MavResult::MAV_RESULT_TEMPORARILY_REJECTED);
        sim.send(arm(true));
        assert_eq!(acked(&sim.send(takeoff), 22), MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(sim.ap.mode_name(), "AUTO.TAKEOFF");
        sim.run(10.0);
        assert!((sim.z() - 4.0).abs() < 0.15, "{}", sim.z());
        assert_eq!(sim.ap.mode_name(), "AUTO.LOITER");
    }

    #[test]
    fn px4_offboard_needs_a_stream_and_drops_out() {
        let mut sim = Sim::new(Flavour::Px4, [0.0, 0.0, 10.0], 0.0);
        assert!(sim.ap.armed());
        // no stream: refused
        assert_eq!(acked(&sim.send(px4_mode("OFFBOARD")), 176), MavResult::MAV_RESULT_TEMPORARILY_REJECTED);
        let sp = MavMessage::SET_POSITION_TARGET_LOCAL_NED(vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0x5C7, [0.0, 1.5, 0.0], 0.0, 0.0));
        // 2 Hz is not enough (> 2 Hz required)
        sim.stream(&sp, 2.0, 2.0);
        assert_eq!(acked(&sim.send(px4_mode("OFFBOARD")), 176), MavResult::MAV_RESULT_TEMPORARILY_REJECTED);
        assert!(norm3(sim.v.state().vel) < 0.01, "setpoints outside OFFBOARD do not steer");
        // 10 Hz is
        sim.stream(&sp, 10.0, 1.0);
        assert_eq!(acked(&sim.send(px4_mode("OFFBOARD")), 176), MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(sim.ap.custom_mode(), 0x0006_0000);
        sim.stream(&sp, 10.0, 8.0);
        assert!((sim.v.state().vel[0] - 1.5).abs() < 0.05, "east 1.5 m/s: {:?}", sim.v.state().vel);
        // stop: 1 s later AUTO.LOITER holds
        sim.run(0.8);
        assert_eq!(sim.ap.mode_name(), "OFFBOARD");
        sim.run(0.4);
        assert_eq!(sim.ap.mode_name(), "AUTO.LOITER");
        assert_eq!(sim.ap.counters().offboard_losses, 1);
        sim.run(8.0);
        assert!(norm3(sim.v.state().vel) < 0.05, "{:?}", sim.v.state().vel);
    }

    #[test]
    fn px4_offboard_takes_off_from_the_ground() {
        let mut sim = Sim::new(Flavour::Px4, [0.0; 3], 0.0);
        let up = MavMessage::SET_POSITION_TARGET_LOCAL_NED(vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0x5C7, [0.0, 0.0, -1.0], 0.0, 0.0));
        sim.stream(&up, 20.0, 1.0);
        assert_eq!(acked(&sim.send(px4_mode("OFFBOARD")), 176), MavResult::MAV_RESULT_ACCEPTED);
        sim.send(arm(true));
        sim.stream(&up, 20.0, 3.0);
        assert!(sim.z() > 1.5, "{}", sim.z());
        // disarm refused in flight: TEMPORARILY_REJECTED
        assert_eq!(acked(&sim.send(arm(false)), 400), MavResult::MAV_RESULT_TEMPORARILY_REJECTED);
    }
}
