//! The MAVROS `command` concern (`/mavros/cmd/{command,arming,takeoff,land}`) and the
//! `/mavros/set_mode` service, as a pure state machine: requests in, COMMAND_LONG out, raw
//! COMMAND_ACK numbers in, completions out. No sockets, no clock of its own.
//!
//! Followed: MAVROS 2.12.0 `mavros/src/plugins/command.cpp` (`send_command_long_and_wait`,
//! `handle_command_ack`, `set_target`, `arming_cb`, `takeoff_cb`, `land_cb`) and `set_mode_cb` in
//! `mavros/src/plugins/sys_status.cpp`.
//!
//! - Ack timeout: MAVROS parameter `command_ack_timeout`, default 5 s (`ACK_TIMEOUT_DEFAULT =
//!   5000ms`), see [`DEFAULT_COMMAND_ACK_TIMEOUT_S`].
//! - An ack is awaited when `(confirmation != 0 || ArduPilot || PX4) && !broadcast`; otherwise
//!   the request completes at once with success true, result ACCEPTED (0), as MAVROS does.
//! - A second request for a MAV_CMD that is still awaiting its ack is refused; MAVROS throws
//!   `std::logic_error("operation in progress")` ([`CommandError::InProgress`]).
//! - Acks are taken from the target system only (MAVROS's `SystemAndOk` filter: the sysid, not
//!   the component) and matched by command number to the pending transaction; the first ack
//!   completes it, `success = result == ACCEPTED`. Like MAVROS, an IN_PROGRESS (5) ack completes
//!   it too, with success false and result 5.
//! - Timeout: success false; MAVROS leaves the response's `result` at its default, 0, so the
//!   result is 0 here too and [`Completed::failure`] says why.
//! - Targets: broadcast → system 0, component 0, confirmation 0; else `tgt_system` and
//!   `tgt_component`, or MAV_COMP_ID_SYSTEM_CONTROL (250) with `use_comp_id_system_control`.
//!
//! Deviations from MAVROS:
//! - Not connected (no FCU heartbeat within the connection timeout): refused at once with
//!   [`CommandError::NotConnected`]; MAVROS would send and then wait out the timeout.
//! - `set_mode`: MAVROS sends the SET_MODE message and answers `mode_sent = true` without waiting.
//!   Here DESIGN §4 applies: SET_MODE's COMMAND_ACK from ArduPilot has command = 11, which the
//!   rust `mavlink` 0.21 dialect cannot decode (COMMAND_ACK.command is a `MavCmd`), so we send
//!   COMMAND_LONG MAV_CMD_DO_SET_MODE (176) and await its ack; an ack of 176 or of 11 completes a
//!   set_mode request (the caller feeds raw numbers to [`CommandTracker::on_command_ack`]).
//!   base_mode/custom_mode come from [`modes::parse_mode_request`] (the request's base_mode |
//!   CUSTOM_MODE_ENABLED | the FCU's SAFETY_ARMED and HIL bits, as `set_mode_cb`).
//!   DO_SET_MODE's params are floats, so custom_mode is spread per autopilot:
//!   - ArduPilot (`GCS_MAVLINK::handle_command_do_set_mode`: `(uint32_t)packet.param2`):
//!     p1 = base_mode, p2 = custom_mode (mode numbers are small, exact in f32).
//!   - PX4: its packed custom_mode (`main << 16 | sub << 24`, at most 16 significant bits)
//!     would fit an f32 exactly, but PX4's commander does not read DO_SET_MODE that way: PX4's
//!     own `MavlinkReceiver::handle_message_set_mode` turns SET_MODE into
//!     VEHICLE_CMD_DO_SET_MODE with p2 = main mode, p3 = sub mode. So we send p2 = main mode,
//!     p3 = sub mode — OFFBOARD (0x00060000) is p2 = 6.0, p3 = 0.0, *not* p2 = 393216.0.
//!   - Other autopilots: p2 = custom_mode, refused ([`CommandError::CustomModeNotExact`]) when
//!     it does not round-trip through f32.
//! - A MAV_CMD number the `mavlink` 0.21 dialect has no `MavCmd` for cannot be encoded:
//!   [`CommandError::UnknownCommand`].
//! - COMMAND_INT, set_home, trigger_control and the *_local variants are not covered (yet).

