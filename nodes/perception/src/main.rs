//! `smoke_perception`: the perception node. Takes the newest `camera/image_raw` frame, drops it
//! when older than `max_age_s`, and in `detect` mode publishes `smoke/detections`, in `segment`
//! mode `smoke/segment` and `smoke/mask`; `mode` can be set at run time. See docs/nodes.md.
use std::collections::VecDeque;
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{bail, Context};
use log::{info, warn};
use plume_interfaces::diagnostic_msgs::DiagnosticStatus;
use plume_interfaces::plume_msgs::SmokeSegment;
use plume_interfaces::sensor_msgs::Image;
use plume_interfaces::vision_msgs::Detection2DArray;
use plume_runtime::{diagnostics, names, RosNode};
use smoke_perception::decode::DecodeParams;
use smoke_perception::params::{Mode, PerceptionParams};
use smoke_perception::pipeline::{detect_frame, segment_frame, FrameError, Timings};
use smoke_perception::runtime::{environment, library_path, Task, Threads, YoloModel};

/// Pause when no frame is waiting.
const IDLE_SLEEP: Duration = Duration::from_millis(2);
/// Frames whose stage timings make up the /diagnostics medians.
const TIMING_WINDOW: usize = 100;
/// Minimum time between two warnings about bad frames.
const WARN_EVERY: Duration = Duration::from_secs(5);

#[derive(Default)]
struct Stats {
    received: u64,
    processed: u64,
    superseded: u64,
    stale: u64,
    bad_images: u64,
    failures: u64,
    last_error: String,
    timings: VecDeque<Timings>,
    last_warn: Option<Instant>,
    suppressed: u64,
}

impl Stats {
    fn error(&mut self, e: &FrameError) {
        match e {
            FrameError::Image(_) => self.bad_images += 1,
            _ => self.failures += 1,
        }
        self.last_error = e.to_string();
        if self.last_warn.is_some_and(|t| t.elapsed() < WARN_EVERY) {
            self.suppressed += 1;
            return;
        }
        warn!("frame dropped: {e} ({} more since the last warning)", self.suppressed);
        self.last_warn = Some(Instant::now());
        self.suppressed = 0;
    }

    fn timing(&mut self, t: Timings) {
        self.processed += 1;
        self.timings.push_back(t);
        if self.timings.len() > TIMING_WINDOW {
            self.timings.pop_front();
        }
    }

    fn median(&self, f: impl Fn(&Timings) -> f64) -> f64 {
        let mut v: Vec<f64> = self.timings.iter().map(f).collect();
        if v.is_empty() {
            return f64::NAN;
        }
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    }
}

fn load(env: &ort::environment::Environment, key: &str, path: &str, threads: Threads) -> anyhow::Result<Option<YoloModel>> {
    if path.is_empty() {
        return Ok(None);
    }
    let m = YoloModel::load(env, Path::new(path), threads).with_context(|| key.to_owned())?;
    info!("{key}: {path} ({:?}, input {}x{}, {} class(es))", m.task, m.input_w, m.input_h, m.layout.classes);
    Ok(Some(m))
}

fn decode_params(confidence: f64, iou: f64, max_detections: i64) -> DecodeParams {
    DecodeParams { confidence: confidence as f32, iou: iou as f32, max_detections: max_detections.max(1) as usize }
}

