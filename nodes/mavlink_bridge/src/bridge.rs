//! [`Bridge`]: the node's behaviour with no DDS and no sockets in it — what goes to the FCU, to
//! ROS and to service callers in answer to each FCU frame, setpoint, service request and timer
//! tick. The binary feeds it from the link and the ROS graph; tests feed it scripted streams.
//!
//! - **Routing** ([`Bridge::on_fcu_frame`]): COMMAND_ACK goes to the command tracker (decoded by
//!   hand: ArduPilot's SET_MODE ack has command id 11, which is not in MAV_CMD); every frame goes
//!   to `sys_status` (heartbeats of other ids are counted there, not taken); telemetry only from
//!   the target system.
//! - **GCS forwarding** ([`Action::ToGcs`], [`Action::ToFcuRaw`]): with a `gcs_url`, as MAVROS,
//!   every valid frame is relayed byte for byte both ways, signed or not, whatever its ids.
//! - **The request cache** ([`RequestCache`]): a service request id seen within [`DEDUP_KEEP_S`]
//!   is a resend (Cyclone clients resend until answered): it is answered from the cache once its
//!   answer exists and is never sent to the FCU twice.
//! - **Ack matching**: the tracker completes a pending command on its ack, timeout or a link
//!   loss; the cache routes the completion back to the request it came from.
//! - **The guided decision** ([`accepts_setpoints`]): from the heartbeat's numbers, not from
//!   mode strings.
//! - **Setpoints** ([`Bridge::on_setpoint`]): written to the FCU at once, then streamed by the
//!   watchdog's schedule from [`Bridge::tick`] (PX4's OFFBOARD needs a stream > 2 Hz).
use std::collections::{BTreeMap, HashMap};

use log::{debug, info, warn};
use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink_wire::frame::{parse_command_ack, parse_frame, RawFrame, MSG_COMMAND_ACK};
use mavlink_wire::modes::{arducopter, mode_flag, px4_main};
use plume_frames::Vec3;
use plume_interfaces::builtin_interfaces::Time;
use plume_interfaces::mavros_msgs::MountControl;

use crate::commands::{CommandError, CommandTracker, Completed, FcuLink, Submitted};
use crate::guard::{OutputKind, SetpointGuard};
use crate::modes::Autopilot;
use crate::mount::mount_message;
use crate::params::BridgeConfig;
use crate::system::{SystemOutput, SystemState};
use crate::telemetry::{Telemetry, TelemetryOutput};

/// A request id seen this recently is a resend, s (docs/architecture.md: Cyclone clients
/// resend until answered): answered from the cache, never sent to the FCU twice.
pub const DEDUP_KEEP_S: f64 = 60.0;
/// MAV_RESULT values for requests that never reach the FCU.
const MAV_RESULT_TEMPORARILY_REJECTED: u8 = 1;
const MAV_RESULT_UNSUPPORTED: u8 = 3;
const MAV_RESULT_FAILED: u8 = 4;

/// Which MAVROS service a request came in on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Service {
    SetMode,
    Arming,
    Takeoff,
    Land,
    Command,
}

/// A service request, by service.
#[derive(Debug, Clone, PartialEq)]
pub enum Request {
    SetMode { base_mode: u8, custom_mode: String },
    Arming { value: bool },
    Takeoff { min_pitch: f32, yaw: f32, latitude: f32, longitude: f32, altitude: f32 },
    Land { yaw: f32, latitude: f32, longitude: f32, altitude: f32 },
    Command { broadcast: bool, command: u16, confirmation: u8, params: [f32; 7] },
}

impl Request {
    pub fn service(&self) -> Service {
        match self {
            Request::SetMode { .. } => Service::SetMode,
            Request::Arming { .. } => Service::Arming,
            Request::Takeoff { .. } => Service::Takeoff,
            Request::Land { .. } => Service::Land,
            Request::Command { .. } => Service::Command,
        }
    }
}