use std::fmt;

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{MavlinkVersion, Message};
use plume_interfaces::builtin_interfaces::Time;
use thiserror::Error;

use crate::modes::{self, Autopilot, ModeError};
use crate::system::SystemState;

/// MAVROS 2.12 `command_ack_timeout` default (`ACK_TIMEOUT_DEFAULT = 5000ms`).
pub const DEFAULT_COMMAND_ACK_TIMEOUT_S: f64 = 5.0;
/// MAV_COMP_ID_SYSTEM_CONTROL, the target component with `use_comp_id_system_control`.
pub const MAV_COMP_ID_SYSTEM_CONTROL: u8 = 250;
/// MAV_RESULT_ACCEPTED.
pub const MAV_RESULT_ACCEPTED: u8 = 0;
/// MAV_RESULT_DENIED.
pub const MAV_RESULT_DENIED: u8 = 2;
/// MAV_CMD_NAV_LAND.
pub const MAV_CMD_NAV_LAND: u16 = 21;
/// MAV_CMD_NAV_TAKEOFF.
pub const MAV_CMD_NAV_TAKEOFF: u16 = 22;
/// MAV_CMD_DO_SET_MODE.
pub const MAV_CMD_DO_SET_MODE: u16 = 176;
/// MAV_CMD_COMPONENT_ARM_DISARM.
pub const MAV_CMD_COMPONENT_ARM_DISARM: u16 = 400;
/// The message id of SET_MODE, which ArduPilot puts in COMMAND_ACK.command for it (DESIGN §4).
pub const SET_MODE_ACK_COMMAND: u16 = 11;
/// COMMAND_LONG's message id.
const MSG_ID_COMMAND_LONG: u32 = 76;
const NANOS_PER_S: f64 = 1e9;

/// Settings (MAVROS `cmd` plugin parameters and the UAS target).
#[derive(Debug, Clone, PartialEq)]
pub struct CommandConfig {
    /// MAVROS `command_ack_timeout`, seconds.
    pub timeout_s: f64,
    /// MAVROS `use_comp_id_system_control`: send to component 250 instead of `tgt_component`.
    pub use_comp_id_system_control: bool,
    /// The FCU's system id (MAVROS `target_system_id`).
    pub tgt_system: u8,
    /// The FCU's component id (MAVROS `target_component_id`).
    pub tgt_component: u8,
}

impl Default for CommandConfig {
    fn default() -> Self {
        CommandConfig { timeout_s: DEFAULT_COMMAND_ACK_TIMEOUT_S, use_comp_id_system_control: false, tgt_system: 1, tgt_component: 1 }
    }
}

/// What the tracker needs to know about the FCU when a request comes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FcuLink {
    /// A target heartbeat within the connection timeout.
    pub connected: bool,
    /// Autopilot family of the latest heartbeat.
    pub autopilot: Autopilot,
    /// HEARTBEAT.base_mode of the latest heartbeat (its SAFETY_ARMED/HIL bits go into set_mode).
    pub base_mode: u8,
}

impl FcuLink {
    /// From the `sys_status` state: `is_connected`, `autopilot`, `last_base_mode`.
    pub fn from_system(sys: &SystemState) -> Self {
        FcuLink { connected: sys.is_connected(), autopilot: sys.autopilot(), base_mode: sys.last_base_mode() }
    }
}

/// Why a request was not sent.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum CommandError {
    /// No FCU heartbeat within the connection timeout.
    #[error("FCU not connected: command {command} not sent")]
    NotConnected {
        /// The MAV_CMD.
        command: u16,
    },
    /// The same MAV_CMD is still awaiting its ack (MAVROS: "operation in progress").
    #[error("operation in progress: command {command} is still awaiting its COMMAND_ACK")]
    InProgress {
        /// The MAV_CMD.
        command: u16,
    },
    /// Not a MAV_CMD of the `mavlink` 0.21 ardupilotmega dialect.
    #[error("command {command} is not a MAV_CMD the mavlink dialect can encode")]
    UnknownCommand {
        /// The MAV_CMD number.
        command: u16,
    },
    /// The mode cannot be resolved.
    #[error(transparent)]
    Mode(#[from] ModeError),
    /// A custom_mode that DO_SET_MODE's float param2 cannot carry exactly.
    #[error("custom_mode {custom_mode} cannot be carried exactly in DO_SET_MODE's float param2")]
    CustomModeNotExact {
        /// The custom mode.
        custom_mode: u32,
    },
    /// A non-finite or non-positive ack timeout in the config.
    #[error("command ack timeout must be finite and > 0, got {0}")]
    BadTimeout(String),
}

