//! `mavlink_bridge`: the MAVROS stand-in node. Wires the library's concerns (system, commands,
//! setpoints, telemetry, mount) to the FCU link and to MAVROS's ROS 2 topics and services; see
//! the crate docs and docs/nodes.md for names, QoS and parameters.
//!
//! One loop, polling: FCU (and GCS) frames, topics, service requests, then the timers
//! (heartbeat, link timeout, ack timeouts, setpoint stream and watchdog, diagnostics). Nothing
//! blocks; the loop sleeps [`LOOP_SLEEP`] between turns.
use std::collections::{BTreeMap, HashMap};
use std::time::{Duration, Instant};

use anyhow::{anyhow, Context};
use log::{debug, info, warn};
use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink_bridge::commands::{CommandError, CommandTracker, Completed, FcuLink, Submitted};
use mavlink_bridge::link::Link;
use mavlink_bridge::mount::mount_message;
use mavlink_bridge::params::{BridgeConfig, BridgeParams};
use mavlink_bridge::system::{FcuLogLevel, SystemOutput, SystemState};
use mavlink_bridge::telemetry::{Telemetry, TelemetryOutput};
use mavlink_bridge::watchdog::{OutputKind, SetpointGuard};
use mavlink_wire::frame::{parse_command_ack, parse_frame, MSG_COMMAND_ACK};
use mavlink_wire::signing::Signer;
use plume_interfaces::diagnostic_msgs::DiagnosticStatus;
use plume_interfaces::geometry_msgs::{PoseStamped, QuaternionStamped, Twist, TwistStamped};
use plume_interfaces::mavros_msgs::{
    CommandBool, CommandBoolResponse, CommandLong, CommandLongResponse, CommandTOL, CommandTOLResponse, ExtendedState, MountControl, SetMode,
    SetModeResponse, State, StatusText,
};
use plume_interfaces::sensor_msgs::{BatteryState, Imu, NavSatFix};
use plume_interfaces::std_msgs::Float64;
use plume_interfaces::RosMessage;
use plume_runtime::{diagnostics, names, RosNode};
use ros2_client::service::Server;
use ros2_client::{Publisher, RmwRequestId};

/// Pause between loop turns: bounds the setpoint-in → MAVLink-out latency (plus the DDS
/// delivery) while keeping an idle bridge at a few per cent of a core.
const LOOP_SLEEP: Duration = Duration::from_millis(1);
/// A request id seen this recently is a resend (Cyclone clients resend until answered; see
/// docs/architecture.md): answered from the cache, never sent to the FCU twice.
const DEDUP_KEEP: Duration = Duration::from_secs(60);
/// MAV_RESULT values used for requests that never reach the FCU.
const MAV_RESULT_TEMPORARILY_REJECTED: u8 = 1;
const MAV_RESULT_UNSUPPORTED: u8 = 3;
const MAV_RESULT_FAILED: u8 = 4;
/// History depth of the best-effort telemetry writers (the readers keep SENSOR's 5). rustdds
/// trims a best-effort writer's queue to its depth on every write, before its event loop has sent
/// the older samples; with depth 5, a ~100 ms stall of that thread (these VMs have them) dropped
/// a few of the 50 Hz poses. The depth is the writer's alone: it does not enter QoS matching.
const TELEMETRY_WRITER_DEPTH: usize = 50;

/// `t` with the telemetry writers' deeper history.
fn telemetry(t: &names::Topic) -> names::Topic {
    names::Topic { name: t.name, qos: t.qos.clone().history(plume_runtime::qos::History::KeepLast { depth: TELEMETRY_WRITER_DEPTH }) }
}

fn publish<M: RosMessage>(p: &Publisher<M>, m: M, what: &str) {
    if let Err(e) = p.publish(m) {
        warn!("publish on {what}: {e:?}");
    }
}

/// Which service a request came in on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    SetMode,
    Arming,
    Takeoff,
    Land,
    Command,
}

/// A service answer: `success`, `result` (set_mode: `mode_sent` = success).
#[derive(Debug, Clone, Copy)]
struct Reply {
    success: bool,
    result: u8,
}

struct Servers {
    set_mode: Server<<SetMode as plume_interfaces::RosService>::Request, SetModeResponse>,
    arming: Server<<CommandBool as plume_interfaces::RosService>::Request, CommandBoolResponse>,
    takeoff: Server<<CommandTOL as plume_interfaces::RosService>::Request, CommandTOLResponse>,
    land: Server<<CommandTOL as plume_interfaces::RosService>::Request, CommandTOLResponse>,
    command: Server<<CommandLong as plume_interfaces::RosService>::Request, CommandLongResponse>,
}

