//! `mavlink_bridge`: the MAVROS stand-in node. Wires [`mavlink_bridge::bridge::Bridge`] to the FCU
//! (and GCS) link and to MAVROS's ROS 2 topics and services, on the runtime's event loop: it
//! wakes when a frame arrives on the link, a setpoint or request arrives over DDS, or its timer
//! is due (heartbeat, link and command timeouts, the setpoint stream and watchdog). See the crate
//! docs and docs/nodes.md for names, QoS and parameters.
use std::rc::Rc;
use std::time::Duration;

use anyhow::{anyhow, Context};
use log::{debug, info, warn};
use mavlink_bridge::bridge::{Action, Bridge, Reply, Request, Service};
use mavlink_bridge::link::Link;
use mavlink_bridge::params::BridgeParams;
use mavlink_bridge::system::{FcuLogLevel, SystemOutput};
use mavlink_bridge::telemetry::TelemetryOutput;
use mavlink_wire::signing::Signer;
use plume_interfaces::builtin_interfaces::Time;
use plume_interfaces::diagnostic_msgs::DiagnosticStatus;
use plume_interfaces::geometry_msgs::{PoseStamped, QuaternionStamped, Twist, TwistStamped};
use plume_interfaces::mavros_msgs::{
    CommandBool, CommandBoolResponse, CommandLong, CommandLongResponse, CommandTOL, CommandTOLResponse, ExtendedState, MountControl, SetMode, SetModeResponse,
    State, StatusText,
};
use plume_interfaces::sensor_msgs::{BatteryState, Imu, NavSatFix};
use plume_interfaces::std_msgs::Float64;
use plume_interfaces::RosService;
use plume_runtime::{diagnostics, names, publish, Ctx, Delivery, Executor, Publisher, RosNode, TimeBase, TimerId};
use ros2_client::service::Server;
use ros2_client::RmwRequestId;

/// History depth of the best-effort telemetry writers (the readers keep SENSOR's 5). rustdds
/// trims a best-effort writer's queue to its depth on every write, before its event loop has sent
/// the older samples; with depth 5, a ~100 ms stall of that thread (these VMs have them) dropped
/// a few of the 50 Hz poses. The depth is the writer's alone: it does not enter QoS matching.
const TELEMETRY_WRITER_DEPTH: usize = 50;

/// `t` with the telemetry writers' deeper history.
fn telemetry(t: &names::Topic) -> names::Topic {
    names::Topic { name: t.name, type_name: t.type_name, qos: t.qos.clone().history(plume_runtime::qos::History::KeepLast { depth: TELEMETRY_WRITER_DEPTH }) }
}

type Srv<S> = Rc<Server<<S as RosService>::Request, <S as RosService>::Response>>;

struct Servers {
    set_mode: Srv<SetMode>,
    arming: Srv<CommandBool>,
    takeoff: Srv<CommandTOL>,
    land: Srv<CommandTOL>,
    command: Srv<CommandLong>,
}