/// Why a request completed unsuccessfully without an ack (None when an ack came).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Failure {
    /// No ack within the timeout (MAVROS: "CMD: Command %u -- ack timeout").
    Timeout,
    /// The FCU link was lost while waiting.
    Disconnected,
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Failure::Timeout => write!(f, "ack timeout"),
            Failure::Disconnected => write!(f, "FCU disconnected"),
        }
    }
}

/// A finished request: the mavros_msgs CommandLong/CommandBool/CommandTOL response.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Completed {
    /// The id [`Submitted::id`] gave.
    pub id: u64,
    /// The MAV_CMD that was sent.
    pub command: u16,
    /// Response `success`: an ack with result ACCEPTED (or no ack expected).
    pub success: bool,
    /// Response `result`: the ack's MAV_RESULT; 0 after a timeout or disconnect, as MAVROS.
    pub result: u8,
    /// Why it completed without an ack.
    pub failure: Option<Failure>,
}

/// A sent request.
#[derive(Debug, Clone, PartialEq)]
pub struct Submitted {
    /// Id to match its [`Completed`].
    pub id: u64,
    /// The COMMAND_LONG to send to the FCU.
    pub message: MavMessage,
    /// Already complete (no ack expected: broadcast, or confirmation 0 to a generic autopilot).
    pub completed: Option<Completed>,
}

#[derive(Debug, Clone, Copy)]
struct Pending {
    id: u64,
    command: u16,
    /// Also completed by an ack with command 11 (SET_MODE).
    set_mode: bool,
    sent_ns: i64,
}

/// The pending-command table.
#[derive(Debug)]
pub struct CommandTracker {
    config: CommandConfig,
    timeout_ns: i64,
    next_id: u64,
    pending: Vec<Pending>,
}

impl CommandTracker {
    /// A tracker; fails on a bad timeout.
    pub fn new(config: CommandConfig) -> Result<Self, CommandError> {
        if !(config.timeout_s.is_finite() && config.timeout_s > 0.0) {
            return Err(CommandError::BadTimeout(config.timeout_s.to_string()));
        }
        let timeout_ns = (config.timeout_s * NANOS_PER_S).round().min(i64::MAX as f64) as i64;
        Ok(CommandTracker { config, timeout_ns, next_id: 1, pending: Vec::new() })
    }

    /// The settings.
    pub fn config(&self) -> &CommandConfig {
        &self.config
    }

    /// How many requests await an ack.
    pub fn pending_count(&self) -> usize {
        self.pending.len()
    }

    /// `/mavros/cmd/arming`: COMPONENT_ARM_DISARM, confirmation 1, p1 = 1 (arm) or 0.
    pub fn arming(&mut self, fcu: FcuLink, value: bool, now: Time) -> Result<Submitted, CommandError> {
        let p1 = if value { 1.0 } else { 0.0 };
        self.send(fcu, false, MAV_CMD_COMPONENT_ARM_DISARM, 1, [p1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], false, now)
    }

    /// `/mavros/cmd/takeoff` (CommandTOL): NAV_TAKEOFF, p1 = min_pitch, p4 = yaw, p5..p7 =
    /// latitude, longitude, altitude.
    #[allow(clippy::too_many_arguments)]
    pub fn takeoff(
        &mut self,
        fcu: FcuLink,
        min_pitch: f32,
        yaw: f32,
        latitude: f32,
        longitude: f32,
        altitude: f32,
        now: Time,
    ) -> Result<Submitted, CommandError> {
        self.send(fcu, false, MAV_CMD_NAV_TAKEOFF, 1, [min_pitch, 0.0, 0.0, yaw, latitude, longitude, altitude], false, now)
    }