/// A service answer: `success` and `result` (set_mode: `mode_sent` = success).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Reply {
    pub success: bool,
    pub result: u8,
}

/// What the bridge asks its wiring to do, in order.
#[derive(Debug, Clone, PartialEq)]
pub enum Action<Id> {
    /// Publish a `sys_status` output (`/mavros/state`, ...).
    System(SystemOutput),
    /// Publish a telemetry topic.
    Telemetry(TelemetryOutput),
    /// Send to the FCU.
    ToFcu(MavMessage),
    /// Relay a frame from the GCS to the FCU, as received.
    ToFcuRaw(Vec<u8>),
    /// Relay a frame from the FCU to the GCS, as received.
    ToGcs(Vec<u8>),
    /// Answer the service request `Id`.
    Respond(Service, Id, Reply),
}

/// Service requests in flight and recently answered. `Id` is the transport's request id.
#[derive(Debug)]
pub struct RequestCache<Id> {
    /// Tracker id → the request it serves.
    pending: HashMap<u64, (Service, Id)>,
    /// Request → when first seen (ns), and its answer once there is one.
    seen: BTreeMap<(Service, Id), (i64, Option<Reply>)>,
}

impl<Id> Default for RequestCache<Id> {
    fn default() -> Self {
        RequestCache { pending: HashMap::new(), seen: BTreeMap::new() }
    }
}

impl<Id: Ord + Copy> RequestCache<Id> {
    /// `Ok(())` if the request is new (and records it); else the cached answer to send again
    /// (`Err(Some)`), or nothing while it is still in flight (`Err(None)`).
    pub fn admit(&mut self, service: Service, id: Id, now_ns: i64) -> Result<(), Option<Reply>> {
        let keep_ns = (DEDUP_KEEP_S * 1e9) as i64;
        self.seen.retain(|_, (t, _)| now_ns - *t < keep_ns);
        match self.seen.get(&(service, id)) {
            Some((_, answer)) => Err(*answer),
            None => {
                self.seen.insert((service, id), (now_ns, None));
                Ok(())
            }
        }
    }

    /// Records the answer to a request.
    pub fn answer(&mut self, service: Service, id: Id, r: Reply) {
        if let Some(e) = self.seen.get_mut(&(service, id)) {
            e.1 = Some(r);
        }
    }

    /// A request now waits for the tracker's command `tracker_id`.
    pub fn wait(&mut self, tracker_id: u64, service: Service, id: Id) {
        self.pending.insert(tracker_id, (service, id));
    }

    /// The request a finished command served, its answer recorded.
    pub fn complete(&mut self, c: &Completed) -> Option<(Service, Id, Reply)> {
        let (service, id) = self.pending.remove(&c.id)?;
        let r = Reply { success: c.success, result: c.result };
        self.answer(service, id, r);
        Some((service, id, r))
    }

    pub fn in_flight(&self) -> usize {
        self.pending.len()
    }
}

/// Whether the vehicle's mode takes velocity setpoints: ArduCopter GUIDED or GUIDED_NOGPS,
/// PX4 OFFBOARD, both with CUSTOM_MODE_ENABLED; no other autopilot (no mode table, as MAVROS).
pub fn accepts_setpoints(autopilot: Autopilot, base_mode: u8, custom_mode: u32) -> bool {
    if base_mode & mode_flag::CUSTOM_MODE_ENABLED == 0 {
        return false;
    }
    match autopilot {
        Autopilot::ArduPilot => matches!(custom_mode, arducopter::GUIDED | arducopter::GUIDED_NOGPS),
        Autopilot::Px4 => (custom_mode >> 16) & 0xFF == u32::from(px4_main::OFFBOARD),
        Autopilot::Other(_) => false,
    }
}

/// The bridge's state between events.
pub struct Bridge<Id> {
    cfg: BridgeConfig,
    sys: SystemState,
    cmds: CommandTracker,
    guard: SetpointGuard,
    tel: Telemetry,
    requests: RequestCache<Id>,
    boot_ns: i64,
    was_connected: bool,
}

