//! `smoke_flow`: the flow node. Wires [`smoke_flow::node::SmokeFlowNode`] to `camera/image_raw`,
//! `smoke/detections`, `camera/camera_info`, `/mavros/global_position/rel_alt` and
//! `compass_hdg` in and `smoke/flow` out, on the runtime's event loop. See docs/nodes.md.
use anyhow::Context;
use log::info;
use plume_interfaces::plume_msgs::SmokeFlow;
use plume_interfaces::sensor_msgs::{CameraInfo, Image};
use plume_interfaces::std_msgs::Float64;
use plume_interfaces::vision_msgs::Detection2DArray;
use plume_runtime::{names, publish, Ctx, Delivery, Executor, Publisher, RosNode};
use smoke_flow::node::SmokeFlowNode;
use smoke_flow::params::FlowParams;

struct App {
    logic: SmokeFlowNode,
    flow: Publisher<SmokeFlow>,
    name: String,
}

fn run(mut node: RosNode<FlowParams>) -> anyhow::Result<()> {
    let p = node.params();
    let mut ex = Executor::<App, FlowParams>::new(&mut node)?;
    ex.subscribe(&mut node, &names::CAMERA_IMAGE, Delivery::Each, |a: &mut App, img: Image, _: &mut Ctx| {
        a.logic.on_image(img);
        Ok::<_, String>(())
    })?;
    ex.subscribe(&mut node, &names::SMOKE_DETECTIONS, Delivery::Each, |a: &mut App, d: Detection2DArray, _: &mut Ctx| {
        a.logic.on_detections(&d);
        Ok::<_, String>(())
    })?;
    ex.subscribe(&mut node, &names::CAMERA_INFO, Delivery::Newest, |a: &mut App, c: CameraInfo, _: &mut Ctx| {
        a.logic.on_camera_info(&c);
        Ok::<_, String>(())
    })?;
    ex.subscribe(&mut node, &names::MAVROS_REL_ALT, Delivery::Newest, |a: &mut App, h: Float64, ctx: &mut Ctx| {
        a.logic.on_height(h.data, ctx.now_ns);
        Ok::<_, String>(())
    })?;
    ex.subscribe(&mut node, &names::MAVROS_COMPASS_HDG, Delivery::Newest, |a: &mut App, h: Float64, ctx: &mut Ctx| {
        a.logic.on_heading(h.data, ctx.now_ns);
        Ok::<_, String>(())
    })?;
    ex.after_inputs(|a: &mut App, ctx| {
        if let Some(f) = a.logic.process(ctx.now_ns) {
            publish(&a.flow, f, "smoke/flow");
        }
    });
    ex.on_params(|a: &mut App, np: FlowParams, _| {
        info!("parameters changed: the next frame starts a new pair");
        a.logic.set_params(np, &a.name);
    });
    let (name, fqn) = (node.name().to_owned(), node.fully_qualified_name());
    ex.diagnostics(&mut node, p.diagnostics_period_s, move |a: &mut App, ctx| a.logic.diagnostics(ctx.now_ns, &name, &fqn))?;
    info!("pairs {:.3} s apart; the box is the best detection scoring {} or more", 1.0 / p.rate_hz, p.min_box_score);
    let mut app = App { logic: SmokeFlowNode::new(p, node.name()), flow: node.publisher(&names::SMOKE_FLOW)?, name: node.name().to_owned() };
    ex.run(&mut app)?;
    info!("stopping after {} estimates", app.logic.estimates());
    Ok(())
}

fn main() -> std::process::ExitCode {
    plume_runtime::run_main("smoke_flow", || run(RosNode::from_env("smoke_flow").context("smoke_flow")?))
}
