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
//!
//! # Files
//!
//! This file holds the constants and [`Autopilot`] itself (message handling, flight sequences,
//! telemetry); `params` the parameters, `modes` the mode tables, `ned` its own frame helpers,
//! `setpoint` the setpoint decoding, `output` what it sends and reports, `streams` the telemetry
//! schedule, `tests` the tests (scripted MAVLink conversations against a vehicle).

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

mod modes;
mod ned;
mod output;
mod params;
mod setpoint;
mod streams;

pub use modes::*;
pub use ned::*;
pub use output::*;
pub use params::*;
pub use setpoint::*;
use streams::*;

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
mod tests;