impl<Id: Ord + Copy> Bridge<Id> {
    /// A bridge from its checked configuration, booted at `now_ns` (for `time_boot_ms`).
    pub fn new(cfg: BridgeConfig, now_ns: i64) -> Result<Bridge<Id>, String> {
        Ok(Bridge {
            sys: SystemState::new(cfg.system.clone()).map_err(|e| format!("conn: {e}"))?,
            cmds: CommandTracker::new(cfg.commands.clone()).map_err(|e| format!("cmd: {e}"))?,
            guard: SetpointGuard::new(cfg.guard.clone(), cfg.setpoint_frame).map_err(|e| format!("safety: {e}"))?,
            tel: Telemetry::new(cfg.frames.clone()),
            requests: RequestCache::default(),
            boot_ns: now_ns,
            was_connected: false,
            cfg,
        })
    }

    pub fn config(&self) -> &BridgeConfig {
        &self.cfg
    }
    pub fn system(&self) -> &SystemState {
        &self.sys
    }
    pub fn guard_mut(&mut self) -> &mut SetpointGuard {
        &mut self.guard
    }
    pub fn telemetry(&self) -> &Telemetry {
        &self.tel
    }
    pub fn requests(&self) -> &RequestCache<Id> {
        &self.requests
    }

    /// `/mavros/state` before any heartbeat.
    pub fn initial_state(&mut self, now: Time) -> Action<Id> {
        Action::System(SystemOutput::State(self.sys.initial_state(now)))
    }

    /// True while the FCU's mode takes setpoints ([`accepts_setpoints`]).
    pub fn in_guided_or_offboard(&self) -> bool {
        accepts_setpoints(self.sys.autopilot(), self.sys.last_base_mode(), self.sys.last_custom_mode())
    }

    fn complete(&mut self, c: Completed, out: &mut Vec<Action<Id>>) {
        if let Some((service, id, r)) = self.requests.complete(&c) {
            match c.failure {
                Some(f) => warn!("{service:?}: command {} failed: {f}", c.command),
                None if !c.success => warn!("{service:?}: command {} refused by the FCU (MAV_RESULT {})", c.command, c.result),
                None => info!("{service:?}: command {} accepted", c.command),
            }
            out.push(Action::Respond(service, id, r));
        }
    }

    /// One frame from the FCU.
    pub fn on_fcu_frame(&mut self, f: &RawFrame, now: Time, out: &mut Vec<Action<Id>>) {
        if self.cfg.gcs.is_some() {
            out.push(Action::ToGcs(f.bytes.clone()));
        }
        let (sysid, compid) = (f.header.system_id as u8, f.header.component_id);
        if f.msg_id == MSG_COMMAND_ACK {
            if let Some((command, result)) = parse_command_ack(f) {
                if let Some(c) = self.cmds.on_command_ack(command, result, sysid, compid, now) {
                    self.complete(c, out);
                }
            }
            return;
        }
        let Ok(msg) = parse_frame(f) else { return };
        if let Some(o) = self.sys.handle(sysid, compid, &msg, now) {
            out.push(Action::System(o));
        }
        if sysid == self.cfg.system.tgt_system {
            let apm = self.sys.autopilot() == Autopilot::ArduPilot;
            out.extend(self.tel.handle(&msg, apm, now).into_iter().map(Action::Telemetry));
        }
    }

    /// One frame from the GCS: relayed to the FCU.
    pub fn on_gcs_frame(&mut self, f: &RawFrame, out: &mut Vec<Action<Id>>) {
        out.push(Action::ToFcuRaw(f.bytes.clone()));
    }

    /// A velocity setpoint (ENU or FLU as `mav_frame` says): written to the FCU now when the
    /// watchdog takes it and the mode accepts setpoints.
    pub fn on_setpoint(&mut self, now: Time, linear: Vec3, yaw_rate: f64, out: &mut Vec<Action<Id>>) {
        // A rejected setpoint is counted and reported by the guard, which streams zero instead.
        let _ = self.guard.on_setpoint(time_s(now), linear, yaw_rate);
        self.stream(now, out);
    }

