//! [`Perception`]: the node's behaviour with no DDS in it — which camera frame is processed,
//! with which model, and what comes out. The runtime calls its handlers; tests call them with
//! scripted event streams.
//!
//! Admission: frames are taken as they arrive ([`Perception::on_image`]); only the newest waiting
//! one is processed ([`Perception::process`], called once the waiting frames are taken), the
//! others count as superseded. A frame older than `max_age_s` by its stamp is dropped as stale.
//! `mode` picks the model: `detect` (the detection model, or the segmentation model's boxes when
//! there is no detection model), `segment`, or `off`.
use std::collections::VecDeque;

use plume_interfaces::diagnostic_msgs::DiagnosticStatus;
use plume_interfaces::plume_msgs::SmokeSegment;
use plume_interfaces::sensor_msgs::Image;
use plume_interfaces::vision_msgs::Detection2DArray;
use plume_runtime::diagnostics::{kv, RateMonitor};

use crate::decode::DecodeParams;
use crate::onnx::YoloModel;
use crate::params::{Mode, PerceptionParams};
use crate::pipeline::{detect_frame, segment_frame, FrameError, Timings};

/// Frames whose stage timings make up the `/diagnostics` medians.
const TIMING_WINDOW: usize = 100;
/// Window of the processed-frame rate shown in `/diagnostics`, s.
const RATE_WINDOW_S: f64 = 5.0;

/// What one processed frame gives.
#[derive(Debug, Clone, PartialEq)]
pub enum Output {
    /// `smoke/detections`.
    Detections(Detection2DArray),
    /// `smoke/segment` and `smoke/mask`.
    Segment(SmokeSegment, Image),
}

/// The thresholds and sizes that decide what a frame gives.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Settings {
    mode: Mode,
    detect: DecodeParams,
    segment: DecodeParams,
    min_area_px: usize,
    mask_side: usize,
    max_age_ns: i64,
}

impl Settings {
    fn from(p: &PerceptionParams) -> Settings {
        let d = |confidence: f64, iou: f64, max: i64| DecodeParams { confidence: confidence as f32, iou: iou as f32, max_detections: max.max(1) as usize };
        Settings {
            mode: p.mode(),
            detect: d(p.detect.confidence, p.detect.iou, p.detect.max_detections),
            segment: d(p.segment.confidence, p.segment.iou, p.segment.max_detections),
            min_area_px: p.segment.min_area_px.max(0) as usize,
            mask_side: p.segment.mask_side.max(1) as usize,
            max_age_ns: (p.max_age_s * 1e9) as i64,
        }
    }
}

#[derive(Debug, Default)]
struct Stats {
    received: u64,
    processed: u64,
    superseded: u64,
    stale: u64,
    bad_images: u64,
    failures: u64,
    last_error: String,
    timings: VecDeque<Timings>,
}

impl Stats {
    fn median(&self, f: impl Fn(&Timings) -> f64) -> f64 {
        let mut v: Vec<f64> = self.timings.iter().map(f).collect();
        if v.is_empty() {
            return f64::NAN;
        }
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    }
}

/// The perception node's state between events.
pub struct Perception {
    detect_model: Option<YoloModel>,
    segment_model: Option<YoloModel>,
    settings: Settings,
    pending: Option<Image>,
    stats: Stats,
    rate: RateMonitor,
}

impl Perception {
    /// `name` is the node's name (for its `/diagnostics` status names).
    pub fn new(p: &PerceptionParams, detect_model: Option<YoloModel>, segment_model: Option<YoloModel>, name: &str) -> Perception {
        Perception {
            detect_model,
            segment_model,
            settings: Settings::from(p),
            pending: None,
            stats: Stats::default(),
            rate: RateMonitor::new(format!("{name}: processed frames"), 0.0, f64::INFINITY, RATE_WINDOW_S),
        }
    }

    pub fn mode(&self) -> Mode {
        self.settings.mode
    }

    /// New parameters (from `set_parameters`); returns the new mode if it changed.
    pub fn set_params(&mut self, p: &PerceptionParams) -> Option<Mode> {
        let old = self.settings.mode;
        self.settings = Settings::from(p);
        (self.settings.mode != old).then_some(self.settings.mode)
    }

    /// A `camera/image_raw` frame: held until [`Perception::process`]; a frame still held is
    /// superseded by it.
    pub fn on_image(&mut self, img: Image) {
        self.stats.received += 1;
        if self.pending.replace(img).is_some() {
            self.stats.superseded += 1;
        }
    }

    /// Processes the frame held, if any, at `now_ns`: `Ok(None)` when there was none, it was
    /// stale, or the mode is off.
    pub fn process(&mut self, now_ns: i64) -> Result<Option<Output>, FrameError> {
        let Some(img) = self.pending.take() else { return Ok(None) };
        if now_ns - img.header.stamp.as_nanos() > self.settings.max_age_ns {
            self.stats.stale += 1;
            return Ok(None);
        }
        let s = self.settings;
        let r = match s.mode {
            Mode::Off => return Ok(None),
            Mode::Detect => match self.detect_model.as_mut().or(self.segment_model.as_mut()) {
                Some(m) => detect_frame(m, &img, s.detect).map(|(d, t)| (Output::Detections(d), t)),
                None => Err(FrameError::NoModel(s.mode)),
            },
            Mode::Segment => match self.segment_model.as_mut() {
                Some(m) => segment_frame(m, &img, s.segment, s.min_area_px, s.mask_side).map(|(seg, mask, t)| (Output::Segment(seg, mask), t)),
                None => Err(FrameError::NoModel(s.mode)),
            },
        };
        match r {
            Ok((out, t)) => {
                self.stats.processed += 1;
                self.stats.timings.push_back(t);
                if self.stats.timings.len() > TIMING_WINDOW {
                    self.stats.timings.pop_front();
                }
                self.rate.tick(now_ns);
                Ok(Some(out))
            }
            Err(e) => {
                match e {
                    FrameError::Image(_) => self.stats.bad_images += 1,
                    _ => self.stats.failures += 1,
                }
                self.stats.last_error = e.to_string();
                Err(e)
            }
        }
    }

