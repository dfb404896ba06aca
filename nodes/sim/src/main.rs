//! `plume_sim`: the simulator node. Wires `SimCore` (the library) to a MAVLink UDP endpoint and
//! ROS 2 topics on the runtime's event loop: a wall-time timer runs the physics steps as
//! [`plume_sim::pace::Pacer`] says, and MAVLink is answered as it arrives. See the crate docs and
//! docs/nodes.md for topics, QoS and parameters.
use std::net::SocketAddr;
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use log::{info, warn};
use plume_interfaces::builtin_interfaces::Time;
use plume_interfaces::diagnostic_msgs::DiagnosticStatus;
use plume_interfaces::nav_msgs::OccupancyGrid;
use plume_interfaces::plume_msgs::{MissionState, SimGroundTruth, TrackingMetrics};
use plume_interfaces::rosgraph_msgs::Clock;
use plume_interfaces::sensor_msgs::{CameraInfo, Image};
use plume_runtime::params::{ParamValue, USE_SIM_TIME};
use plume_runtime::{diagnostics, names, publish, Ctx, Delivery, Executor, Publisher, RosNode, TimeBase, TimerId};
use plume_sim::mavlink_link::MavlinkLink;
use plume_sim::pace::{Due, Pacer};
use plume_sim::params::SimParams;
use plume_sim::sim::{Finished, SimCore};

struct App {
    core: SimCore,
    link: MavlinkLink,
    pacer: Pacer,
    epoch: Instant,
    publish_clock: bool,
    image: Publisher<Image>,
    info: Publisher<CameraInfo>,
    truth: Publisher<SimGroundTruth>,
    metrics: Publisher<TrackingMetrics>,
    plume_map: Publisher<OccupancyGrid>,
    clock: Option<Publisher<Clock>>,
    frame_rate: diagnostics::RateMonitor,
    step_rate: diagnostics::RateMonitor,
    first_step: bool,
    finished: Option<Finished>,
    /// `run.score_from` was seen (or is empty).
    scoring: bool,
}

impl App {
    fn wall_ns(&self) -> i64 {
        self.epoch.elapsed().as_nanos() as i64
    }

    /// Answers every MAVLink message waiting; true if the socket may still hold more.
    fn mavlink(&mut self) -> bool {
        for (header, msg, _) in self.link.recv() {
            let replies = self.core.handle_mavlink(&header, &msg);
            self.link.send_all(self.core.mavlink_header(), &replies);
        }
        for (header, c) in self.link.take_unknown_commands() {
            let replies = self.core.handle_unknown_command(&header, &c);
            self.link.send_all(self.core.mavlink_header(), &replies);
        }
        self.link.backlog()
    }

    fn step(&mut self, ctx: &mut Ctx) {
        self.mavlink();
        let stamp = if self.publish_clock { Time::from_nanos(((self.core.time_s() + self.core.dt_s()) * 1e9).round() as i64) } else { ctx.clock().now() };
        let out = self.core.step(stamp);
        self.link.send_all(self.core.mavlink_header(), &out.mavlink);
        let now_ns = ctx.clock().now_nanos();
        self.step_rate.tick(now_ns);
        if let Some(c) = &self.clock {
            publish(c, Clock { clock: stamp }, "/clock");
        }
        if out.frame {
            publish(&self.image, self.core.image(stamp), "camera/image_raw");
            publish(&self.info, self.core.camera_info(stamp), "camera/camera_info");
            self.frame_rate.tick(now_ns);
        }
        if let Some(m) = out.ground_truth {
            publish(&self.truth, m, "sim/ground_truth");
        }
        if let Some(m) = out.metrics {
            publish(&self.metrics, m, "sim/metrics");
        }
        if let Some(m) = out.plume_map {
            publish(&self.plume_map, m, "sim/plume_map");
        }
        for e in self.core.drain_events() {
            info!("t = {:.2} s: {}", e.time_s, e.text);
        }
        if let Some(f) = out.finished {
            self.finished = Some(f);
            ctx.stop();
        }
        if self.first_step {
            // Pace from the end of the first step: start-up (discovery, first frame) is not lag.
            self.first_step = false;
            self.pacer.restart(self.pacer.rtf(), self.wall_ns(), self.core.time_s());
        }
    }

