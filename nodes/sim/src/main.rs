//! `plume_sim`: the simulator node. Wires `SimCore` (the library) to a MAVLink UDP endpoint and
//! ROS 2 topics; see the crate docs and docs/nodes.md for topics, QoS and parameters.
use std::net::SocketAddr;
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context};
use log::{info, warn};
use plume_interfaces::builtin_interfaces::Time;
use plume_interfaces::diagnostic_msgs::DiagnosticStatus;
use plume_interfaces::plume_msgs::{SimGroundTruth, TrackingMetrics};
use plume_interfaces::rosgraph_msgs::Clock;
use plume_interfaces::sensor_msgs::{CameraInfo, Image};
use plume_runtime::params::{ParamValue, USE_SIM_TIME};
use plume_runtime::{diagnostics, names, RosNode};
use plume_sim::mavlink_link::MavlinkLink;
use plume_sim::params::SimParams;
use plume_sim::sim::SimCore;

/// How far the simulation may fall behind real time before it stops trying to catch up, s
/// (after a stall it resumes from "now" instead of running a burst of steps).
const MAX_LAG_S: f64 = 0.5;

fn publish<M: plume_interfaces::RosMessage>(p: &ros2_client::Publisher<M>, m: M, what: &str) -> anyhow::Result<()> {
    p.publish(m).map_err(|e| anyhow!("publish on {what}: {e:?}"))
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
    let image_pub = node.publisher::<Image>(&names::CAMERA_IMAGE)?;
    let info_pub = node.publisher::<CameraInfo>(&names::CAMERA_INFO)?;
    let truth_pub = node.publisher::<SimGroundTruth>(&names::SIM_GROUND_TRUTH)?;
    let metrics_pub = node.publisher::<TrackingMetrics>(&names::SIM_METRICS)?;
    let clock_pub = if p.clock.publish { Some(node.publisher::<Clock>(&names::CLOCK)?) } else { None };
    let diag = node.diagnostics_publisher()?;
    let fqn = node.fully_qualified_name();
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
    let mut rtf = p.real_time_factor;
    let mut frame_rate = diagnostics::RateMonitor::new(format!("{}: camera rate", node.name()), p.camera.rate_hz * 0.8, p.camera.rate_hz * 1.2, 5.0);
    let mut step_rate = diagnostics::RateMonitor::new(format!("{}: physics rate", node.name()), 0.0, f64::INFINITY, 5.0);
    let mut wall0 = Instant::now();
    let mut sim0 = core.time_s();
    let mut next_diag = Instant::now();
    let mut first_step = true;
    let finished = loop {
        if node.is_shutdown() {
            break None;
        }
        if let Some(np) = node.params_changed() {
            if np.real_time_factor != rtf {
                info!("real_time_factor now {}", np.real_time_factor);
                rtf = np.real_time_factor;
                wall0 = Instant::now();
                sim0 = core.time_s();
            }
        }
        for (header, msg, _) in link.recv() {
            let replies = core.handle_mavlink(&header, &msg);
            link.send_all(core.mavlink_header(), &replies);
        }
        for (header, c) in link.take_unknown_commands() {
            let replies = core.handle_unknown_command(&header, &c);
            link.send_all(core.mavlink_header(), &replies);
        }
        let stamp = if p.clock.publish { Time::from_nanos(((core.time_s() + core.dt_s()) * 1e9).round() as i64) } else { node.clock().now() };
        let out = core.step(stamp);
        link.send_all(core.mavlink_header(), &out.mavlink);
        let now_ns = node.clock().now_nanos();
        step_rate.tick(now_ns);
        if let Some(c) = &clock_pub {
            publish(c, Clock { clock: stamp }, "/clock")?;
        }
        if out.frame {
            publish(&image_pub, core.image(stamp), "camera/image_raw")?;
            publish(&info_pub, core.camera_info(stamp), "camera/camera_info")?;
            frame_rate.tick(now_ns);
        }
        if let Some(m) = out.ground_truth {
            publish(&truth_pub, m, "sim/ground_truth")?;
        }
        if let Some(m) = out.metrics {
            publish(&metrics_pub, m, "sim/metrics")?;
        }
        for e in core.drain_events() {
            info!("t = {:.2} s: {}", e.time_s, e.text);
        }
        if Instant::now() >= next_diag {
            next_diag += Duration::from_secs(1);
            let c = link.counters();
            let a = core.autopilot();
            let sim_status = DiagnosticStatus {
                level: DiagnosticStatus::OK,
                name: format!("{}: simulation", node.name()),
                message: format!("t = {:.1} s, mode {}, {}", core.time_s(), a.mode_name(), if a.armed() { "armed" } else { "disarmed" }),
                hardware_id: fqn.clone(),
                values: vec![
                    diagnostics::kv("sim_time_s", format!("{:.3}", core.time_s())),
                    diagnostics::kv("puffs", core.world().plume().puffs().len().to_string()),
                    diagnostics::kv("mode", a.mode_name()),
                    diagnostics::kv("armed", a.armed().to_string()),
                    diagnostics::kv("mavlink_rx_frames", c.rx_frames.to_string()),
                    diagnostics::kv("mavlink_bad_datagrams", c.bad_datagrams.to_string()),
                    diagnostics::kv("mavlink_tx_frames", c.tx_frames.to_string()),
                    diagnostics::kv("metrics_samples", core.metrics().samples().len().to_string()),
                ],
            };
            let status = vec![sim_status, step_rate.status(now_ns, &fqn), frame_rate.status(now_ns, &fqn)];
            publish(&diag, diagnostics::array(node.clock().now(), status), "/diagnostics")?;
        }
        if let Some(f) = out.finished {
            break Some(f);
        }
        if first_step {
            // pace from the end of the first step: start-up (discovery, first frame) is not lag
            first_step = false;
            wall0 = Instant::now();
            sim0 = core.time_s();
        }
        if rtf > 0.0 {
            let due = (core.time_s() - sim0) / rtf;
            let elapsed = wall0.elapsed().as_secs_f64();
            if due > elapsed {
                node.sleep(Duration::from_secs_f64(due - elapsed));
            } else if elapsed - due > MAX_LAG_S {
                warn!("simulation {:.2} s behind real time; resynchronising", elapsed - due);
                wall0 = Instant::now();
                sim0 = core.time_s();
            }
        }
    };
    match &finished {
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