impl Servers {
    fn respond(&self, service: Service, id: RmwRequestId, r: Reply) {
        let res = match service {
            Service::SetMode => self.set_mode.send_response(id, SetModeResponse { mode_sent: r.success }),
            Service::Arming => self.arming.send_response(id, CommandBoolResponse { success: r.success, result: r.result }),
            Service::Takeoff => self.takeoff.send_response(id, CommandTOLResponse { success: r.success, result: r.result }),
            Service::Land => self.land.send_response(id, CommandTOLResponse { success: r.success, result: r.result }),
            Service::Command => self.command.send_response(id, CommandLongResponse { success: r.success, result: r.result }),
        };
        if let Err(e) = res {
            warn!("{service:?}: cannot send the service response: {e:?}");
        }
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

struct App {
    b: Bridge<RmwRequestId>,
    fcu: Link,
    gcs: Option<Link>,
    pubs: Pubs,
    servers: Servers,
    out: Vec<Action<RmwRequestId>>,
    /// The timer that ticks the bridge.
    tick: TimerId,
}

impl App {
    /// Carries out what the bridge asked for, and has the timer fire when the setpoint stream
    /// next needs it.
    fn act(&mut self, ctx: &mut Ctx) {
        self.carry_out();
        if let Some(at) = self.b.next_stream_deadline_ns() {
            ctx.fire_at(self.tick, at);
        }
    }

    fn carry_out(&mut self) {
        let (sys, comp) = (self.b.config().system_id, self.b.config().component_id);
        for a in std::mem::take(&mut self.out) {
            match a {
                Action::System(o) => self.pubs.system(o),
                Action::Telemetry(o) => self.pubs.telemetry(o),
                Action::ToFcu(m) => {
                    self.fcu.send(sys, comp, &m);
                }
                Action::ToFcuRaw(bytes) => {
                    self.fcu.send_raw(&bytes);
                }
                Action::ToGcs(bytes) => {
                    if let Some(g) = self.gcs.as_mut() {
                        g.send_raw(&bytes);
                    }
                }
                Action::Respond(service, id, r) => self.servers.respond(service, id, r),
            }
        }
    }

    /// Reads both links until they would block; true if one stopped at its read limit.
    fn read_links(&mut self, ctx: &mut Ctx) -> bool {
        let now = ctx.now();
        for f in self.fcu.recv() {
            self.b.on_fcu_frame(&f, now, &mut self.out);
        }
        let mut more = self.fcu.backlog();
        if let Some(g) = self.gcs.as_mut() {
            for f in g.recv() {
                self.b.on_gcs_frame(&f, &mut self.out);
            }
            more |= g.backlog();
        }
        self.act(ctx);
        more
    }

    fn setpoint(&mut self, ctx: &mut Ctx, linear: plume_frames::Vec3, yaw_rate: f64) {
        self.b.on_setpoint(ctx.now(), linear, yaw_rate, &mut self.out);
        self.act(ctx);
    }

    fn request(&mut self, id: RmwRequestId, r: Request, ctx: &mut Ctx) {
        self.b.on_request(id, r, ctx.now(), &mut self.out);
        self.act(ctx);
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
    let mut ex = Executor::<App, BridgeParams>::new(&mut node)?;
    ex.subscribe(&mut node, &names::MAVROS_SETPOINT_VELOCITY, Delivery::Each, |a: &mut App, m: TwistStamped, ctx: &mut Ctx| {
        a.setpoint(ctx, m.twist.linear.into(), m.twist.angular.z);
        Ok::<_, String>(())
    })?;
    ex.subscribe(&mut node, &names::MAVROS_SETPOINT_VELOCITY_UNSTAMPED, Delivery::Each, |a: &mut App, m: Twist, ctx: &mut Ctx| {
        a.setpoint(ctx, m.linear.into(), m.angular.z);
        Ok::<_, String>(())
    })?;
    ex.subscribe(&mut node, &names::MAVROS_MOUNT_CONTROL, Delivery::Each, |a: &mut App, m: MountControl, ctx: &mut Ctx| {
        a.b.on_mount(&m, &mut a.out);
        a.act(ctx);
        Ok::<_, String>(())
    })?;
    let servers = Servers {
        set_mode: ex.serve_deferred::<SetMode, _>(&mut node, &names::SRV_MAVROS_SET_MODE, |a: &mut App, id, r, ctx| {
            a.request(id, Request::SetMode { base_mode: r.base_mode, custom_mode: r.custom_mode }, ctx)
        })?,
        arming: ex.serve_deferred::<CommandBool, _>(&mut node, &names::SRV_MAVROS_ARMING, |a: &mut App, id, r, ctx| {
            a.request(id, Request::Arming { value: r.value }, ctx)
        })?,
        takeoff: ex.serve_deferred::<CommandTOL, _>(&mut node, &names::SRV_MAVROS_TAKEOFF, |a: &mut App, id, r, ctx| {
            let req = Request::Takeoff { min_pitch: r.min_pitch, yaw: r.yaw, latitude: r.latitude, longitude: r.longitude, altitude: r.altitude };
            a.request(id, req, ctx)
        })?,
        land: ex.serve_deferred::<CommandTOL, _>(&mut node, &names::SRV_MAVROS_LAND, |a: &mut App, id, r, ctx| {
            a.request(id, Request::Land { yaw: r.yaw, latitude: r.latitude, longitude: r.longitude, altitude: r.altitude }, ctx)
        })?,
        command: ex.serve_deferred::<CommandLong, _>(&mut node, &names::SRV_MAVROS_COMMAND, |a: &mut App, id, r, ctx| {
            let params = [r.param1, r.param2, r.param3, r.param4, r.param5, r.param6, r.param7];
            a.request(id, Request::Command { broadcast: r.broadcast, command: r.command, confirmation: r.confirmation, params }, ctx)
        })?,
    };
    ex.io("the FCU and GCS links", |a: &App| a.fcu.fds().into_iter().chain(a.gcs.iter().flat_map(Link::fds)).collect(), |a: &mut App, ctx| a.read_links(ctx));
    // The stream rate is also the granularity of the heartbeat, timeouts and watchdog; the
    // links are read here too, so a TCP client link reconnects without traffic to wake it.
    let tick = ex.timer(TimeBase::Node, Duration::from_secs_f64(1.0 / cfg.guard.stream_rate_hz), |a: &mut App, ctx| {
        a.read_links(ctx);
        a.b.tick(ctx.now(), &mut a.out);
        a.act(ctx);
    });
    ex.on_params(move |a: &mut App, np: BridgeParams, ctx| {
        let g = &np.safety;
        info!(
            "now safety.max_horizontal_mps={} max_vertical_mps={} max_yaw_rate_radps={} timeout_s={} stream_rate_hz={}",
            g.max_horizontal_mps, g.max_vertical_mps, g.max_yaw_rate_radps, g.timeout_s, g.stream_rate_hz
        );
        ctx.set_period(tick, Duration::from_secs_f64(1.0 / g.stream_rate_hz));
        // The parameter services ran the same checks (BridgeParams::validate) before accepting.
        if let Err(e) = a.b.guard_mut().set_params(np.safety) {
            warn!("safety parameters not applied: {e}");
        }
    });
    let (name, fqn) = (node.name().to_owned(), node.fully_qualified_name());
    ex.diagnostics(&mut node, cfg.diagnostics_period_s, move |a: &mut App, ctx| diagnostics_status(a, &fqn, &name, ctx.now()))?;

    let mut b = Bridge::new(cfg, node.clock().now_nanos()).map_err(|e| anyhow!(e))?;
    let c = b.config();
    info!(
        "FCU link {} (own ids {}/{}, target {}/{}, MAVLink {:?}{}){}",
        p.fcu_url,
        c.system_id,
        c.component_id,
        c.system.tgt_system,
        c.system.tgt_component,
        c.version,
        if fcu.signing() { ", signed" } else { "" },
        c.gcs.as_ref().map_or(String::new(), |_| format!(", forwarding to GCS {}", p.gcs_url))
    );
    if !c.fcu.is_loopback_only() {
        info!("the FCU link reaches beyond this machine ({}): for a real vehicle", p.fcu_url);
    }
    let first = b.initial_state(node.clock().now());
    let mut app = App {
        b,
        fcu,
        gcs,
        pubs: Pubs {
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
        },
        servers,
        out: vec![first],
        tick,
    };
    app.carry_out();
    ex.run(&mut app)?;
    info!("stopping");
    Ok(())
}

fn diagnostics_status(a: &mut App, fqn: &str, name: &str, now: Time) -> Vec<DiagnosticStatus> {
    let now_s = now.as_nanos() as f64 * 1e-9;
    let sys = a.b.system();
    let sc = sys.counters();
    let connected = sys.is_connected();
    let heartbeat = DiagnosticStatus {
        level: if connected { DiagnosticStatus::OK } else { DiagnosticStatus::ERROR },
        name: format!("{name}: heartbeat"),
        message: if connected { format!("connected: {:?}, mode {}", sys.autopilot(), sys.mode_name()) } else { "no FCU heartbeat".into() },
        hardware_id: fqn.to_owned(),
        values: vec![
            diagnostics::kv("heartbeat rate (Hz)", format!("{:.2}", sys.heartbeat_rate_hz(now))),
            diagnostics::kv("heartbeats", sc.heartbeats.to_string()),
            diagnostics::kv("heartbeats ignored (other ids)", sc.heartbeats_ignored.to_string()),
            diagnostics::kv("link losses", sc.disconnects.to_string()),
            diagnostics::kv("connects", sc.connects.to_string()),
            diagnostics::kv("companion heartbeats sent", sc.heartbeats_sent.to_string()),
            diagnostics::kv("armed", sys.armed().to_string()),
            diagnostics::kv("mode", sys.mode_name().to_owned()),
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
                diagnostics::kv("connects", c.connects.to_string()),
                diagnostics::kv("disconnects", c.disconnects.to_string()),
                diagnostics::kv("signing", l.signing().to_string()),
                diagnostics::kv("sending MAVLink 2", (l.tx_version() == mavlink::MavlinkVersion::V2).to_string()),
            ],
        }
    };
    let mut out = vec![heartbeat, link(&a.fcu, "fcu")];
    if let Some(g) = &a.gcs {
        out.push(link(g, "gcs"));
    }
    let invalid_telemetry = a.b.telemetry().counters().invalid;
    let guard = a.b.guard_mut();
    let trips = guard.stats().watchdog_trips;
    let rejected = guard.stats().rejected();
    let streaming = guard.is_streaming();
    let mut values: Vec<_> = guard.diagnostic_values(now_s).into_iter().map(|(k, v)| diagnostics::kv(k, v)).collect();
    values.push(diagnostics::kv("invalid telemetry dropped", invalid_telemetry.to_string()));
    out.push(DiagnosticStatus {
        level: if rejected > 0 || trips > 0 { DiagnosticStatus::WARN } else { DiagnosticStatus::OK },
        name: format!("{name}: setpoints"),
        message: format!("{} (watchdog trips: {trips})", if streaming { "streaming" } else { "idle" }),
        hardware_id: fqn.to_owned(),
        values,
    });
    out
}

fn main() -> std::process::ExitCode {
    plume_runtime::run_main("mavlink_bridge", || run(RosNode::from_env("mavlink_bridge").context("mavlink_bridge")?))
}