    /// The steps due now: one when running as fast as possible, and at most `MAX_STEPPING_S` of
    /// wall time of them otherwise, so that MAVLink and shutdown are seen between batches even
    /// when the simulation is slower than real time (then the pacer is never satisfied).
    fn steps(&mut self, ctx: &mut Ctx) {
        let start_ns = self.wall_ns();
        loop {
            match self.pacer.due(self.wall_ns(), self.core.time_s()) {
                Due::Wait => return,
                Due::Resync(lag) => warn!("simulation {lag:.2} s behind real time; resynchronising"),
                Due::Step => {}
            }
            self.step(ctx);
            let stepping_s = (self.wall_ns() - start_ns) as f64 * 1e-9;
            if self.pacer.rtf() <= 0.0 || self.finished.is_some() || stepping_s >= MAX_STEPPING_S {
                return;
            }
        }
    }
}

/// Wall time one call of the step timer may spend catching up, s: the loop then handles what
/// came (MAVLink, parameters, SIGINT) before the timer, still due, steps on. 50 ms is five
/// physics steps at the default rate, and well inside the bridge's 1 s link timeouts.
const MAX_STEPPING_S: f64 = 0.05;

/// The step timer's period: one physics step of wall time at `rtf` (0: every loop turn).
fn step_period(dt_s: f64, rtf: f64) -> Duration {
    if rtf > 0.0 {
        Duration::from_secs_f64(dt_s / rtf)
    } else {
        Duration::ZERO
    }
}

