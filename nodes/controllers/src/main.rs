//! `plume_controller`: wires [`plume_controller::node::ControllerNode`] to its topics on the
//! runtime's event loop. See docs/nodes.md.
use std::time::Duration;

use anyhow::Context;
use log::info;
use log::warn;
use plume_controller::node::{ControllerNode, Step};
use plume_controller::params::ControllerParams;
use plume_controller::policy::{OnnxPolicy, Policy};
use plume_interfaces::geometry_msgs::{Twist, TwistStamped, Vector3};
use plume_interfaces::plume_msgs::{ControllerAction, SelectController, SmokeSegment};
use plume_interfaces::sensor_msgs::Image;
use plume_interfaces::std_msgs::Header;
use plume_runtime::{names, publish, Ctx, Delivery, Executor, Publisher, RosNode, TimeBase};

/// Frame of the body-frame command (REP 105: FLU).
const BODY_FRAME: &str = "base_link";

struct App {
    logic: ControllerNode,
    cmd: Publisher<TwistStamped>,
    action: Publisher<ControllerAction>,
}

impl App {
    fn publish(&mut self, step: Step, ctx: &Ctx) {
        if let Some(name) = self.logic.status_change(&step) {
            info!("{}: {name}", self.logic.label());
        }
        let header = Header::new(ctx.now(), BODY_FRAME);
        let c = step.command;
        let twist = Twist { linear: Vector3 { x: c.forward_mps, y: c.left_mps, z: c.up_mps }, angular: Vector3::default() };
        publish(&self.cmd, TwistStamped { header: header.clone(), twist }, "controller/cmd_vel");
        let mut action = self.logic.action(&step);
        action.header = header;
        publish(&self.action, action, "controller/action");
    }
}

/// The policy file, loaded; or why it could not be (a `pid` controller goes on without it, and
/// says so when `drl` or `auto` is asked for).
fn load_policy(p: &ControllerParams) -> Result<Box<dyn Policy + Send>, String> {
    let policy = OnnxPolicy::load(&p.onnxruntime.library, std::path::Path::new(&p.drl.model)).map_err(|e| e.to_string())?;
    let (stack, side) = policy.input();
    info!("policy {}: {stack} masks of {side}x{side}, decisions at {} Hz ({})", p.drl.model, p.drl.rate_hz, if p.drl.sample { "sampled" } else { "arg-max" });
    Ok(Box::new(policy))
}

fn run(mut node: RosNode<ControllerParams>) -> anyhow::Result<()> {
    let p = node.params();
    let policy = load_policy(&p);
    if let Err(why) = &policy {
        if p.controller == "pid" {
            warn!("no DRL policy: {why}; pid only (controller/select refuses drl and auto)");
        }
    }
    let logic = ControllerNode::new(p.clone(), node.name(), policy).map_err(anyhow::Error::msg)?;
    let mut ex = Executor::<App, ControllerParams>::new(&mut node)?;
    ex.subscribe(&mut node, &names::SMOKE_SEGMENT, Delivery::Each, |a: &mut App, s: SmokeSegment, ctx: &mut Ctx| {
        let before = a.logic.label();
        let step = a.logic.on_segment(&s, ctx.now_ns)?;
        if a.logic.label() != before {
            info!("{before} -> {}: {}", a.logic.label(), a.logic.reason());
        }
        if let Some(step) = step {
            a.publish(step, ctx);
        }
        Ok::<_, plume_controller::tracker::InputError>(())
    })?;
    ex.subscribe(&mut node, &names::SMOKE_MASK, Delivery::Each, |a: &mut App, m: Image, _: &mut Ctx| a.logic.on_mask(&m))?;
    ex.serve::<SelectController, _>(&mut node, &names::SRV_CONTROLLER_SELECT, |a: &mut App, req, ctx| {
        let r = a.logic.select(&req.controller, ctx.now_ns);
        info!("controller/select {:?}: {}", req.controller, r.message);
        r
    })?;
    ex.timer(TimeBase::Node, Duration::from_secs_f64(1.0 / p.drl.rate_hz), |a: &mut App, ctx| match a.logic.on_decision_timer(ctx.now_ns) {
        Ok(Some(step)) => a.publish(step, ctx),
        Ok(None) => {}
        Err(_) => warn!("{}", a.logic.reason()),
    });
    let repeat = ex.timer(TimeBase::Node, Duration::from_secs_f64(1.0 / p.rate_hz), |a: &mut App, ctx| {
        if let Some(step) = a.logic.on_timer(ctx.now_ns) {
            a.publish(step, ctx);
        }
    });
    let (name, fqn) = (node.name().to_owned(), node.fully_qualified_name());
    let own = name.clone();
    ex.on_params(move |a: &mut App, np: ControllerParams, ctx| {
        info!("now pid.kh={} pid.kv={} pid.forward_mps={} rate_hz={}", np.pid.kh, np.pid.kv, np.pid.forward_mps, np.rate_hz);
        ctx.set_period(repeat, Duration::from_secs_f64(1.0 / np.rate_hz));
        a.logic.set_params(np, &own);
    });
    ex.diagnostics(&mut node, p.diagnostics_period_s, move |a: &mut App, ctx| a.logic.diagnostics(ctx.now_ns, &name, &fqn))?;
    let mut app = App { logic, cmd: node.publisher(&names::CONTROLLER_CMD_VEL)?, action: node.publisher(&names::CONTROLLER_ACTION)? };
    info!("{} controller, commands at {} Hz and on each segment (pid) or decision (drl)", p.controller, p.rate_hz);
    ex.run(&mut app)
}

fn main() -> std::process::ExitCode {
    plume_runtime::run_main("plume_controller", || run(RosNode::from_env("plume_controller").context("plume_controller")?))
}