    /// `/mavros/cmd/land` (CommandTOL): NAV_LAND, p4 = yaw, p5..p7 = latitude, longitude,
    /// altitude (min_pitch unused, as in MAVROS).
    pub fn land(&mut self, fcu: FcuLink, yaw: f32, latitude: f32, longitude: f32, altitude: f32, now: Time) -> Result<Submitted, CommandError> {
        self.send(fcu, false, MAV_CMD_NAV_LAND, 1, [0.0, 0.0, 0.0, yaw, latitude, longitude, altitude], false, now)
    }

    /// `/mavros/cmd/command` (CommandLong).
    pub fn command_long(
        &mut self,
        fcu: FcuLink,
        broadcast: bool,
        command: u16,
        confirmation: u8,
        params: [f32; 7],
        now: Time,
    ) -> Result<Submitted, CommandError> {
        self.send(fcu, broadcast, command, confirmation, params, false, now)
    }

    /// `/mavros/set_mode` as DO_SET_MODE (see the module doc); completes on an ack of 176 or 11.
    pub fn set_mode(&mut self, fcu: FcuLink, base_mode: u8, custom_mode: &str, now: Time) -> Result<Submitted, CommandError> {
        if !fcu.connected {
            return Err(CommandError::NotConnected { command: MAV_CMD_DO_SET_MODE });
        }
        let fields = modes::parse_mode_request(fcu.autopilot, custom_mode, base_mode, fcu.base_mode)?;
        let params = do_set_mode_params(fcu.autopilot, fields)?;
        self.send(fcu, false, MAV_CMD_DO_SET_MODE, 0, params, true, now)
    }

    #[allow(clippy::too_many_arguments)]
    fn send(
        &mut self,
        fcu: FcuLink,
        broadcast: bool,
        command: u16,
        confirmation: u8,
        params: [f32; 7],
        set_mode: bool,
        now: Time,
    ) -> Result<Submitted, CommandError> {
        if !fcu.connected {
            return Err(CommandError::NotConnected { command });
        }
        let ack_required = (confirmation != 0 || matches!(fcu.autopilot, Autopilot::ArduPilot | Autopilot::Px4)) && !broadcast;
        if ack_required && self.pending.iter().any(|p| p.command == command) {
            return Err(CommandError::InProgress { command });
        }
        let (tgt_sys, tgt_comp, conf) = if broadcast {
            (0, 0, 0)
        } else if self.config.use_comp_id_system_control {
            (self.config.tgt_system, MAV_COMP_ID_SYSTEM_CONTROL, confirmation)
        } else {
            (self.config.tgt_system, self.config.tgt_component, confirmation)
        };
        let message = command_long_message(command, tgt_sys, tgt_comp, conf, params)?;
        let id = self.next_id;
        self.next_id = self.next_id.wrapping_add(1);
        let completed = if ack_required {
            self.pending.push(Pending { id, command, set_mode, sent_ns: now.as_nanos() });
            None
        } else {
            Some(Completed { id, command, success: true, result: MAV_RESULT_ACCEPTED, failure: None })
        };
        Ok(Submitted { id, message, completed })
    }

    /// A COMMAND_ACK, as raw numbers (so acks the dialect cannot decode, like 11, get here).
    /// Ignored (None) when from another system or when nothing awaits that command. An ack
    /// that comes at or after the deadline completes the request as a timeout, as MAVROS
    /// would have stopped waiting.
    pub fn on_command_ack(&mut self, command: u16, result: u8, from_sys: u8, _from_comp: u8, now: Time) -> Option<Completed> {
        if from_sys != self.config.tgt_system {
            return None;
        }
        let idx = self.pending.iter().position(|p| p.command == command || (p.set_mode && command == SET_MODE_ACK_COMMAND))?;
        let p = self.pending.remove(idx);
        if self.overdue(&p, now) {
            return Some(Self::failed(&p, Failure::Timeout));
        }
        Some(Completed { id: p.id, command: p.command, success: result == MAV_RESULT_ACCEPTED, result, failure: None })
    }

    /// Requests whose ack did not come within the timeout, each completed once.
    pub fn tick(&mut self, now: Time) -> Vec<Completed> {
        let mut done = Vec::new();
        let mut i = 0;
        while i < self.pending.len() {
            if self.overdue(&self.pending[i], now) {
                let p = self.pending.remove(i);
                done.push(Self::failed(&p, Failure::Timeout));
            } else {
                i += 1;
            }
        }
        done
    }