impl Servers {
    fn respond(&self, kind: Kind, id: RmwRequestId, r: Reply) {
        let res = match kind {
            Kind::SetMode => self.set_mode.send_response(id, SetModeResponse { mode_sent: r.success }),
            Kind::Arming => self.arming.send_response(id, CommandBoolResponse { success: r.success, result: r.result }),
            Kind::Takeoff => self.takeoff.send_response(id, CommandTOLResponse { success: r.success, result: r.result }),
            Kind::Land => self.land.send_response(id, CommandTOLResponse { success: r.success, result: r.result }),
            Kind::Command => self.command.send_response(id, CommandLongResponse { success: r.success, result: r.result }),
        };
        if let Err(e) = res {
            warn!("{kind:?}: cannot send the service response: {e:?}");
        }
    }
}

/// Service requests in flight and recently answered.
#[derive(Default)]
struct Requests {
    /// Tracker id → (service, request).
    pending: HashMap<u64, (Kind, RmwRequestId)>,
    /// Request → when first seen, and its answer once there is one.
    seen: BTreeMap<(u8, RmwRequestId), (Instant, Option<Reply>)>,
}

impl Requests {
    /// True if the request is new (and records it); a resend of an answered one is answered again.
    fn admit(&mut self, servers: &Servers, kind: Kind, id: RmwRequestId) -> bool {
        let now = Instant::now();
        self.seen.retain(|_, (t, _)| now.duration_since(*t) < DEDUP_KEEP);
        match self.seen.get(&(kind as u8, id)) {
            Some((_, Some(r))) => {
                debug!("{kind:?}: resent request answered again");
                servers.respond(kind, id, *r);
                false
            }
            Some((_, None)) => false,
            None => {
                self.seen.insert((kind as u8, id), (now, None));
                true
            }
        }
    }

    fn answer(&mut self, servers: &Servers, kind: Kind, id: RmwRequestId, r: Reply) {
        if let Some(e) = self.seen.get_mut(&(kind as u8, id)) {
            e.1 = Some(r);
        }
        servers.respond(kind, id, r);
    }

    fn complete(&mut self, servers: &Servers, c: Completed) {
        if let Some((kind, id)) = self.pending.remove(&c.id) {
            match c.failure {
                Some(f) => warn!("{kind:?}: command {} failed: {f}", c.command),
                None if !c.success => warn!("{kind:?}: command {} refused by the FCU (MAV_RESULT {})", c.command, c.result),
                None => info!("{kind:?}: command {} accepted", c.command),
            }
            self.answer(servers, kind, id, Reply { success: c.success, result: c.result });
        }
    }
}

struct Bridge {
    cfg: BridgeConfig,
    fcu: Link,
    gcs: Option<Link>,
    sys: SystemState,
    cmds: CommandTracker,
    guard: SetpointGuard,
    tel: Telemetry,
    requests: Requests,
    start: Instant,
}

impl Bridge {
    fn fcu_link(&self) -> FcuLink {
        FcuLink::from_system(&self.sys)
    }

    fn send(&mut self, msg: &MavMessage) -> bool {
        self.fcu.send(self.cfg.system_id, self.cfg.component_id, msg)
    }

    /// A request the tracker turned into a COMMAND_LONG (or refused).
    fn submit(&mut self, servers: &Servers, kind: Kind, id: RmwRequestId, r: Result<Submitted, CommandError>) {
        match r {
            Ok(s) => {
                self.send(&s.message);
                match s.completed {
                    Some(c) => self.requests.answer(servers, kind, id, Reply { success: c.success, result: c.result }),
                    None => {
                        self.requests.pending.insert(s.id, (kind, id));
                    }
                }
            }
            Err(e) => {
                warn!("{kind:?}: {e}");
                let result = match e {
                    CommandError::InProgress { .. } => MAV_RESULT_TEMPORARILY_REJECTED,
                    CommandError::UnknownCommand { .. } => MAV_RESULT_UNSUPPORTED,
                    _ => MAV_RESULT_FAILED,
                };
                self.requests.answer(servers, kind, id, Reply { success: false, result });
            }
        }
    }

