//! `smoke_perception`: the perception node. Wires [`smoke_perception::node::Perception`] to
//! `camera/image_raw` in and `smoke/detections` (detect mode) or `smoke/segment` and
//! `smoke/mask` (segment mode) out, on the runtime's event loop; `mode` can be set at run time.
//! See docs/nodes.md.
use std::path::Path;

use anyhow::{bail, Context};
use log::info;
use plume_interfaces::plume_msgs::SmokeSegment;
use plume_interfaces::sensor_msgs::Image;
use plume_interfaces::vision_msgs::Detection2DArray;
use plume_runtime::{executor::WARN_EVERY, logging::Throttle, names, publish, Ctx, Delivery, Executor, Publisher, RosNode};
use smoke_perception::node::{Output, Perception};
use smoke_perception::onnx::{environment, library_path, Task, Threads, YoloModel};
use smoke_perception::params::PerceptionParams;

struct App {
    logic: Perception,
    detections: Publisher<Detection2DArray>,
    segment: Publisher<SmokeSegment>,
    mask: Publisher<Image>,
    throttle: Throttle,
}

fn load(env: &ort::environment::Environment, key: &str, path: &str, threads: Threads) -> anyhow::Result<Option<YoloModel>> {
    if path.is_empty() {
        return Ok(None);
    }
    let m = YoloModel::load(env, Path::new(path), threads).with_context(|| key.to_owned())?;
    info!("{key}: {path} ({:?}, input {}x{}, {} class(es))", m.task, m.input_w, m.input_h, m.layout.classes);
    Ok(Some(m))
}

fn run(mut node: RosNode<PerceptionParams>) -> anyhow::Result<()> {
    let p = node.params();
    let lib = library_path(&p.onnxruntime.library).context("onnxruntime.library")?;
    let env = environment(&lib).context("onnxruntime.library")?;
    let threads = Threads { intra: p.onnxruntime.intra_threads.max(1) as usize, spinning: p.onnxruntime.spinning };
    let det = load(&env, "detect.model", &p.detect.model, threads)?;
    let seg = load(&env, "segment.model", &p.segment.model, threads)?;
    if let Some(m) = &seg {
        if m.task != Task::Segment {
            bail!("segment.model {}: a detection model (one output); segment mode needs a YOLOv8 segmentation export", p.segment.model);
        }
    }
    let mut ex = Executor::<App, PerceptionParams>::new(&mut node)?;
    ex.subscribe(&mut node, &names::CAMERA_IMAGE, Delivery::Each, |a: &mut App, img: Image, _: &mut Ctx| {
        a.logic.on_image(img);
        Ok::<_, String>(())
    })?;
    ex.after_inputs(|a: &mut App, ctx| match a.logic.process(ctx.now_ns) {
        Ok(Some(Output::Detections(d))) => publish(&a.detections, d, "smoke/detections"),
        Ok(Some(Output::Segment(s, m))) => {
            publish(&a.segment, s, "smoke/segment");
            publish(&a.mask, m, "smoke/mask");
        }
        Ok(None) => {}
        Err(e) => a.throttle.warn(&format!("frame dropped: {e}")),
    });
    ex.on_params(|a: &mut App, np: PerceptionParams, _| {
        if let Some(mode) = a.logic.set_params(&np) {
            info!("mode now {mode:?}");
        }
    });
    let (name, fqn) = (node.name().to_owned(), node.fully_qualified_name());
    ex.diagnostics(&mut node, p.diagnostics_period_s, move |a: &mut App, ctx| a.logic.diagnostics(ctx.now_ns, &name, &fqn))?;
    let mut app = App {
        logic: Perception::new(&p, det, seg, node.name()),
        detections: node.publisher(&names::SMOKE_DETECTIONS)?,
        segment: node.publisher(&names::SMOKE_SEGMENT)?,
        mask: node.publisher(&names::SMOKE_MASK)?,
        throttle: Throttle::new(WARN_EVERY),
    };
    info!("mode {:?}; frames older than {} s are dropped", app.logic.mode(), p.max_age_s);
    ex.run(&mut app)?;
    info!("stopping after {} frames", app.logic.processed());
    Ok(())
}

fn main() -> std::process::ExitCode {
    plume_runtime::run_main("smoke_perception", || run(RosNode::from_env("smoke_perception").context("smoke_perception")?))
}
