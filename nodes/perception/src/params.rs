//! The `smoke_perception` node's parameters. `mode` can be set at run time (the supervisor
//! switches between detection from above and segmentation inside the plume); the rest are read
//! at start-up.
use plume_runtime::{NodeParams, ParamSpec};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OnnxRuntimeParams {
    /// libonnxruntime.so path; "" = `ORT_DYLIB_PATH`.
    pub library: String,
    /// Intra-op threads per model (the benchmark's one core: 1).
    pub intra_threads: i64,
    /// Let idle ONNX Runtime workers spin.
    pub spinning: bool,
}

impl Default for OnnxRuntimeParams {
    fn default() -> Self {
        OnnxRuntimeParams { library: String::new(), intra_threads: 1, spinning: false }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelParams {
    /// An ultralytics YOLOv8 ONNX export; "" = this mode is unavailable.
    pub model: String,
    pub confidence: f64,
    pub iou: f64,
    pub max_detections: i64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SegmentParams {
    pub model: String,
    pub confidence: f64,
    pub iou: f64,
    pub max_detections: i64,
    /// Segments smaller than this (px of the camera image) do not count (DESIGN §4: ~200).
    pub min_area_px: i64,
    /// Side of `smoke/mask` (DESIGN §3: 320).
    pub mask_side: i64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PerceptionParams {
    /// `detect`, `segment` or `off`.
    pub mode: String,
    /// Frames older than this (s, by their stamp) are dropped (DESIGN §4: 0.5).
    pub max_age_s: f64,
    pub onnxruntime: OnnxRuntimeParams,
    pub detect: ModelParams,
    pub segment: SegmentParams,
    pub diagnostics_period_s: f64,
}

impl Default for ModelParams {
    fn default() -> Self {
        ModelParams { model: String::new(), confidence: 0.4, iou: 0.45, max_detections: 100 }
    }
}

impl Default for SegmentParams {
    fn default() -> Self {
        SegmentParams { model: String::new(), confidence: 0.25, iou: 0.7, max_detections: 100, min_area_px: 200, mask_side: 320 }
    }
}

impl Default for PerceptionParams {
    fn default() -> Self {
        PerceptionParams {
            mode: "off".into(),
            max_age_s: 0.5,
            onnxruntime: OnnxRuntimeParams::default(),
            detect: ModelParams::default(),
            segment: SegmentParams::default(),
            diagnostics_period_s: 1.0,
        }
    }
}

/// What the node does with a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Detect,
    Segment,
    Off,
}

impl Mode {
    pub fn parse(s: &str) -> Option<Mode> {
        match s {
            "detect" => Some(Mode::Detect),
            "segment" => Some(Mode::Segment),
            "off" => Some(Mode::Off),
            _ => None,
        }
    }
}

impl PerceptionParams {
    pub fn mode(&self) -> Mode {
        Mode::parse(&self.mode).unwrap_or(Mode::Off)
    }
}

impl NodeParams for PerceptionParams {
    /// `mode`, the thresholds and `max_age_s` can be changed in flight (from the next frame); the
    /// models, ONNX Runtime's settings and the mask size cannot.
    fn specs() -> Vec<ParamSpec> {
        vec![
            ParamSpec::new("mode", "detect (boxes, from above), segment (masks, inside the plume) or off; settable at run time"),
            ParamSpec::new("max_age_s", "frames older than this (by stamp) are dropped").double_range(0.01, 60.0),
            ParamSpec::new("onnxruntime.library", "libonnxruntime.so path (empty: ORT_DYLIB_PATH)").read_only(),
            ParamSpec::new("onnxruntime.intra_threads", "ONNX Runtime threads per model").integer_range(1, 64).read_only(),
            ParamSpec::new("onnxruntime.spinning", "let idle ONNX Runtime threads spin").read_only(),
            ParamSpec::new("detect.model", "YOLOv8 detection ONNX export (empty: no detect mode)").read_only(),
            ParamSpec::new("detect.confidence", "minimum score").double_range(0.0, 1.0),
            ParamSpec::new("detect.iou", "NMS IoU threshold").double_range(0.0, 1.0),
            ParamSpec::new("detect.max_detections", "boxes kept at most").integer_range(1, 1000),
            ParamSpec::new("segment.model", "YOLOv8 segmentation ONNX export (empty: no segment mode)").read_only(),
            ParamSpec::new("segment.confidence", "minimum score").double_range(0.0, 1.0),
            ParamSpec::new("segment.iou", "NMS IoU threshold").double_range(0.0, 1.0),
            ParamSpec::new("segment.max_detections", "instances kept at most").integer_range(1, 1000),
            ParamSpec::new("segment.min_area_px", "smallest segment that counts, px").integer_range(0, 100_000_000),
            ParamSpec::new("segment.mask_side", "side of smoke/mask, px").integer_range(8, 4096).read_only(),
            ParamSpec::new("diagnostics_period_s", "/diagnostics period").double_range(0.1, 60.0).read_only(),
        ]
    }

    fn validate(&self) -> Result<(), (String, String)> {
        match Mode::parse(&self.mode) {
            None => Err(("mode".into(), format!("expected detect, segment or off, got '{}'", self.mode))),
            Some(Mode::Detect) if self.detect.model.is_empty() && self.segment.model.is_empty() => {
                Err(("mode".into(), "detect needs detect.model (or a segment.model, whose boxes serve)".into()))
            }
            Some(Mode::Segment) if self.segment.model.is_empty() => Err(("mode".into(), "segment needs segment.model".into())),
            _ => Ok(()),
        }
    }
}