    fn in_guided_or_offboard(&self) -> bool {
        matches!(self.sys.mode_name(), "GUIDED" | "GUIDED_NOGPS" | "OFFBOARD")
    }

    fn time_boot_ms(&self) -> u32 {
        self.start.elapsed().as_millis() as u32
    }
}

struct Pubs {
    state: Publisher<State>,
    extended_state: Publisher<ExtendedState>,
    battery: Publisher<BatteryState>,
    statustext: Publisher<StatusText>,
    pose: Publisher<PoseStamped>,
    velocity: Publisher<TwistStamped>,
    global: Publisher<NavSatFix>,
    rel_alt: Publisher<Float64>,
    compass_hdg: Publisher<Float64>,
    imu: Publisher<Imu>,
    mount: Publisher<QuaternionStamped>,
}

impl Pubs {
    fn system(&self, o: SystemOutput) {
        match o {
            SystemOutput::State(s) => publish(&self.state, s, "/mavros/state"),
            SystemOutput::ExtendedState(s) => publish(&self.extended_state, s, "/mavros/extended_state"),
            SystemOutput::Battery(b) => publish(&self.battery, b, "/mavros/battery"),
            SystemOutput::StatusText(t) => {
                let line = &t.line;
                match t.level {
                    FcuLogLevel::Error => log::error!("{line}"),
                    FcuLogLevel::Warn => warn!("{line}"),
                    FcuLogLevel::Info => info!("{line}"),
                    FcuLogLevel::Debug => debug!("{line}"),
                }
                publish(&self.statustext, t.msg, "/mavros/statustext/recv");
            }
        }
    }

    fn telemetry(&self, o: TelemetryOutput) {
        match o {
            TelemetryOutput::Pose(m) => publish(&self.pose, m, "local_position/pose"),
            TelemetryOutput::VelocityLocal(m) => publish(&self.velocity, m, "local_position/velocity_local"),
            TelemetryOutput::Imu(m) => publish(&self.imu, m, "imu/data"),
            TelemetryOutput::Global(m) => publish(&self.global, m, "global_position/global"),
            TelemetryOutput::RelAlt(m) => publish(&self.rel_alt, m, "global_position/rel_alt"),
            TelemetryOutput::CompassHdg(m) => publish(&self.compass_hdg, m, "global_position/compass_hdg"),
            TelemetryOutput::MountOrientation(m) => publish(&self.mount, m, "mount_control/orientation"),
        }
    }
}

