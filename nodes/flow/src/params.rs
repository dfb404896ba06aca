//! The `smoke_flow` node's parameters (`params/smoke_flow.yaml`; all settable at run time).
use plume_runtime::{NodeParams, ParamSpec};
use serde::{Deserialize, Serialize};

use crate::estimator::EstimatorParams;
use crate::lk::LkParams;
use crate::separate::SplitParams;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlowParams {
    pub rate_hz: f64,
    pub max_pair_gap_s: f64,
    pub max_box_age_s: f64,
    /// Detections under this score are not used as the box.
    pub min_box_score: f64,
    pub min_box_fraction: f64,
    pub ring_fraction: f64,
    pub grid_px: f64,
    pub max_points: i64,
    pub pyramid_levels: i64,
    pub window_radius_px: i64,
    pub min_eigen: f64,
    pub max_fb_error_px: f64,
    pub min_separation_px: f64,
    pub min_background_vectors: i64,
    pub min_smoke_vectors: i64,
    /// Height of the smoke above the ground, m: the ground speed divides by the camera's height
    /// above the smoke (`rel_alt` − this).
    pub smoke_height_m: f64,
    /// Height and heading older than this are not used for the m/s and ENU figures, s.
    pub max_pose_age_s: f64,
    pub diagnostics_period_s: f64,
}

impl Default for FlowParams {
    fn default() -> FlowParams {
        let e = EstimatorParams::default();
        FlowParams {
            rate_hz: e.rate_hz,
            max_pair_gap_s: e.max_pair_gap_s,
            max_box_age_s: e.max_box_age_s,
            min_box_score: 0.4,
            min_box_fraction: e.min_box_fraction,
            ring_fraction: e.ring_fraction,
            grid_px: e.grid_px,
            max_points: e.max_points as i64,
            pyramid_levels: e.pyramid_levels as i64,
            window_radius_px: e.lk.window_radius as i64,
            min_eigen: e.lk.min_eigen as f64,
            max_fb_error_px: e.lk.max_fb_error_px as f64,
            min_separation_px: e.split.min_separation_px as f64,
            min_background_vectors: e.split.min_background_vectors as i64,
            min_smoke_vectors: e.split.min_smoke_vectors as i64,
            smoke_height_m: 0.0,
            max_pose_age_s: 1.0,
            diagnostics_period_s: 1.0,
        }
    }
}

impl FlowParams {
    pub fn estimator(&self) -> EstimatorParams {
        let d = EstimatorParams::default();
        EstimatorParams {
            rate_hz: self.rate_hz,
            max_pair_gap_s: self.max_pair_gap_s,
            max_box_age_s: self.max_box_age_s,
            min_box_fraction: self.min_box_fraction,
            ring_fraction: self.ring_fraction,
            grid_px: self.grid_px,
            max_points: self.max_points as usize,
            pyramid_levels: self.pyramid_levels as usize,
            lk: LkParams {
                window_radius: self.window_radius_px as usize,
                min_eigen: self.min_eigen as f32,
                max_fb_error_px: self.max_fb_error_px as f32,
                ..d.lk
            },
            split: SplitParams {
                min_separation_px: self.min_separation_px as f32,
                min_background_vectors: self.min_background_vectors as usize,
                min_smoke_vectors: self.min_smoke_vectors as usize,
            },
        }
    }
}

impl NodeParams for FlowParams {
    fn specs() -> Vec<ParamSpec> {
        vec![
            ParamSpec::new("rate_hz", "frame pairs per second: frames are paired 1/rate_hz apart").double_range(0.5, 60.0),
            ParamSpec::new("max_pair_gap_s", "two frames further apart than this are not a pair").double_range(0.01, 10.0),
            ParamSpec::new("max_box_age_s", "a detection box older than this (by stamp) is stale").double_range(0.01, 10.0),
            ParamSpec::new("min_box_score", "detections under this score are not used").double_range(0.0, 1.0),
            ParamSpec::new("min_box_fraction", "skip a box under this fraction of the image in either axis").double_range(0.0, 1.0),
            ParamSpec::new("ring_fraction", "width of the ring around the box where the ground is measured, fraction of the box").double_range(0.0, 2.0),
            ParamSpec::new("grid_px", "spacing of the tracked points, px (widened to keep max_points)").double_range(2.0, 200.0),
            ParamSpec::new("max_points", "most points tracked in the box, and in the ring").integer_range(16, 10_000),
            ParamSpec::new("pyramid_levels", "Lucas-Kanade pyramid levels").integer_range(1, 6),
            ParamSpec::new("window_radius_px", "half the Lucas-Kanade window's side, px").integer_range(2, 30),
            ParamSpec::new("min_eigen", "least texture a window needs (smaller structure-tensor eigenvalue per px)").double_range(0.0, 10_000.0),
            ParamSpec::new("max_fb_error_px", "forward-backward check: a point must come back within this, px").double_range(0.01, 20.0),
            ParamSpec::new("min_separation_px", "two motions closer than this, px per pair, are one").double_range(0.0, 50.0),
            ParamSpec::new("min_background_vectors", "fewer ring vectors: the camera is taken as still").integer_range(1, 10_000),
            ParamSpec::new("min_smoke_vectors", "fewer smoke vectors: no estimate").integer_range(1, 10_000),
            ParamSpec::new("smoke_height_m", "height of the smoke above the ground, m (ground speed uses rel_alt minus this)").double_range(0.0, 1000.0),
            ParamSpec::new("max_pose_age_s", "rel_alt and compass_hdg older than this are not used").double_range(0.01, 60.0),
            ParamSpec::new("diagnostics_period_s", "/diagnostics period").double_range(0.1, 60.0).read_only(),
        ]
    }
}