    /// The FCU link was lost: every pending request fails.
    pub fn on_disconnect(&mut self) -> Vec<Completed> {
        self.pending.drain(..).map(|p| Self::failed(&p, Failure::Disconnected)).collect()
    }

    fn overdue(&self, p: &Pending, now: Time) -> bool {
        now.as_nanos().saturating_sub(p.sent_ns) >= self.timeout_ns
    }

    fn failed(p: &Pending, failure: Failure) -> Completed {
        Completed { id: p.id, command: p.command, success: false, result: 0, failure: Some(failure) }
    }
}

/// DO_SET_MODE params for resolved SET_MODE fields (see the module doc).
pub fn do_set_mode_params(autopilot: Autopilot, fields: modes::SetModeFields) -> Result<[f32; 7], CommandError> {
    let base = f32::from(fields.base_mode);
    let cm = fields.custom_mode;
    let (p2, p3) = match autopilot {
        Autopilot::Px4 => (f32::from(((cm >> 16) & 0xff) as u8), f32::from(((cm >> 24) & 0xff) as u8)),
        _ => {
            let f = cm as f32;
            if f as u32 != cm {
                return Err(CommandError::CustomModeNotExact { custom_mode: cm });
            }
            (f, 0.0)
        }
    };
    Ok([base, p2, p3, 0.0, 0.0, 0.0, 0.0])
}