fn run(mut node: RosNode<BridgeParams>) -> anyhow::Result<()> {
    let p = node.params();
    let cfg = p.config().map_err(|(k, e)| anyhow!("parameter '{k}': {e}"))?;
    let mut fcu = Link::open("fcu", &cfg.fcu.endpoint, cfg.version).with_context(|| format!("fcu_url {}", p.fcu_url))?;
    if let Some((key, link_id)) = &cfg.signing {
        fcu.set_signer(Signer::new(key.clone(), *link_id));
    }
    let gcs = match &cfg.gcs {
        Some(g) => Some(Link::open("gcs", &g.endpoint, cfg.version).with_context(|| format!("gcs_url {}", p.gcs_url))?),
        None => None,
    };
    let pubs = Pubs {
        state: node.publisher(&names::MAVROS_STATE)?,
        extended_state: node.publisher(&names::MAVROS_EXTENDED_STATE)?,
        battery: node.publisher(&telemetry(&names::MAVROS_BATTERY))?,
        statustext: node.publisher(&names::MAVROS_STATUSTEXT_RECV)?,
        pose: node.publisher(&telemetry(&names::MAVROS_LOCAL_POSE))?,
        velocity: node.publisher(&telemetry(&names::MAVROS_LOCAL_VELOCITY))?,
        global: node.publisher(&telemetry(&names::MAVROS_GLOBAL))?,
        rel_alt: node.publisher(&telemetry(&names::MAVROS_REL_ALT))?,
        compass_hdg: node.publisher(&telemetry(&names::MAVROS_COMPASS_HDG))?,
        imu: node.publisher(&telemetry(&names::MAVROS_IMU))?,
        mount: node.publisher(&telemetry(&names::MAVROS_MOUNT_ORIENTATION))?,
    };
    let cmd_vel = node.subscription::<TwistStamped>(&names::MAVROS_SETPOINT_VELOCITY)?;
    let cmd_vel_unstamped = node.subscription::<Twist>(&names::MAVROS_SETPOINT_VELOCITY_UNSTAMPED)?;
    let mount_cmd = node.subscription::<MountControl>(&names::MAVROS_MOUNT_CONTROL)?;
    let servers = Servers {
        set_mode: node.server::<SetMode>(names::SRV_MAVROS_SET_MODE)?,
        arming: node.server::<CommandBool>(names::SRV_MAVROS_ARMING)?,
        takeoff: node.server::<CommandTOL>(names::SRV_MAVROS_TAKEOFF)?,
        land: node.server::<CommandTOL>(names::SRV_MAVROS_LAND)?,
        command: node.server::<CommandLong>(names::SRV_MAVROS_COMMAND)?,
    };
    let diag = node.diagnostics_publisher()?;
    let fqn = node.fully_qualified_name();
    let mut b = Bridge {
        sys: SystemState::new(cfg.system.clone()).map_err(|e| anyhow!("conn: {e}"))?,
        cmds: CommandTracker::new(cfg.commands.clone()).map_err(|e| anyhow!("cmd: {e}"))?,
        guard: SetpointGuard::new(cfg.guard.clone(), cfg.setpoint_frame).map_err(|e| anyhow!("safety: {e}"))?,
        tel: Telemetry::new(cfg.frames.clone()),
        requests: Requests::default(),
        start: Instant::now(),
        fcu,
        gcs,
        cfg,
    };
    info!(
        "FCU link {} (own ids {}/{}, target {}/{}, MAVLink {:?}{}){}",
        p.fcu_url,
        b.cfg.system_id,
        b.cfg.component_id,
        b.cfg.system.tgt_system,
        b.cfg.system.tgt_component,
        b.cfg.version,
        if b.fcu.signing() { ", signed" } else { "" },
        b.cfg.gcs.as_ref().map_or(String::new(), |_| format!(", forwarding to GCS {}", p.gcs_url))
    );
    if !b.cfg.fcu.is_loopback_only() {
        info!("the FCU link reaches beyond this machine ({}): for a real vehicle", p.fcu_url);
    }
    publish(&pubs.state, b.sys.initial_state(node.clock().now()), "/mavros/state");
    let period = Duration::from_secs_f64(b.cfg.diagnostics_period_s);
    let mut next_diag = Instant::now() + period;
    let mut was_connected = false;
    let mut setpoint_msgs_bad: u64 = 0;
    while !node.is_shutdown() {
        let now = node.clock().now();
        let now_ns = node.clock().now_nanos();
        let now_s = now_ns as f64 * 1e-9;
        let tgt = b.cfg.system.tgt_system;

        for f in b.fcu.recv() {
            if let Some(g) = b.gcs.as_mut() {
                g.send_raw(&f.bytes);
            }
            let (sysid, compid) = (f.header.system_id as u8, f.header.component_id);
            if f.msg_id == MSG_COMMAND_ACK {
                if let Some((command, result)) = parse_command_ack(&f) {
                    if let Some(c) = b.cmds.on_command_ack(command, result, sysid, compid, now) {
                        b.requests.complete(&servers, c);
                    }
                }
                continue;
            }
            let Ok(msg) = parse_frame(&f) else { continue };
            if let Some(o) = b.sys.handle(sysid, compid, &msg, now) {
                pubs.system(o);
            }
            if sysid == tgt {
                let apm = b.sys.autopilot() == mavlink_bridge::modes::Autopilot::ArduPilot;
                for o in b.tel.handle(&msg, apm, now) {
                    pubs.telemetry(o);
                }
            }
        }
        if let Some(g) = b.gcs.as_mut() {
            let frames = g.recv();
            for f in frames {
                b.fcu.send_raw(&f.bytes);
            }
        }

        loop {
            match cmd_vel.take() {
                Ok(Some((m, _))) => {
                    let _ = b.guard.on_setpoint(now_s, m.twist.linear.into(), m.twist.angular.z);
                }
                Ok(None) => break,
                Err(e) => {
                    setpoint_msgs_bad += 1;
                    warn!("/mavros/setpoint_velocity/cmd_vel: undecodable message dropped: {e:?}");
                }
            }
        }
        loop {
            match cmd_vel_unstamped.take() {
                Ok(Some((m, _))) => {
                    let _ = b.guard.on_setpoint(now_s, m.linear.into(), m.angular.z);
                }
                Ok(None) => break,
                Err(e) => {
                    setpoint_msgs_bad += 1;
                    warn!("/mavros/setpoint_velocity/cmd_vel_unstamped: undecodable message dropped: {e:?}");
                }
            }
        }
        while let Ok(Some((m, _))) = mount_cmd.take() {
            match mount_message(&m, b.cfg.gimbal_manager, tgt, b.cfg.system.tgt_component) {
                Ok(msg) => {
                    b.send(&msg);
                }
                Err(e) => warn!("{e}"),
            }
        }

        while let Ok(Some((id, req))) = servers.set_mode.receive_request() {
            if b.requests.admit(&servers, Kind::SetMode, id) {
                info!("set_mode: base_mode {} custom_mode '{}'", req.base_mode, req.custom_mode);
                let link = b.fcu_link();
                let r = b.cmds.set_mode(link, req.base_mode, &req.custom_mode, now);
                b.submit(&servers, Kind::SetMode, id, r);
            }
        }
        while let Ok(Some((id, req))) = servers.arming.receive_request() {
            if b.requests.admit(&servers, Kind::Arming, id) {
                info!("cmd/arming: {}", req.value);
                let link = b.fcu_link();
                let r = b.cmds.arming(link, req.value, now);
                b.submit(&servers, Kind::Arming, id, r);
            }
        }
        while let Ok(Some((id, req))) = servers.takeoff.receive_request() {
            if b.requests.admit(&servers, Kind::Takeoff, id) {
                info!("cmd/takeoff: altitude {} m", req.altitude);
                let link = b.fcu_link();
                let r = b.cmds.takeoff(link, req.min_pitch, req.yaw, req.latitude, req.longitude, req.altitude, now);
                b.submit(&servers, Kind::Takeoff, id, r);
            }
        }
        while let Ok(Some((id, req))) = servers.land.receive_request() {
            if b.requests.admit(&servers, Kind::Land, id) {
                info!("cmd/land");
                let link = b.fcu_link();
                let r = b.cmds.land(link, req.yaw, req.latitude, req.longitude, req.altitude, now);
                b.submit(&servers, Kind::Land, id, r);
            }
        }
        while let Ok(Some((id, req))) = servers.command.receive_request() {
            if b.requests.admit(&servers, Kind::Command, id) {
                info!("cmd/command: {}", req.command);
                let link = b.fcu_link();
                let params = [req.param1, req.param2, req.param3, req.param4, req.param5, req.param6, req.param7];
                let r = b.cmds.command_long(link, req.broadcast, req.command, req.confirmation, params, now);
                b.submit(&servers, Kind::Command, id, r);
            }
        }

        let tick = b.sys.tick(now);
        if let Some(s) = tick.state {
            warn!("FCU heartbeat lost (no heartbeat for {} s): connected = false", b.cfg.system.conn_timeout_s);
            publish(&pubs.state, s, "/mavros/state");
        }
        if let Some(hb) = tick.heartbeat {
            b.send(&hb);
        }
        let connected = b.sys.is_connected();
        if connected && !was_connected {
            info!("FCU connected: {:?}, mode {}", b.sys.autopilot(), b.sys.mode_name());
        }
        if was_connected && !connected {
            for c in b.cmds.on_disconnect() {
                b.requests.complete(&servers, c);
            }
        }
        was_connected = connected;
        for c in b.cmds.tick(now) {
            b.requests.complete(&servers, c);
        }
        let guided = b.in_guided_or_offboard();
        if let Some(out) = b.guard.tick(now_s, guided) {
            let (sys, comp) = (tgt, b.cfg.system.tgt_component);
            if let Some(sp) = out.setpoint.to_mavlink(sys, comp, b.time_boot_ms()) {
                b.send(&MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp));
            }
            if out.kind == OutputKind::WatchdogZero {
                debug!("watchdog zero setpoint sent");
            }
        }
        for e in b.guard.events() {
            if e.kind.is_warning() {
                warn!("{e}");
            } else {
                info!("{e}");
            }
        }

        if Instant::now() >= next_diag {
            next_diag += period;
            let statuses = diagnostics_status(&mut b, &fqn, node.name(), now, setpoint_msgs_bad);
            if let Err(e) = diag.publish(diagnostics::array(now, statuses)) {
                warn!("publish on /diagnostics: {e:?}");
            }
        }
        node.sleep(LOOP_SLEEP);
    }
    info!("stopping");
    Ok(())
}

