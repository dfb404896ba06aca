//! `plume_controller`: wires [`plume_controller::tracker::Tracker`] to its topics. See docs/nodes.md.
use std::time::{Duration, Instant};

use anyhow::Context;
use log::{info, warn};
use plume_controller::params::ControllerParams;
use plume_controller::tracker::{InputError, Tracker};
use plume_interfaces::diagnostic_msgs::DiagnosticStatus;
use plume_interfaces::geometry_msgs::{Twist, TwistStamped, Vector3};
use plume_interfaces::plume_msgs::{ControllerAction, SelectController, SmokeSegment};
use plume_interfaces::sensor_msgs::Image;
use plume_interfaces::std_msgs::Header;
use plume_runtime::{diagnostics, names, RosNode};

/// Longest pause between two looks at the inputs (the step itself is timed by the clock).
const POLL: Duration = Duration::from_millis(2);
/// Minimum time between two warnings about bad input.
const WARN_EVERY: Duration = Duration::from_secs(5);
/// Frame of the body-frame command (REP 105: FLU).
const BODY_FRAME: &str = "base_link";

#[derive(Default)]
struct Inputs {
    segments: u64,
    masks: u64,
    bad_segments: u64,
    bad_masks: u64,
    undecodable: u64,
    last_error: String,
    last_warn: Option<Instant>,
    suppressed: u64,
}

impl Inputs {
    fn refuse(&mut self, what: String) {
        self.last_error = what;
        if self.last_warn.is_some_and(|t| t.elapsed() < WARN_EVERY) {
            self.suppressed += 1;
            return;
        }
        warn!("input ignored: {} ({} more since the last warning)", self.last_error, self.suppressed);
        self.last_warn = Some(Instant::now());
        self.suppressed = 0;
    }

    fn error(&mut self, e: InputError) {
        match e {
            InputError::Segment(_) => self.bad_segments += 1,
            InputError::Mask(_) => self.bad_masks += 1,
        }
        self.refuse(e.to_string());
    }
}

fn run(mut node: RosNode<ControllerParams>) -> anyhow::Result<()> {
    let p = node.params();
    let mut tracker = Tracker::new(p.clone());
    let segments = node.subscription::<SmokeSegment>(&names::SMOKE_SEGMENT)?;
    let masks = node.subscription::<Image>(&names::SMOKE_MASK)?;
    let cmd_pub = node.publisher::<TwistStamped>(&names::CONTROLLER_CMD_VEL)?;
    let action_pub = node.publisher::<ControllerAction>(&names::CONTROLLER_ACTION)?;
    let select = node.server::<SelectController>(names::SRV_CONTROLLER_SELECT)?;
    let diag = node.diagnostics_publisher()?;
    let fqn = node.fully_qualified_name();
    let period_ns = (1e9 / p.rate_hz) as i64;
    let mut next_step_ns = node.clock().now_nanos();
    let diag_period = Duration::from_secs_f64(p.diagnostics_period_s);
    let mut next_diag = Instant::now() + diag_period;
    let mut rate = diagnostics::RateMonitor::new(format!("{}: commands", node.name()), 0.8 * p.rate_hz, 1.2 * p.rate_hz, 5.0);
    let mut inputs = Inputs::default();
    let mut last_status = None;
    info!("{} controller, commands at {} Hz", tracker.controller(), p.rate_hz);
    while !node.is_shutdown() {
        loop {
            match segments.take() {
                Ok(Some((s, _))) => {
                    inputs.segments += 1;
                    if let Err(e) = tracker.on_segment(&s) {
                        inputs.error(e);
                    }
                }
                Ok(None) => break,
                Err(e) => {
                    inputs.undecodable += 1;
                    inputs.refuse(format!("undecodable smoke/segment message: {e:?}"));
                }
            }
        }
        loop {
            match masks.take() {
                Ok(Some((m, _))) => {
                    inputs.masks += 1;
                    if let Err(e) = tracker.check_mask(&m) {
                        inputs.error(e);
                    }
                }
                Ok(None) => break,
                Err(e) => {
                    inputs.undecodable += 1;
                    inputs.refuse(format!("undecodable smoke/mask message: {e:?}"));
                }
            }
        }
        while let Ok(Some((id, req))) = select.receive_request() {
            let r = tracker.select(&req.controller);
            info!("controller/select {:?}: {}", req.controller, r.message);
            if let Err(e) = select.send_response(id, r) {
                warn!("controller/select: cannot send the response: {e:?}");
            }
        }
        let now_ns = node.clock().now_nanos();
        if now_ns >= next_step_ns {
            next_step_ns = (next_step_ns + period_ns).max(now_ns - period_ns);
            let step = tracker.step(now_ns);
            if last_status.is_none_or(|s: &'static str| s != step.status.name()) {
                info!("{}", step.status.name());
                last_status = Some(step.status.name());
            }
            let header = Header::new(node.clock().now(), BODY_FRAME);
            let c = step.command;
            let twist = Twist { linear: Vector3 { x: c.forward_mps, y: c.left_mps, z: c.up_mps }, angular: Vector3::default() };
            if let Err(e) = cmd_pub.publish(TwistStamped { header: header.clone(), twist }) {
                warn!("publish controller/cmd_vel: {e:?}");
            }
            let mut action = step.action(tracker.controller());
            action.header = header;
            if let Err(e) = action_pub.publish(action) {
                warn!("publish controller/action: {e:?}");
            }
            rate.tick(now_ns);
        }
        if Instant::now() >= next_diag {
            next_diag += diag_period;
            let step = tracker.step(now_ns);
            let bad = inputs.bad_segments + inputs.bad_masks + inputs.undecodable;
            let status = DiagnosticStatus {
                level: if bad > 0 { DiagnosticStatus::WARN } else { DiagnosticStatus::OK },
                name: format!("{}: inputs", node.name()),
                message: format!("{}: {}", tracker.controller(), step.status.name()),
                hardware_id: fqn.clone(),
                values: vec![
                    diagnostics::kv("controller", tracker.controller()),
                    diagnostics::kv("status", step.status.name()),
                    diagnostics::kv("segments received", inputs.segments.to_string()),
                    diagnostics::kv("masks received", inputs.masks.to_string()),
                    diagnostics::kv("malformed segments", inputs.bad_segments.to_string()),
                    diagnostics::kv("malformed masks", inputs.bad_masks.to_string()),
                    diagnostics::kv("undecodable messages", inputs.undecodable.to_string()),
                    diagnostics::kv("last error", inputs.last_error.clone()),
                ],
            };
            if let Err(e) = diag.publish(diagnostics::array(node.clock().now(), vec![status, rate.status(now_ns, &fqn)])) {
                warn!("publish /diagnostics: {e:?}");
            }
        }
        node.sleep(POLL);
    }
    Ok(())
}

fn main() -> std::process::ExitCode {
    plume_runtime::run_main("plume_controller", || run(RosNode::from_env("plume_controller").context("plume_controller")?))
}
