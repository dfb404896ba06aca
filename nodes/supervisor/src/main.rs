//! `mission_supervisor`: wires [`mission_supervisor::supervisor::Supervisor`] to its topics and
//! services. See docs/nodes.md.
use std::time::{Duration, Instant};

use anyhow::Context;
use log::{info, warn};
use mission_supervisor::params::SupervisorParams;
use mission_supervisor::supervisor::Supervisor;
use plume_interfaces::diagnostic_msgs::DiagnosticStatus;
use plume_interfaces::geometry_msgs::{PoseStamped, TwistStamped};
use plume_interfaces::mavros_msgs::{MountControl, State as FcuState};
use plume_interfaces::plume_msgs::{ControllerAction, MissionState, SmokeSegment};
use plume_interfaces::std_msgs::Header;
use plume_interfaces::std_srvs::Trigger;
use plume_runtime::{diagnostics, names, RosNode};

/// Longest pause between two looks at the inputs (the step itself is timed by the clock).
const POLL: Duration = Duration::from_millis(2);
/// Minimum time between two warnings about bad input.
const WARN_EVERY: Duration = Duration::from_secs(5);
/// Frame of the ENU setpoints (MAVROS: `map`).
const WORLD_FRAME: &str = "map";

#[derive(Default)]
struct Counters {
    setpoints: u64,
    transitions: u64,
    bad_inputs: u64,
    last_error: String,
    last_warn: Option<Instant>,
}

impl Counters {
    fn refuse(&mut self, what: String) {
        self.bad_inputs += 1;
        if self.last_warn.is_none_or(|t| t.elapsed() >= WARN_EVERY) {
            warn!("input ignored: {what}");
            self.last_warn = Some(Instant::now());
        }
        self.last_error = what;
    }
}