fn diagnostics_status(b: &mut Bridge, fqn: &str, name: &str, now: plume_interfaces::builtin_interfaces::Time, setpoint_msgs_bad: u64) -> Vec<DiagnosticStatus> {
    let now_s = now.as_nanos() as f64 * 1e-9;
    let sc = b.sys.counters();
    let connected = b.sys.is_connected();
    let heartbeat = DiagnosticStatus {
        level: if connected { DiagnosticStatus::OK } else { DiagnosticStatus::ERROR },
        name: format!("{name}: heartbeat"),
        message: if connected { format!("connected: {:?}, mode {}", b.sys.autopilot(), b.sys.mode_name()) } else { "no FCU heartbeat".into() },
        hardware_id: fqn.to_owned(),
        values: vec![
            diagnostics::kv("heartbeat rate (Hz)", format!("{:.2}", b.sys.heartbeat_rate_hz(now))),
            diagnostics::kv("heartbeats", sc.heartbeats.to_string()),
            diagnostics::kv("heartbeats ignored (other ids)", sc.heartbeats_ignored.to_string()),
            diagnostics::kv("link losses", sc.disconnects.to_string()),
            diagnostics::kv("connects", sc.connects.to_string()),
            diagnostics::kv("companion heartbeats sent", sc.heartbeats_sent.to_string()),
            diagnostics::kv("armed", b.sys.armed().to_string()),
            diagnostics::kv("mode", b.sys.mode_name().to_owned()),
        ],
    };
    let link = |l: &Link, label: &str| {
        let c = l.counters();
        let rejected = c.rejected_unsigned + c.rejected_bad_signature + c.rejected_replay;
        DiagnosticStatus {
            level: if rejected > 0 || c.bad_bytes > 0 { DiagnosticStatus::WARN } else { DiagnosticStatus::OK },
            name: format!("{name}: {label} link"),
            message: format!("{} frames in, {} out, {} bad bytes, {} rejected by signing", c.rx_frames, c.tx_frames, c.bad_bytes, rejected),
            hardware_id: fqn.to_owned(),
            values: vec![
                diagnostics::kv("frames received", c.rx_frames.to_string()),
                diagnostics::kv("MAVLink 1 frames", c.rx_v1_frames.to_string()),
                diagnostics::kv("MAVLink 2 frames", c.rx_v2_frames.to_string()),
                diagnostics::kv("reads with bad bytes", c.bad_reads.to_string()),
                diagnostics::kv("bad bytes", c.bad_bytes.to_string()),
                diagnostics::kv("rejected unsigned", c.rejected_unsigned.to_string()),
                diagnostics::kv("rejected bad signature", c.rejected_bad_signature.to_string()),
                diagnostics::kv("rejected replay", c.rejected_replay.to_string()),
                diagnostics::kv("frames sent", c.tx_frames.to_string()),
                diagnostics::kv("not sent: no peer", c.tx_no_peer.to_string()),
                diagnostics::kv("not sent: not encodable", c.tx_not_encodable.to_string()),
                diagnostics::kv("send errors", c.tx_errors.to_string()),
                diagnostics::kv("signing", l.signing().to_string()),
                diagnostics::kv("sending MAVLink 2", (l.tx_version() == mavlink::MavlinkVersion::V2).to_string()),
            ],
        }
    };
    let mut out = vec![heartbeat, link(&b.fcu, "fcu")];
    if let Some(g) = &b.gcs {
        out.push(link(g, "gcs"));
    }
    let trips = b.guard.stats().watchdog_trips;
    let mut values: Vec<_> = b.guard.diagnostic_values(now_s).into_iter().map(|(k, v)| diagnostics::kv(k, v)).collect();
    values.push(diagnostics::kv("undecodable setpoint messages", setpoint_msgs_bad.to_string()));
    values.push(diagnostics::kv("invalid telemetry dropped", b.tel.counters().invalid.to_string()));
    out.push(DiagnosticStatus {
        level: if b.guard.stats().rejected() > 0 || trips > 0 { DiagnosticStatus::WARN } else { DiagnosticStatus::OK },
        name: format!("{name}: setpoints"),
        message: format!("{} (watchdog trips: {trips})", if b.guard.is_streaming() { "streaming" } else { "idle" }),
        hardware_id: fqn.to_owned(),
        values,
    });
    out
}

fn main() -> std::process::ExitCode {
    plume_runtime::run_main("mavlink_bridge", || run(RosNode::from_env("mavlink_bridge").context("mavlink_bridge")?))
}
