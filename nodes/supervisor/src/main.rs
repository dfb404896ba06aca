//! `mission_supervisor`: wires [`mission_supervisor::node::SupervisorNode`] to its topics and
//! services on the runtime's event loop. See docs/nodes.md.
use std::rc::Rc;
use std::time::Duration;

use anyhow::Context;
use log::{info, warn};
use mission_supervisor::node::{Publish, SupervisorNode};
use mission_supervisor::params::SupervisorParams;
use plume_interfaces::geometry_msgs::{PoseStamped, TwistStamped};
use plume_interfaces::mavros_msgs::{MountControl, State as FcuState};
use plume_interfaces::plume_msgs::{ControllerAction, MissionState, SmokeFlow, SmokeSegment};
use plume_interfaces::rcl_interfaces::{Parameter, SetParameters, SetParametersRequest, SetParametersResponse};
use plume_interfaces::sensor_msgs::CameraInfo;
use plume_interfaces::std_msgs::Header;
use plume_interfaces::std_srvs::Trigger;
use plume_interfaces::vision_msgs::Detection2DArray;
use plume_runtime::params::ParamValue;
use plume_runtime::{names, publish, Ctx, Delivery, Executor, Publisher, RosNode, TimeBase};
use ros2_client::{Client, RmwRequestId};

/// Frame of the ENU setpoints (MAVROS: `map`).
const WORLD_FRAME: &str = "map";

struct App {
    logic: SupervisorNode,
    setpoint: Publisher<TwistStamped>,
    mount: Publisher<MountControl>,
    state: Publisher<MissionState>,
    /// Perception's `set_parameters` (full mission), and the requests sent: id and mode.
    perception: Option<Rc<Client<SetParametersRequest, SetParametersResponse>>>,
    mode_requests: Vec<(RmwRequestId, &'static str)>,
}

/// At most this many unanswered mode requests are remembered (each resend is one).
const MODE_REQUESTS_KEPT: usize = 64;

impl App {
    fn publish(&mut self, p: Publish, ctx: &Ctx) {
        let stamp = ctx.now();
        if let Some(t) = &p.transition {
            info!("{} -> {}: {}", t.from.name(), t.to.name(), t.reason);
        }
        if let Some(mut m) = p.mount {
            m.header = Header::new(stamp, "base_link");
            publish(&self.mount, m, "/mavros/mount_control/command");
        }
        if let Some(twist) = p.setpoint {
            publish(&self.setpoint, TwistStamped { header: Header::new(stamp, WORLD_FRAME), twist }, "/mavros/setpoint_velocity/cmd_vel");
        }
        if let Some(mut m) = p.state {
            m.header = Header::new(stamp, "");
            publish(&self.state, m, "supervisor/state");
        }
        if let (Some(mode), Some(client)) = (p.perception_mode, &self.perception) {
            let req = SetParametersRequest { parameters: vec![Parameter { name: "mode".into(), value: ParamValue::String(mode.into()).to_msg() }] };
            match client.send_request(req) {
                Ok(id) => {
                    self.mode_requests.push((id, mode));
                    if self.mode_requests.len() > MODE_REQUESTS_KEPT {
                        self.mode_requests.remove(0);
                    }
                }
                Err(e) => warn!("cannot ask perception for mode {mode}: {e:?}"),
            }
        }
    }