    /// `/mavros/mount_control/command`.
    pub fn on_mount(&mut self, m: &MountControl, out: &mut Vec<Action<Id>>) {
        match mount_message(m, self.cfg.gimbal_manager, self.cfg.system.tgt_system, self.cfg.system.tgt_component) {
            Ok(msg) => out.push(Action::ToFcu(msg)),
            Err(e) => warn!("{e}"),
        }
    }

    /// A service request with its transport id.
    pub fn on_request(&mut self, id: Id, req: Request, now: Time, out: &mut Vec<Action<Id>>) {
        let service = req.service();
        match self.requests.admit(service, id, now.as_nanos()) {
            Ok(()) => {}
            Err(Some(r)) => {
                debug!("{service:?}: resent request answered again");
                out.push(Action::Respond(service, id, r));
                return;
            }
            Err(None) => return,
        }
        let link = FcuLink::from_system(&self.sys);
        let r = match req {
            Request::SetMode { base_mode, custom_mode } => {
                info!("set_mode: base_mode {base_mode} custom_mode '{custom_mode}'");
                self.cmds.set_mode(link, base_mode, &custom_mode, now)
            }
            Request::Arming { value } => {
                info!("cmd/arming: {value}");
                self.cmds.arming(link, value, now)
            }
            Request::Takeoff { min_pitch, yaw, latitude, longitude, altitude } => {
                info!("cmd/takeoff: altitude {altitude} m");
                self.cmds.takeoff(link, min_pitch, yaw, latitude, longitude, altitude, now)
            }
            Request::Land { yaw, latitude, longitude, altitude } => {
                info!("cmd/land");
                self.cmds.land(link, yaw, latitude, longitude, altitude, now)
            }
            Request::Command { broadcast, command, confirmation, params } => {
                info!("cmd/command: {command}");
                self.cmds.command_long(link, broadcast, command, confirmation, params, now)
            }
        };
        self.submit(service, id, r, out);
    }

    fn submit(&mut self, service: Service, id: Id, r: Result<Submitted, CommandError>, out: &mut Vec<Action<Id>>) {
        let reply = match r {
            Ok(s) => {
                out.push(Action::ToFcu(s.message));
                match s.completed {
                    Some(c) => Reply { success: c.success, result: c.result },
                    None => {
                        self.requests.wait(s.id, service, id);
                        return;
                    }
                }
            }
            Err(e) => {
                warn!("{service:?}: {e}");
                let result = match e {
                    CommandError::InProgress { .. } => MAV_RESULT_TEMPORARILY_REJECTED,
                    CommandError::UnknownCommand { .. } => MAV_RESULT_UNSUPPORTED,
                    _ => MAV_RESULT_FAILED,
                };
                Reply { success: false, result }
            }
        };
        self.requests.answer(service, id, reply);
        out.push(Action::Respond(service, id, reply));
    }