fn run(mut node: RosNode<SimParams>) -> anyhow::Result<()> {
    let p = node.params();
    if node.param(USE_SIM_TIME) == Some(ParamValue::Bool(true)) {
        bail!("use_sim_time:=true would make plume_sim wait for a /clock that only it can publish; it is the clock source: set clock.publish:=true (and use_sim_time:=true on the other nodes)");
    }
    let mut core = SimCore::new(&p).context("plume_sim")?;
    let bind: SocketAddr = p.mavlink.bind.parse().context("mavlink.bind")?;
    let mut link = MavlinkLink::bind(bind).with_context(|| format!("MAVLink endpoint on {bind}"))?;
    if !p.mavlink.remote.is_empty() {
        let remote: SocketAddr = p.mavlink.remote.parse().context("mavlink.remote")?;
        link.set_remote(remote).context("mavlink.remote")?;
    }
    link.set_version_policy(core.autopilot().version_policy());
    let mut ex = Executor::<App, SimParams>::new(&mut node)?;
    ex.io("the MAVLink endpoint", |a: &App| vec![a.link.fd()], |a: &mut App, _| a.mavlink());
    if !p.run.score_from.is_empty() {
        // a full mission: the observer scores the in-plume phase, from the supervisor's TRACKING on
        core.set_scoring(false);
        let phase = p.run.score_from.clone();
        ex.subscribe(&mut node, &names::SUPERVISOR_STATE, Delivery::Each, move |a: &mut App, m: MissionState, _: &mut Ctx| {
            if m.phase_name == phase && !a.scoring {
                a.scoring = true;
                a.core.set_scoring(true);
                info!("supervisor in {phase} at t = {:.1} s: the observer scores from now on", a.core.time_s());
            }
            Ok::<_, String>(())
        })?;
    }
    let dt_s = core.dt_s();
    let timer: TimerId = ex.timer(TimeBase::Wall, step_period(dt_s, p.real_time_factor), |a: &mut App, ctx| a.steps(ctx));
    let frame_rate_name = format!("{}: camera rate", node.name());
    ex.on_params(move |a: &mut App, np: SimParams, ctx| {
        if np.real_time_factor != a.pacer.rtf() {
            info!("real_time_factor now {}", np.real_time_factor);
            a.pacer.restart(np.real_time_factor, a.wall_ns(), a.core.time_s());
            ctx.set_period(timer, step_period(dt_s, np.real_time_factor));
        }
        if np.camera.rate_hz != a.core.params().camera.rate_hz || np.ground_truth_rate_hz != a.core.params().ground_truth_rate_hz {
            info!("camera.rate_hz now {}, ground_truth_rate_hz {}", np.camera.rate_hz, np.ground_truth_rate_hz);
            a.core.set_rates(np.camera.rate_hz, np.ground_truth_rate_hz);
            a.frame_rate = diagnostics::RateMonitor::new(frame_rate_name.clone(), np.camera.rate_hz * 0.8, np.camera.rate_hz * 1.2, 5.0);
        }
    });
    let (name, fqn) = (node.name().to_owned(), node.fully_qualified_name());
    ex.diagnostics(&mut node, 1.0, move |a: &mut App, ctx| {
        let c = a.link.counters();
        let ap = a.core.autopilot();
        let sim_status = DiagnosticStatus {
            level: DiagnosticStatus::OK,
            name: format!("{name}: simulation"),
            message: format!("t = {:.1} s, mode {}, {}", a.core.time_s(), ap.mode_name(), if ap.armed() { "armed" } else { "disarmed" }),
            hardware_id: fqn.clone(),
            values: vec![
                diagnostics::kv("sim_time_s", format!("{:.3}", a.core.time_s())),
                diagnostics::kv("puffs", a.core.world().plume().puffs().len().to_string()),
                diagnostics::kv("mode", ap.mode_name()),
                diagnostics::kv("armed", ap.armed().to_string()),
                diagnostics::kv("mavlink_rx_frames", c.rx_frames.to_string()),
                diagnostics::kv("mavlink_bad_datagrams", c.bad_datagrams.to_string()),
                diagnostics::kv("mavlink_tx_frames", c.tx_frames.to_string()),
                diagnostics::kv("metrics_samples", a.core.metrics().samples().len().to_string()),
            ],
        };
        vec![sim_status, a.step_rate.status(ctx.now_ns, &fqn), a.frame_rate.status(ctx.now_ns, &fqn)]
    })?;
    info!(
        "scenario {} seed {}: {} puffs, MAVLink ({:?}) on {bind}, camera {}x{} at {} Hz, real-time factor {}{}",
        p.scenario,
        p.seed,
        core.world().plume().puffs().len(),
        p.autopilot.flavour,
        p.camera.width,
        p.camera.height,
        p.camera.rate_hz,
        p.real_time_factor,
        if p.clock.publish { ", publishing /clock" } else { "" }
    );
    let epoch = Instant::now();
    let mut app = App {
        pacer: Pacer::new(p.real_time_factor, 0, core.time_s()),
        core,
        link,
        epoch,
        publish_clock: p.clock.publish,
        image: node.publisher(&names::CAMERA_IMAGE)?,
        info: node.publisher(&names::CAMERA_INFO)?,
        truth: node.publisher(&names::SIM_GROUND_TRUTH)?,
        metrics: node.publisher(&names::SIM_METRICS)?,
        plume_map: node.publisher(&names::SIM_PLUME_MAP)?,
        clock: if p.clock.publish { Some(node.publisher(&names::CLOCK)?) } else { None },
        frame_rate: diagnostics::RateMonitor::new(format!("{}: camera rate", node.name()), p.camera.rate_hz * 0.8, p.camera.rate_hz * 1.2, 5.0),
        step_rate: diagnostics::RateMonitor::new(format!("{}: physics rate", node.name()), 0.0, f64::INFINITY, 5.0),
        first_step: true,
        finished: None,
        scoring: p.run.score_from.is_empty(),
    };
    ex.run(&mut app)?;
    let core = &app.core;
    match &app.finished {
        Some(f) => info!("run finished at t = {:.1} s: {}", core.time_s(), f.as_str()),
        None => info!("stopping at t = {:.1} s", core.time_s()),
    }
    let s = core.metrics().summary();
    info!(
        "metrics ({} samples, L_ref {:.1} m): mean d_m {} %, max d_m {} %, mean d_c {} %, max d_c {} %, t_R {} %",
        s.samples,
        s.l_ref_m,
        pct(s.mean_dm_pct),
        pct(s.max_dm_pct),
        pct(s.mean_dc_pct),
        pct(s.max_dc_pct),
        pct(s.t_r_pct)
    );
    if !p.run.report_dir.is_empty() {
        let dir = Path::new(&p.run.report_dir);
        core.write_report(dir).with_context(|| format!("writing the run report to {}", dir.display()))?;
        info!("run report written to {}", dir.display());
    }
    Ok(())
}

fn pct(v: Option<f64>) -> String {
    v.map_or("n/a".into(), |v| format!("{v:.1}"))
}

fn main() -> std::process::ExitCode {
    plume_runtime::run_main("plume_sim", || run(RosNode::from_env("plume_sim").context("plume_sim")?))
}