/// A COMMAND_LONG with a raw command number, built through the dialect's parser (the dialect
/// types the field as `MavCmd`; this rejects numbers it has no variant for).
pub fn command_long_message(command: u16, target_system: u8, target_component: u8, confirmation: u8, params: [f32; 7]) -> Result<MavMessage, CommandError> {
    let mut payload = Vec::with_capacity(33);
    for p in params {
        payload.extend_from_slice(&p.to_le_bytes());
    }
    payload.extend_from_slice(&command.to_le_bytes());
    payload.extend_from_slice(&[target_system, target_component, confirmation]);
    MavMessage::parse(MavlinkVersion::V2, MSG_ID_COMMAND_LONG, &payload).map_err(|_| CommandError::UnknownCommand { command })
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::{MavCmd, COMMAND_LONG_DATA};

    fn t(s: f64) -> Time {
        Time::from_nanos((s * 1e9).round() as i64)
    }

    fn tracker(timeout_s: f64) -> CommandTracker {
        let cfg = CommandConfig { timeout_s, ..CommandConfig::default() };
        match CommandTracker::new(cfg) {
            Ok(c) => c,
            Err(e) => panic!("{e}"),
        }
    }

    fn apm(armed: bool) -> FcuLink {
        FcuLink { connected: true, autopilot: Autopilot::ArduPilot, base_mode: if armed { 128 | 1 } else { 1 } }
    }

    fn px4() -> FcuLink {
        FcuLink { connected: true, autopilot: Autopilot::Px4, base_mode: 1 }
    }

    fn cl(s: &Submitted) -> COMMAND_LONG_DATA {
        match &s.message {
            MavMessage::COMMAND_LONG(d) => d.clone(),
            other => panic!("not COMMAND_LONG: {other:?}"),
        }
    }

    fn ok<T>(r: Result<T, CommandError>) -> T {
        match r {
            Ok(v) => v,
            Err(e) => panic!("{e}"),
        }
    }

    #[test]
    fn default_timeout_is_mavros_5s() {
        assert_eq!(CommandConfig::default().timeout_s, 5.0);
        assert!(CommandTracker::new(CommandConfig { timeout_s: f64::NAN, ..CommandConfig::default() }).is_err());
    }

    #[test]
    fn arm_builds_command_long() {
        let mut c = tracker(3.0);
        let s = ok(c.arming(apm(false), true, t(0.0)));
        let d = cl(&s);
        assert_eq!(d.command, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM);
        assert_eq!((d.target_system, d.target_component, d.confirmation), (1, 1, 1));
        assert_eq!([d.param1, d.param2, d.param7], [1.0, 0.0, 0.0]);
        assert!(s.completed.is_none());
        let s2 = ok(c.arming(apm(false), false, t(0.0)).or_else(|e| match e {
            CommandError::InProgress { .. } => {
                let _ = c.on_command_ack(400, 0, 1, 1, t(0.1));
                c.arming(apm(false), false, t(0.2))
            }
            e => Err(e),
        }));
        assert_eq!(cl(&s2).param1, 0.0);
    }

    #[test]
    fn system_control_and_broadcast_targets() {
        let mut c = ok(CommandTracker::new(CommandConfig { use_comp_id_system_control: true, ..CommandConfig::default() }));
        let s = ok(c.command_long(apm(false), false, 520, 1, [0.0; 7], t(0.0)));
        assert_eq!((cl(&s).target_system, cl(&s).target_component), (1, 250));
        let b = ok(c.command_long(apm(false), true, 511, 1, [1.0; 7], t(0.0)));
        let d = cl(&b);
        assert_eq!((d.target_system, d.target_component, d.confirmation), (0, 0, 0));
        assert_eq!(b.completed.map(|x| (x.success, x.result)), Some((true, 0)));
        assert_eq!(c.pending_count(), 1);
    }

    #[test]
    fn takeoff_and_land_params() {
        let mut c = tracker(3.0);
        let d = cl(&ok(c.takeoff(apm(true), 5.0, 90.0, 47.0, 8.0, 10.0, t(0.0))));
        assert_eq!(d.command, MavCmd::MAV_CMD_NAV_TAKEOFF);
        assert_eq!([d.param1, d.param2, d.param3, d.param4, d.param5, d.param6, d.param7], [5.0, 0.0, 0.0, 90.0, 47.0, 8.0, 10.0]);
        let d = cl(&ok(c.land(apm(true), 45.0, 1.0, 2.0, 3.0, t(0.0))));
        assert_eq!(d.command, MavCmd::MAV_CMD_NAV_LAND);
        assert_eq!([d.param1, d.param4, d.param5, d.param6, d.param7], [0.0, 45.0, 1.0, 2.0, 3.0]);
    }

    #[test]
    fn ack_accepted_and_denied() {
        let mut c = tracker(3.0);
        let s = ok(c.arming(apm(false), true, t(0.0)));
        let done = c.on_command_ack(400, 0, 1, 1, t(0.5));
        assert_eq!(done, Some(Completed { id: s.id, command: 400, success: true, result: 0, failure: None }));
        let s = ok(c.arming(apm(false), true, t(1.0)));
        let done = c.on_command_ack(400, MAV_RESULT_DENIED, 1, 1, t(1.5));
        assert_eq!(done.map(|d| (d.id, d.success, d.result)), Some((s.id, false, 2)));
        assert_eq!(c.pending_count(), 0);
        assert!(c.on_command_ack(400, 0, 1, 1, t(1.6)).is_none());
    }

    #[test]
    fn set_mode_guided_arducopter_ack_176_and_11() {
        for (armed, ack) in [(false, 176u16), (true, 11u16)] {
            let mut c = tracker(3.0);
            let s = ok(c.set_mode(apm(armed), 0, "GUIDED", t(0.0)));
            let d = cl(&s);
            assert_eq!(d.command, MavCmd::MAV_CMD_DO_SET_MODE);
            assert_eq!(d.param1, if armed { 129.0 } else { 1.0 });
            assert_eq!((d.param2, d.param3), (4.0, 0.0));
            assert_eq!(d.confirmation, 0);
            let done = c.on_command_ack(ack, 0, 1, 1, t(0.2));
            assert_eq!(done.map(|x| (x.id, x.command, x.success)), Some((s.id, 176, true)));
        }
    }

    #[test]
    fn ack_11_only_for_set_mode() {
        let mut c = tracker(3.0);
        let _ = ok(c.arming(apm(false), true, t(0.0)));
        assert!(c.on_command_ack(11, 0, 1, 1, t(0.1)).is_none());
        assert_eq!(c.pending_count(), 1);
    }

    #[test]
    fn set_mode_px4_offboard_main_sub() {
        let mut c = tracker(3.0);
        let d = cl(&ok(c.set_mode(px4(), 0, "OFFBOARD", t(0.0))));
        assert_eq!((d.param1, d.param2, d.param3), (1.0, 6.0, 0.0));
        let _ = c.on_command_ack(176, 0, 1, 1, t(0.1));
        let d = cl(&ok(c.set_mode(px4(), 0, "AUTO.LOITER", t(0.2))));
        assert_eq!((d.param2, d.param3), (4.0, 3.0));
        assert_eq!(0x0006_0000u32 as f32 as u32, 0x0006_0000, "exact, but PX4 reads p2 as main mode");
    }

    #[test]
    fn set_mode_errors() {
        let mut c = tracker(3.0);
        assert!(matches!(c.set_mode(apm(false), 0, "NOPE", t(0.0)), Err(CommandError::Mode(_))));
        let generic = FcuLink { connected: true, autopilot: Autopilot::Other(0), base_mode: 0 };
        assert!(matches!(c.set_mode(generic, 0, "GUIDED", t(0.0)), Err(CommandError::Mode(_))));
        let f = modes::SetModeFields { base_mode: 1, custom_mode: 16_777_217 };
        assert!(matches!(do_set_mode_params(Autopilot::Other(0), f), Err(CommandError::CustomModeNotExact { .. })));
        assert_eq!(c.pending_count(), 0);
    }

    #[test]
    fn timeout_completes_once() {
        let mut c = tracker(3.0);
        let s = ok(c.arming(apm(false), true, t(10.0)));
        assert!(c.tick(t(12.9)).is_empty());
        let done = c.tick(t(13.0));
        assert_eq!(done, vec![Completed { id: s.id, command: 400, success: false, result: 0, failure: Some(Failure::Timeout) }]);
        assert!(c.tick(t(20.0)).is_empty());
        assert!(c.on_command_ack(400, 0, 1, 1, t(20.1)).is_none());
    }

    #[test]
    fn late_ack_is_timeout() {
        let mut c = tracker(3.0);
        let _ = ok(c.arming(apm(false), true, t(0.0)));
        let done = c.on_command_ack(400, 0, 1, 1, t(3.5));
        assert_eq!(done.map(|d| (d.success, d.failure)), Some((false, Some(Failure::Timeout))));
    }

    #[test]
    fn not_connected_fails_fast() {
        let mut c = tracker(3.0);
        let down = FcuLink { connected: false, ..apm(false) };
        assert_eq!(c.arming(down, true, t(0.0)), Err(CommandError::NotConnected { command: 400 }));
        assert_eq!(c.set_mode(down, 0, "GUIDED", t(0.0)), Err(CommandError::NotConnected { command: 176 }));
        assert_eq!(c.pending_count(), 0);
    }

    #[test]
    fn duplicate_refused() {
        let mut c = tracker(3.0);
        let _ = ok(c.arming(apm(false), true, t(0.0)));
        assert_eq!(c.arming(apm(false), false, t(0.1)), Err(CommandError::InProgress { command: 400 }));
        let _ = ok(c.takeoff(apm(false), 0.0, 0.0, 0.0, 0.0, 5.0, t(0.1)));
        assert_eq!(c.pending_count(), 2);
    }

    #[test]
    fn other_system_ignored_and_disconnect() {
        let mut c = tracker(3.0);
        let s = ok(c.arming(apm(false), true, t(0.0)));
        assert!(c.on_command_ack(400, 0, 2, 1, t(0.1)).is_none());
        assert_eq!(c.pending_count(), 1);
        let done = c.on_disconnect();
        assert_eq!(done.len(), 1);
        assert_eq!((done[0].id, done[0].success, done[0].failure), (s.id, false, Some(Failure::Disconnected)));
        assert_eq!(c.pending_count(), 0);
    }

    #[test]
    fn unknown_command_rejected_and_generic_no_ack() {
        let mut c = tracker(3.0);
        assert_eq!(c.command_long(apm(false), false, 65_000, 0, [0.0; 7], t(0.0)), Err(CommandError::UnknownCommand { command: 65_000 }));
        let generic = FcuLink { connected: true, autopilot: Autopilot::Other(0), base_mode: 0 };
        let s = ok(c.command_long(generic, false, 400, 0, [1.0; 7], t(0.0)));
        assert_eq!(s.completed.map(|x| x.success), Some(true));
        assert_eq!(c.pending_count(), 0);
    }
}