    /// A reply of perception's `set_parameters` to one of the mode requests.
    fn mode_reply(&mut self, id: RmwRequestId, r: SetParametersResponse) {
        let Some(i) = self.mode_requests.iter().position(|(x, _)| *x == id) else { return };
        let (_, mode) = self.mode_requests.remove(i);
        let result = match r.results.first() {
            Some(res) if res.successful => Ok(()),
            Some(res) => Err(res.reason.clone()),
            None => Err("an empty reply".to_owned()),
        };
        match &result {
            Ok(()) => info!("perception now in mode {mode}"),
            Err(e) => warn!("perception refused mode {mode}: {e}"),
        }
        self.logic.on_mode_reply(mode, result);
    }
}

fn run(mut node: RosNode<SupervisorParams>) -> anyhow::Result<()> {
    let p = node.params();
    let mut ex = Executor::<App, SupervisorParams>::new(&mut node)?;
    // Only the vehicle's current state matters: act on the newest of a batch.
    ex.subscribe(&mut node, &names::MAVROS_STATE, Delivery::Newest, |a: &mut App, s: FcuState, _: &mut Ctx| {
        a.logic.on_fcu_state(&s);
        Ok::<_, String>(())
    })?;
    ex.subscribe(&mut node, &names::MAVROS_LOCAL_POSE, Delivery::Each, |a: &mut App, m: PoseStamped, ctx: &mut Ctx| a.logic.on_pose(&m, ctx.now_ns))?;
    ex.subscribe(&mut node, &names::SMOKE_SEGMENT, Delivery::Each, |a: &mut App, s: SmokeSegment, _: &mut Ctx| {
        a.logic.on_segment(&s);
        Ok::<_, String>(())
    })?;
    let full = p.mission_full() == Some(true);
    let mut perception = None;
    if full {
        ex.subscribe(&mut node, &names::SMOKE_DETECTIONS, Delivery::Each, |a: &mut App, d: Detection2DArray, _: &mut Ctx| {
            a.logic.on_detections(&d);
            Ok::<_, String>(())
        })?;
        ex.subscribe(&mut node, &names::CAMERA_INFO, Delivery::Newest, |a: &mut App, c: CameraInfo, _: &mut Ctx| {
            a.logic.on_camera_info(&c);
            Ok::<_, String>(())
        })?;
        ex.subscribe(&mut node, &names::SMOKE_FLOW, Delivery::Each, |a: &mut App, f: SmokeFlow, _: &mut Ctx| {
            a.logic.on_flow(&f);
            Ok::<_, String>(())
        })?;
        let service = format!("{}/set_parameters", p.perception.node);
        perception = Some(ex.client::<SetParameters, _>(&mut node, &service, |a: &mut App, id, r, _: &mut Ctx| a.mode_reply(id, r))?);
    }
    ex.subscribe(&mut node, &names::CONTROLLER_CMD_VEL, Delivery::Each, |a: &mut App, c: TwistStamped, ctx: &mut Ctx| {
        let out = a.logic.on_command(&c, ctx.now_ns)?;
        a.publish(out, ctx);
        Ok::<_, String>(())
    })?;
    ex.subscribe(&mut node, &names::CONTROLLER_ACTION, Delivery::Newest, |a: &mut App, m: ControllerAction, _: &mut Ctx| {
        a.logic.on_controller(&m);
        Ok::<_, String>(())
    })?;
    ex.serve::<Trigger, _>(&mut node, &names::SRV_SUPERVISOR_START, |a: &mut App, _, _| {
        let r = a.logic.start();
        info!("supervisor/start: {}", r.message);
        r
    })?;
    ex.serve::<Trigger, _>(&mut node, &names::SRV_SUPERVISOR_ABORT, |a: &mut App, _, _| {
        let r = a.logic.abort();
        info!("supervisor/abort: {}", r.message);
        r
    })?;
    let step = ex.timer(TimeBase::Node, Duration::from_secs_f64(1.0 / p.rate_hz), |a: &mut App, ctx| {
        let out = a.logic.on_timer(ctx.now_ns);
        a.publish(out, ctx);
    });
    ex.on_params(move |a: &mut App, np: SupervisorParams, ctx| {
        info!(
            "now rate_hz={} max_horizontal_mps={} max_vertical_mps={} smoke_lost_timeout_s={} perception_timeout_s={}",
            np.rate_hz, np.max_horizontal_mps, np.max_vertical_mps, np.smoke_lost_timeout_s, np.perception_timeout_s
        );
        ctx.set_period(step, Duration::from_secs_f64(1.0 / np.rate_hz));
        a.logic.set_params(np);
    });
    let (name, fqn) = (node.name().to_owned(), node.fully_qualified_name());
    ex.diagnostics(&mut node, p.diagnostics_period_s, move |a: &mut App, ctx| a.logic.diagnostics(ctx.now_ns, &name, &fqn))?;
    let mut app = App {
        logic: SupervisorNode::new(p.clone(), node.clock().now_nanos(), node.name()),
        setpoint: node.publisher(&names::MAVROS_SETPOINT_VELOCITY)?,
        mount: node.publisher(&names::MAVROS_MOUNT_CONTROL)?,
        state: node.publisher(&names::SUPERVISOR_STATE)?,
        perception,
        mode_requests: Vec::new(),
    };
    info!(
        "{}; mission {}; setpoints at {} Hz and on each command, in {} only",
        app.logic.supervisor().state().name(),
        p.mission,
        p.rate_hz,
        p.guided_modes.join(" / ")
    );
    ex.run(&mut app)?;
    info!("stopping in {}", app.logic.supervisor().state().name());
    Ok(())
}

fn main() -> std::process::ExitCode {
    plume_runtime::run_main("mission_supervisor", || run(RosNode::from_env("mission_supervisor").context("mission_supervisor")?))
}