    fn stream(&mut self, now: Time, out: &mut Vec<Action<Id>>) {
        let guided = self.in_guided_or_offboard();
        if let Some(o) = self.guard.tick(time_s(now), guided) {
            let (sys, comp) = (self.cfg.system.tgt_system, self.cfg.system.tgt_component);
            let boot_ms = ((now.as_nanos() - self.boot_ns).max(0) / 1_000_000) as u32;
            if let Some(sp) = o.setpoint.to_mavlink(sys, comp, boot_ms) {
                out.push(Action::ToFcu(MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp)));
            }
            if o.kind == OutputKind::WatchdogZero {
                debug!("watchdog zero setpoint sent");
            }
        }
        for e in self.guard.events() {
            if e.kind.is_warning() {
                warn!("{e}");
            } else {
                info!("{e}");
            }
        }
    }

    /// When the setpoint stream next needs a [`Bridge::tick`], ns (sooner than the timer's
    /// period: a re-send is due 1.5 periods after a setpoint, the watchdog at its timeout).
    pub fn next_stream_deadline_ns(&self) -> Option<i64> {
        self.guard.next_deadline_s().map(|s| (s * 1e9).ceil() as i64)
    }

    /// The timer: the companion heartbeat, the link timeout, command timeouts, the setpoint
    /// stream and its watchdog.
    pub fn tick(&mut self, now: Time, out: &mut Vec<Action<Id>>) {
        let tick = self.sys.tick(now);
        if let Some(s) = tick.state {
            warn!("FCU heartbeat lost (no heartbeat for {} s): connected = false", self.cfg.system.conn_timeout_s);
            out.push(Action::System(SystemOutput::State(s)));
        }
        if let Some(hb) = tick.heartbeat {
            out.push(Action::ToFcu(hb));
        }
        let connected = self.sys.is_connected();
        if connected && !self.was_connected {
            info!("FCU connected: {:?}, mode {}", self.sys.autopilot(), self.sys.mode_name());
        }
        if self.was_connected && !connected {
            for c in self.cmds.on_disconnect() {
                self.complete(c, out);
            }
        }
        self.was_connected = connected;
        for c in self.cmds.tick(now) {
            self.complete(c, out);
        }
        self.stream(now, out);
    }
}

fn time_s(t: Time) -> f64 {
    t.as_nanos() as f64 * 1e-9
}

#[cfg(test)]
mod tests {
    use mavlink::dialects::ardupilotmega::{MavAutopilot, MavModeFlag, MavResult, MavState, MavType, GLOBAL_POSITION_INT_DATA, HEARTBEAT_DATA};
    use mavlink::{MavHeader, MavlinkVersion};
    use mavlink_wire::frame::{decode_datagram, encode_command_ack, encode_message};
    use mavlink_wire::modes::{px4_custom_mode, MAV_AUTOPILOT_ARDUPILOTMEGA, MAV_AUTOPILOT_PX4};

    use super::*;
    use crate::params::BridgeParams;

    const S: i64 = 1_000_000_000;
    const FCU: MavHeader = MavHeader { system_id: 1, component_id: 1, sequence: 0 };

    fn bridge(gcs: bool) -> Bridge<u32> {
        let p = BridgeParams { gcs_url: if gcs { "udp://127.0.0.1:0@".into() } else { String::new() }, ..BridgeParams::default() };
        Bridge::new(p.config().unwrap(), 0).unwrap()
    }

    fn frame(h: MavHeader, m: &MavMessage) -> RawFrame {
        decode_datagram(&encode_message(MavlinkVersion::V2, h, m, None).unwrap()).frames.remove(0)
    }

    fn ack(command: u16, result: MavResult) -> RawFrame {
        decode_datagram(&encode_command_ack(MavlinkVersion::V2, FCU, command, result, None).unwrap()).frames.remove(0)
    }