    pub fn processed(&self) -> u64 {
        self.stats.processed
    }

    /// The node's `/diagnostics` statuses at `now_ns`.
    pub fn diagnostics(&mut self, now_ns: i64, name: &str, hardware_id: &str) -> Vec<DiagnosticStatus> {
        let st = &self.stats;
        let mode = self.settings.mode;
        let problems = st.bad_images + st.failures;
        let status = DiagnosticStatus {
            level: if problems > 0 { DiagnosticStatus::WARN } else { DiagnosticStatus::OK },
            name: format!("{name}: pipeline"),
            message: format!("mode {mode:?}, {} frames processed", st.processed),
            hardware_id: hardware_id.to_owned(),
            values: vec![
                kv("mode", format!("{mode:?}").to_lowercase()),
                kv("frames received", st.received.to_string()),
                kv("frames processed", st.processed.to_string()),
                kv("frames superseded", st.superseded.to_string()),
                kv("frames stale", st.stale.to_string()),
                kv("bad images", st.bad_images.to_string()),
                kv("failures", st.failures.to_string()),
                kv("last error", st.last_error.clone()),
                kv("pre-processing p50 (ms)", format!("{:.2}", st.median(|t| t.pre_ms))),
                kv("inference p50 (ms)", format!("{:.2}", st.median(|t| t.infer_ms))),
                kv("post-processing p50 (ms)", format!("{:.2}", st.median(|t| t.post_ms))),
            ],
        };
        vec![status, self.rate.status(now_ns, hardware_id)]
    }
}

#[cfg(test)]
mod tests {
    use plume_interfaces::builtin_interfaces::Time;
    use plume_interfaces::std_msgs::Header;

    use super::*;

    const MS: i64 = 1_000_000;

    fn frame(t_ns: i64) -> Image {
        Image {
            header: Header::new(Time::from_nanos(t_ns), "camera"),
            height: 2,
            width: 2,
            encoding: "rgb8".into(),
            step: 6,
            data: vec![0; 12],
            ..Default::default()
        }
    }

    fn params(mode: &str) -> PerceptionParams {
        PerceptionParams { mode: mode.into(), ..PerceptionParams::default() }
    }

    fn value(p: &mut Perception, key: &str) -> String {
        p.diagnostics(0, "p", "/p")[0].values.iter().find(|v| v.key == key).map(|v| v.value.clone()).unwrap()
    }

    /// A scripted stream: batches of frames that arrive together (stamp, arrival time), each
    /// batch followed by one `process` at the arrival time.
    fn run(p: &mut Perception, batches: &[(&[i64], i64)]) -> Vec<Result<Option<Output>, String>> {
        batches
            .iter()
            .map(|(stamps, now)| {
                for &s in *stamps {
                    p.on_image(frame(s));
                }
                p.process(*now).map_err(|e| e.to_string())
            })
            .collect()
    }

    #[test]
    fn only_the_newest_waiting_frame_is_processed_and_stale_ones_are_dropped() {
        let mut p = Perception::new(&params("detect"), None, None, "p");
        let out = run(&mut p, &[(&[0, 33 * MS, 66 * MS], 70 * MS), (&[100 * MS], 700 * MS), (&[], 710 * MS)]);
        // The newest of the first batch reached the models (there are none: NoModel); the second
        // batch's frame is 600 ms old (> max_age_s 0.5 s) and dropped; nothing is held after.
        assert!(out[0].as_ref().is_err_and(|e| e.contains("has no model")), "{out:?}");
        assert_eq!(out[1], Ok(None));
        assert_eq!(out[2], Ok(None));
        assert_eq!(value(&mut p, "frames received"), "4");
        assert_eq!(value(&mut p, "frames superseded"), "2");
        assert_eq!(value(&mut p, "frames stale"), "1");
        assert_eq!(value(&mut p, "failures"), "1");
    }

    #[test]
    fn thresholds_set_at_run_time_apply_to_the_next_frame() {
        let mut p = Perception::new(&params("detect"), None, None, "p");
        // 300 ms old: within max_age_s (0.5 s), so it reaches the (missing) model.
        assert!(run(&mut p, &[(&[0], 300 * MS)])[0].is_err());
        let mut np = params("detect");
        np.max_age_s = 0.1;
        assert_eq!(p.set_params(&np), None, "the mode did not change");
        assert_eq!(run(&mut p, &[(&[MS], 301 * MS)]), vec![Ok(None)]);
        assert_eq!(value(&mut p, "frames stale"), "1");
    }

    #[test]
    fn mode_off_processes_nothing_and_a_mode_change_takes_effect_on_the_next_frame() {
        let mut p = Perception::new(&params("off"), None, None, "p");
        assert_eq!(run(&mut p, &[(&[0], MS)]), vec![Ok(None)]);
        assert_eq!(p.set_params(&params("segment")), Some(Mode::Segment));
        assert_eq!(p.set_params(&params("segment")), None);
        let out = run(&mut p, &[(&[10 * MS], 11 * MS)]);
        assert!(out[0].as_ref().is_err_and(|e| e.contains("Segment")), "{out:?}");
        assert_eq!(value(&mut p, "mode"), "segment");
    }
}