fn run(mut node: RosNode<PerceptionParams>) -> anyhow::Result<()> {
    let p = node.params();
    let lib = library_path(&p.onnxruntime.library).context("onnxruntime.library")?;
    let env = environment(&lib).context("onnxruntime.library")?;
    let threads = Threads { intra: p.onnxruntime.intra_threads.max(1) as usize, spinning: p.onnxruntime.spinning };
    let mut det = load(&env, "detect.model", &p.detect.model, threads)?;
    let mut seg = load(&env, "segment.model", &p.segment.model, threads)?;
    if let Some(m) = &seg {
        if m.task != Task::Segment {
            bail!("segment.model {}: a detection model (one output); segment mode needs a YOLOv8 segmentation export", p.segment.model);
        }
    }
    let images = node.subscription::<Image>(&names::CAMERA_IMAGE)?;
    let det_pub = node.publisher::<Detection2DArray>(&names::SMOKE_DETECTIONS)?;
    let seg_pub = node.publisher::<SmokeSegment>(&names::SMOKE_SEGMENT)?;
    let mask_pub = node.publisher::<Image>(&names::SMOKE_MASK)?;
    let diag = node.diagnostics_publisher()?;
    let fqn = node.fully_qualified_name();
    let det_params = decode_params(p.detect.confidence, p.detect.iou, p.detect.max_detections);
    let seg_params = decode_params(p.segment.confidence, p.segment.iou, p.segment.max_detections);
    let (min_area, side) = (p.segment.min_area_px.max(0) as usize, p.segment.mask_side.max(1) as usize);
    let max_age_ns = (p.max_age_s * 1e9) as i64;
    let mut mode = p.mode();
    info!("mode {mode:?}; frames older than {} s are dropped", p.max_age_s);
    let mut stats = Stats::default();
    let period = Duration::from_secs_f64(p.diagnostics_period_s);
    let mut next_diag = Instant::now() + period;
    let mut rate = diagnostics::RateMonitor::new(format!("{}: processed frames", node.name()), 0.0, f64::INFINITY, 5.0);
    while !node.is_shutdown() {
        if let Some(np) = node.params_changed() {
            if np.mode() != mode {
                mode = np.mode();
                info!("mode now {mode:?}");
            }
        }
        let mut newest = None;
        loop {
            match images.take() {
                Ok(Some((img, _))) => {
                    stats.received += 1;
                    if newest.replace(img).is_some() {
                        stats.superseded += 1;
                    }
                }
                Ok(None) => break,
                Err(e) => {
                    stats.bad_images += 1;
                    stats.last_error = format!("undecodable camera/image_raw message: {e:?}");
                    warn!("{}", stats.last_error);
                }
            }
        }
        let now_ns = node.clock().now_nanos();
        if let Some(img) = newest {
            let age_ns = now_ns - img.header.stamp.as_nanos();
            if age_ns > max_age_ns {
                stats.stale += 1;
            } else {
                let r = match mode {
                    Mode::Off => Ok(None),
                    Mode::Detect => match det.as_mut().or(seg.as_mut()) {
                        Some(m) => detect_frame(m, &img, det_params).map(|(d, t)| {
                            if let Err(e) = det_pub.publish(d) {
                                warn!("publish smoke/detections: {e:?}");
                            }
                            Some(t)
                        }),
                        None => Err(FrameError::NoModel(mode)),
                    },
                    Mode::Segment => match seg.as_mut() {
                        Some(m) => segment_frame(m, &img, seg_params, min_area, side).map(|(s, k, t)| {
                            if let Err(e) = seg_pub.publish(s) {
                                warn!("publish smoke/segment: {e:?}");
                            }
                            if let Err(e) = mask_pub.publish(k) {
                                warn!("publish smoke/mask: {e:?}");
                            }
                            Some(t)
                        }),
                        None => Err(FrameError::NoModel(mode)),
                    },
                };
                match r {
                    Ok(Some(t)) => {
                        stats.timing(t);
                        rate.tick(now_ns);
                    }
                    Ok(None) => {}
                    Err(e) => stats.error(&e),
                }
            }
        } else {
            node.sleep(IDLE_SLEEP);
        }
        if Instant::now() >= next_diag {
            next_diag += period;
            let problems = stats.bad_images + stats.failures;
            let status = DiagnosticStatus {
                level: if problems > 0 { DiagnosticStatus::WARN } else { DiagnosticStatus::OK },
                name: format!("{}: pipeline", node.name()),
                message: format!("mode {mode:?}, {} frames processed", stats.processed),
                hardware_id: fqn.clone(),
                values: vec![
                    diagnostics::kv("mode", format!("{mode:?}").to_lowercase()),
                    diagnostics::kv("frames received", stats.received.to_string()),
                    diagnostics::kv("frames processed", stats.processed.to_string()),
                    diagnostics::kv("frames superseded", stats.superseded.to_string()),
                    diagnostics::kv("frames stale", stats.stale.to_string()),
                    diagnostics::kv("bad images", stats.bad_images.to_string()),
                    diagnostics::kv("failures", stats.failures.to_string()),
                    diagnostics::kv("last error", stats.last_error.clone()),
                    diagnostics::kv("pre-processing p50 (ms)", format!("{:.2}", stats.median(|t| t.pre_ms))),
                    diagnostics::kv("inference p50 (ms)", format!("{:.2}", stats.median(|t| t.infer_ms))),
                    diagnostics::kv("post-processing p50 (ms)", format!("{:.2}", stats.median(|t| t.post_ms))),
                ],
            };
            let statuses = vec![status, rate.status(now_ns, &fqn)];
            if let Err(e) = diag.publish(diagnostics::array(node.clock().now(), statuses)) {
                warn!("publish /diagnostics: {e:?}");
            }
        }
    }
    info!("stopping after {} frames", stats.processed);
    Ok(())
}

fn main() -> std::process::ExitCode {
    plume_runtime::run_main("smoke_perception", || run(RosNode::from_env("smoke_perception").context("smoke_perception")?))
}