    fn heartbeat(custom_mode: u32) -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode: MavModeFlag::from_bits_retain(mode_flag::CUSTOM_MODE_ENABLED | mode_flag::SAFETY_ARMED),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        })
    }

    fn position() -> MavMessage {
        MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA { lat: 473_977_420, lon: 85_455_940, alt: 500_000, relative_alt: 5_000, ..Default::default() })
    }

    fn at(t_s: f64) -> Time {
        Time::from_nanos((t_s * S as f64) as i64)
    }

    fn to_fcu(out: &[Action<u32>]) -> Vec<&MavMessage> {
        out.iter().filter_map(|a| if let Action::ToFcu(m) = a { Some(m) } else { None }).collect()
    }

    fn responses(out: &[Action<u32>]) -> Vec<(Service, u32, Reply)> {
        out.iter().filter_map(|a| if let Action::Respond(s, id, r) = a { Some((*s, *id, *r)) } else { None }).collect()
    }

    /// A bridge that has heard the FCU in `custom_mode`.
    fn connected(custom_mode: u32) -> Bridge<u32> {
        let mut b = bridge(false);
        let mut out = Vec::new();
        b.on_fcu_frame(&frame(FCU, &heartbeat(custom_mode)), at(0.0), &mut out);
        b.tick(at(0.01), &mut out);
        assert!(b.system().is_connected());
        b
    }

    #[test]
    fn frames_are_routed_state_from_any_telemetry_only_from_the_target() {
        let mut b = bridge(false);
        let mut out = Vec::new();
        b.on_fcu_frame(&frame(FCU, &heartbeat(arducopter::GUIDED)), at(0.0), &mut out);
        assert!(matches!(&out[..], [Action::System(SystemOutput::State(s))] if s.connected && s.mode == "GUIDED"), "{out:?}");
        out.clear();
        b.on_fcu_frame(&frame(FCU, &position()), at(0.1), &mut out);
        assert!(out.iter().any(|a| matches!(a, Action::Telemetry(TelemetryOutput::Global(_)))), "{out:?}");
        out.clear();
        let other = MavHeader { system_id: 7, ..FCU };
        b.on_fcu_frame(&frame(other, &position()), at(0.2), &mut out);
        assert!(out.is_empty(), "telemetry of system 7 is not the target's: {out:?}");
    }

    #[test]
    fn a_request_goes_to_the_fcu_once_and_its_ack_answers_it_and_every_resend() {
        let mut b = connected(arducopter::LOITER);
        let mut out = Vec::new();
        let req = || Request::SetMode { base_mode: 0, custom_mode: "GUIDED".into() };
        b.on_request(42, req(), at(1.0), &mut out);
        assert_eq!(to_fcu(&out).len(), 1, "{out:?}");
        assert!(responses(&out).is_empty(), "answered before the ack: {out:?}");
        out.clear();
        // A resend while in flight: nothing to the FCU, no answer yet.
        b.on_request(42, req(), at(1.1), &mut out);
        assert!(out.is_empty(), "{out:?}");
        // The ack (ArduPilot answers DO_SET_MODE with 176) completes it.
        b.on_fcu_frame(&ack(176, MavResult::MAV_RESULT_ACCEPTED), at(1.2), &mut out);
        assert_eq!(responses(&out), vec![(Service::SetMode, 42, Reply { success: true, result: 0 })]);
        out.clear();
        // A resend after the answer: answered again from the cache, not sent again.
        b.on_request(42, req(), at(1.3), &mut out);
        assert_eq!(responses(&out), vec![(Service::SetMode, 42, Reply { success: true, result: 0 })]);
        assert!(to_fcu(&out).is_empty());
        assert_eq!(b.requests().in_flight(), 0);
        // The same id on another service is another request.
        out.clear();
        b.on_request(42, Request::Arming { value: true }, at(1.4), &mut out);
        assert_eq!(to_fcu(&out).len(), 1, "{out:?}");
    }

    #[test]
    fn a_request_that_cannot_be_sent_is_answered_at_once_and_one_in_flight_fails_on_link_loss() {
        let mut b = bridge(false);
        let mut out = Vec::new();
        b.on_request(1, Request::Arming { value: true }, at(0.0), &mut out);
        assert_eq!(responses(&out), vec![(Service::Arming, 1, Reply { success: false, result: MAV_RESULT_FAILED })]);
        assert!(to_fcu(&out).is_empty());

        let mut b = connected(arducopter::GUIDED);
        out.clear();
        b.on_request(2, Request::Arming { value: true }, at(0.5), &mut out);
        assert!(responses(&out).is_empty());
        out.clear();
        // No heartbeat for longer than conn.timeout (10 s): disconnected, the command fails.
        b.tick(at(10.5), &mut out);
        assert_eq!(responses(&out), vec![(Service::Arming, 2, Reply { success: false, result: 0 })], "{out:?}");
    }

    #[test]
    fn a_setpoint_is_written_at_once_and_the_watchdog_zeroes_only_in_guided() {
        let mut b = connected(arducopter::GUIDED);
        let mut out = Vec::new();
        b.on_setpoint(at(1.0), [1.0, 0.5, 0.0], 0.0, &mut out);
        let sent = to_fcu(&out);
        assert!(matches!(sent[..], [MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp)] if sp.vx == 0.5 && sp.vy == 1.0), "{out:?}");
        // The next deadline is the re-send, 1.5 periods (75 ms at 20 Hz) on.
        let due = b.next_stream_deadline_ns().unwrap();
        assert!((due - (1.075 * S as f64) as i64).abs() < 6_000_000, "{due}");
        out.clear();
        // Silence past the watchdog timeout (0.5 s): one zero setpoint, then nothing.
        for k in 0..40 {
            b.tick(at(1.05 + 0.025 * f64::from(k)), &mut out);
        }
        let zeros = to_fcu(&out).iter().filter(|m| matches!(m, MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp) if sp.vx == 0.0 && sp.vy == 0.0)).count();
        assert_eq!(zeros, 1, "{out:?}");
        assert!(b.next_stream_deadline_ns().is_none());

        let mut b = connected(arducopter::LOITER);
        out.clear();
        b.on_setpoint(at(1.0), [1.0, 0.5, 0.0], 0.0, &mut out);
        for k in 0..40 {
            b.tick(at(1.05 + 0.025 * f64::from(k)), &mut out);
        }
        let zeros = to_fcu(&out).iter().filter(|m| matches!(m, MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp) if sp.vx == 0.0)).count();
        assert_eq!(zeros, 0, "no zero outside GUIDED: {out:?}");
    }

    #[test]
    fn the_guided_decision_is_made_on_mode_numbers() {
        let ap = Autopilot::from_heartbeat(MAV_AUTOPILOT_ARDUPILOTMEGA);
        let px4 = Autopilot::from_heartbeat(MAV_AUTOPILOT_PX4);
        let custom = mode_flag::CUSTOM_MODE_ENABLED;
        assert!(accepts_setpoints(ap, custom, arducopter::GUIDED));
        assert!(accepts_setpoints(ap, custom, arducopter::GUIDED_NOGPS));
        assert!(!accepts_setpoints(ap, custom, arducopter::LOITER));
        assert!(!accepts_setpoints(ap, 0, arducopter::GUIDED), "custom_mode means nothing without CUSTOM_MODE_ENABLED");
        assert!(accepts_setpoints(px4, custom, px4_custom_mode(px4_main::OFFBOARD, 0)));
        assert!(!accepts_setpoints(px4, custom, px4_custom_mode(px4_main::POSCTL, 0)));
        assert!(!accepts_setpoints(px4, custom, arducopter::GUIDED), "4 is not a PX4 main mode in the high byte");
        assert!(!accepts_setpoints(Autopilot::Other(0), custom, arducopter::GUIDED));
    }

    #[test]
    fn with_a_gcs_every_frame_is_relayed_both_ways() {
        let mut b = bridge(true);
        let mut out = Vec::new();
        let hb = frame(FCU, &heartbeat(arducopter::GUIDED));
        b.on_fcu_frame(&hb, at(0.0), &mut out);
        assert_eq!(out.first(), Some(&Action::ToGcs(hb.bytes.clone())));
        out.clear();
        let from_gcs = frame(MavHeader { system_id: 255, component_id: 190, sequence: 3 }, &position());
        b.on_gcs_frame(&from_gcs, &mut out);
        assert_eq!(out, vec![Action::ToFcuRaw(from_gcs.bytes.clone())]);
        let mut plain = bridge(false);
        out.clear();
        plain.on_fcu_frame(&hb, at(0.0), &mut out);
        assert!(!out.iter().any(|a| matches!(a, Action::ToGcs(_))));
    }
}