fn run(mut node: RosNode<SupervisorParams>) -> anyhow::Result<()> {
    let p = node.params();
    let fcu_state = node.subscription::<FcuState>(&names::MAVROS_STATE)?;
    let pose = node.subscription::<PoseStamped>(&names::MAVROS_LOCAL_POSE)?;
    let segments = node.subscription::<SmokeSegment>(&names::SMOKE_SEGMENT)?;
    let commands = node.subscription::<TwistStamped>(&names::CONTROLLER_CMD_VEL)?;
    let actions = node.subscription::<ControllerAction>(&names::CONTROLLER_ACTION)?;
    let setpoint_pub = node.publisher::<TwistStamped>(&names::MAVROS_SETPOINT_VELOCITY)?;
    let mount_pub = node.publisher::<MountControl>(&names::MAVROS_MOUNT_CONTROL)?;
    let state_pub = node.publisher::<MissionState>(&names::SUPERVISOR_STATE)?;
    let start = node.server::<Trigger>(names::SRV_SUPERVISOR_START)?;
    let abort = node.server::<Trigger>(names::SRV_SUPERVISOR_ABORT)?;
    let diag = node.diagnostics_publisher()?;
    let fqn = node.fully_qualified_name();
    let mut sup = Supervisor::new(p.clone(), node.clock().now_nanos());
    let period_ns = (1e9 / p.rate_hz) as i64;
    let state_period_ns = (p.state_period_s * 1e9) as i64;
    let mut next_step_ns = node.clock().now_nanos();
    let mut next_state_ns = next_step_ns;
    let diag_period = Duration::from_secs_f64(p.diagnostics_period_s);
    let mut next_diag = Instant::now() + diag_period;
    let mut rate = diagnostics::RateMonitor::new(format!("{}: setpoints", node.name()), 0.0, 1.2 * p.rate_hz, 5.0);
    let mut n = Counters::default();
    info!("{}; setpoints at {} Hz in {} only", sup.state().name(), p.rate_hz, p.guided_modes.join(" / "));
    while !node.is_shutdown() {
        let now_ns = node.clock().now_nanos();
        // A latched topic's late joiner may get old samples first: act on the newest.
        let mut newest_state = None;
        loop {
            match fcu_state.take() {
                Ok(Some((s, _))) => newest_state = Some(s),
                Ok(None) => break,
                Err(e) => n.refuse(format!("undecodable /mavros/state message: {e:?}")),
            }
        }
        if let Some(s) = newest_state {
            sup.on_fcu_state(&s);
        }
        loop {
            match pose.take() {
                Ok(Some((m, _))) => {
                    if let Err(e) = sup.on_pose(&m, now_ns) {
                        n.refuse(e);
                    }
                }
                Ok(None) => break,
                Err(e) => n.refuse(format!("undecodable /mavros/local_position/pose message: {e:?}")),
            }
        }
        loop {
            match segments.take() {
                Ok(Some((s, _))) => sup.on_segment(&s),
                Ok(None) => break,
                Err(e) => n.refuse(format!("undecodable smoke/segment message: {e:?}")),
            }
        }
        loop {
            match commands.take() {
                Ok(Some((c, _))) => {
                    if let Err(e) = sup.on_command(&c, now_ns) {
                        n.refuse(e);
                    }
                }
                Ok(None) => break,
                Err(e) => n.refuse(format!("undecodable controller/cmd_vel message: {e:?}")),
            }
        }
        while let Ok(Some((a, _))) = actions.take() {
            sup.on_controller(&a.controller);
        }
        while let Ok(Some((id, _))) = start.receive_request() {
            let r = sup.start();
            info!("supervisor/start: {}", r.message);
            if let Err(e) = start.send_response(id, r) {
                warn!("supervisor/start: cannot send the response: {e:?}");
            }
        }
        while let Ok(Some((id, _))) = abort.receive_request() {
            let r = sup.abort();
            info!("supervisor/abort: {}", r.message);
            if let Err(e) = abort.send_response(id, r) {
                warn!("supervisor/abort: cannot send the response: {e:?}");
            }
        }
        if now_ns >= next_step_ns {
            next_step_ns = (next_step_ns + period_ns).max(now_ns - period_ns);
            let out = sup.tick(now_ns);
            let stamp = node.clock().now();
            if let Some(t) = &out.transition {
                n.transitions += 1;
                info!("{} -> {}: {}", t.from.name(), t.to.name(), t.reason);
                next_state_ns = now_ns;
            }
            if let Some(mut m) = out.mount {
                m.header = Header::new(stamp, "base_link");
                if let Err(e) = mount_pub.publish(m) {
                    warn!("publish /mavros/mount_control/command: {e:?}");
                }
            }
            if let Some(twist) = out.setpoint {
                n.setpoints += 1;
                rate.tick(now_ns);
                if let Err(e) = setpoint_pub.publish(TwistStamped { header: Header::new(stamp, WORLD_FRAME), twist }) {
                    warn!("publish /mavros/setpoint_velocity/cmd_vel: {e:?}");
                }
            }
            if now_ns >= next_state_ns {
                next_state_ns = now_ns + state_period_ns;
                let mut m = sup.state_msg(now_ns);
                m.header = Header::new(stamp, "");
                if let Err(e) = state_pub.publish(m) {
                    warn!("publish supervisor/state: {e:?}");
                }
            }
        }
        if Instant::now() >= next_diag {
            next_diag += diag_period;
            let status = DiagnosticStatus {
                level: if n.bad_inputs > 0 { DiagnosticStatus::WARN } else { DiagnosticStatus::OK },
                name: format!("{}: mission", node.name()),
                message: format!("{}: {}", sup.state().name(), sup.reason()),
                hardware_id: fqn.clone(),
                values: vec![
                    diagnostics::kv("state", sup.state().name()),
                    diagnostics::kv("reason", sup.reason()),
                    diagnostics::kv("transitions", n.transitions.to_string()),
                    diagnostics::kv("setpoints sent", n.setpoints.to_string()),
                    diagnostics::kv("bad inputs", n.bad_inputs.to_string()),
                    diagnostics::kv("last error", n.last_error.clone()),
                ],
            };
            if let Err(e) = diag.publish(diagnostics::array(node.clock().now(), vec![status, rate.status(now_ns, &fqn)])) {
                warn!("publish /diagnostics: {e:?}");
            }
        }
        node.sleep(POLL);
    }
    info!("stopping in {}", sup.state().name());
    Ok(())
}

fn main() -> std::process::ExitCode {
    plume_runtime::run_main("mission_supervisor", || run(RosNode::from_env("mission_supervisor").context("mission_supervisor")?))
}
