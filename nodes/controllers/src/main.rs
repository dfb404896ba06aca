//! `plume_controller`: wires [`plume_controller::node::ControllerNode`] to its topics on the
//! runtime's event loop. See docs/nodes.md.
use std::time::Duration;

use anyhow::Context;
use log::info;
use plume_controller::node::ControllerNode;
use plume_controller::params::ControllerParams;
use plume_controller::tracker::Step;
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
            info!("{name}");
        }
        let header = Header::new(ctx.now(), BODY_FRAME);
        let c = step.command;
        let twist = Twist { linear: Vector3 { x: c.forward_mps, y: c.left_mps, z: c.up_mps }, angular: Vector3::default() };
        publish(&self.cmd, TwistStamped { header: header.clone(), twist }, "controller/cmd_vel");
        let mut action = step.action(self.logic.tracker().controller());
        action.header = header;
        publish(&self.action, action, "controller/action");
    }
}

fn run(mut node: RosNode<ControllerParams>) -> anyhow::Result<()> {
    let p = node.params();
    let mut ex = Executor::<App, ControllerParams>::new(&mut node)?;
    ex.subscribe(&mut node, &names::SMOKE_SEGMENT, Delivery::Each, |a: &mut App, s: SmokeSegment, ctx: &mut Ctx| {
        let step = a.logic.on_segment(&s, ctx.now_ns)?;
        a.publish(step, ctx);
        Ok::<_, plume_controller::tracker::InputError>(())
    })?;
    ex.subscribe(&mut node, &names::SMOKE_MASK, Delivery::Each, |a: &mut App, m: Image, _: &mut Ctx| a.logic.on_mask(&m))?;
    ex.serve::<SelectController, _>(&mut node, &names::SRV_CONTROLLER_SELECT, |a: &mut App, req, _| {
        let r = a.logic.select(&req.controller);
        info!("controller/select {:?}: {}", req.controller, r.message);
        r
    })?;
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
    let mut app = App {
        logic: ControllerNode::new(p.clone(), node.name()),
        cmd: node.publisher(&names::CONTROLLER_CMD_VEL)?,
        action: node.publisher(&names::CONTROLLER_ACTION)?,
    };
    info!("{} controller, commands at {} Hz and on each segment", p.controller, p.rate_hz);
    ex.run(&mut app)
}

fn main() -> std::process::ExitCode {
    plume_runtime::run_main("plume_controller", || run(RosNode::from_env("plume_controller").context("plume_controller")?))
}
