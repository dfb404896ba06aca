//! [`SmokeFlowNode`]: the node's behaviour with no DDS in it. The runtime hands it camera frames,
//! detections, the camera model, the height and the heading; it returns a `SmokeFlow` per frame
//! pair and its `/diagnostics`. Only the newest waiting frame is considered (the others count as
//! superseded), and only once `1 / rate_hz` has passed since the last frame used.
use std::collections::BTreeMap;

use plume_interfaces::diagnostic_msgs::DiagnosticStatus;
use plume_interfaces::image::to_rgb;
use plume_interfaces::plume_msgs::SmokeFlow;
use plume_interfaces::sensor_msgs::{CameraInfo, Image};
use plume_interfaces::std_msgs::Header;
use plume_interfaces::vision_msgs::Detection2DArray;
use plume_runtime::diagnostics::{kv, RateMonitor};

use crate::estimator::{on_ground, BoxPx, FlowEstimate, FlowEstimator};
use crate::params::FlowParams;
use crate::pyramid::Gray;

/// Window of the estimate rate shown in `/diagnostics`, s.
const RATE_WINDOW_S: f64 = 5.0;

fn stamp_s(h: &Header) -> f64 {
    h.stamp.as_secs_f64()
}

/// The node's state.
pub struct SmokeFlowNode {
    p: FlowParams,
    estimator: FlowEstimator,
    waiting: Option<Image>,
    camera: Option<(f64, f64)>,
    height: Option<(f64, i64)>,
    heading_deg: Option<(f64, i64)>,
    frames: u64,
    superseded: u64,
    bad_images: u64,
    estimates: u64,
    skips: BTreeMap<&'static str, u64>,
    last_skip: String,
    rate: RateMonitor,
}

impl SmokeFlowNode {
    pub fn new(p: FlowParams, name: &str) -> SmokeFlowNode {
        SmokeFlowNode {
            estimator: FlowEstimator::new(p.estimator()),
            rate: RateMonitor::new(format!("{name}: estimates"), 0.5 * p.rate_hz, 1.5 * p.rate_hz, RATE_WINDOW_S),
            p,
            waiting: None,
            camera: None,
            height: None,
            heading_deg: None,
            frames: 0,
            superseded: 0,
            bad_images: 0,
            estimates: 0,
            skips: BTreeMap::new(),
            last_skip: String::new(),
        }
    }

    /// New parameters: the estimator starts over (a new pair) with them.
    pub fn set_params(&mut self, p: FlowParams, name: &str) {
        self.rate = RateMonitor::new(format!("{name}: estimates"), 0.5 * p.rate_hz, 1.5 * p.rate_hz, RATE_WINDOW_S);
        self.estimator = FlowEstimator::new(p.estimator());
        self.p = p;
    }

    pub fn on_image(&mut self, img: Image) {
        self.frames += 1;
        if self.waiting.replace(img).is_some() {
            self.superseded += 1;
        }
    }

    /// The best-scoring detection at or above `min_box_score` with a usable box becomes the box
    /// (`Detection2DArray::best`).
    pub fn on_detections(&mut self, d: &Detection2DArray) {
        if let Some(det) = d.best(self.p.min_box_score) {
            let b = &det.bbox;
            let (cx, cy, hw, hh) = (b.center.position.x, b.center.position.y, 0.5 * b.size_x, 0.5 * b.size_y);
            self.estimator.on_box(BoxPx { x0: cx - hw, y0: cy - hh, x1: cx + hw, y1: cy + hh, stamp_s: stamp_s(&d.header) });
        }
    }

    pub fn on_camera_info(&mut self, c: &CameraInfo) {
        let (fx, fy) = (c.k[0], c.k[4]);
        if fx.is_finite() && fy.is_finite() && fx > 0.0 && fy > 0.0 {
            self.camera = Some((fx, fy));
        }
    }

    /// Height above home, m (`/mavros/global_position/rel_alt`), received at `now_ns`.
    pub fn on_height(&mut self, metres: f64, now_ns: i64) {
        if metres.is_finite() {
            self.height = Some((metres, now_ns));
        }
    }

    /// Compass heading, degrees clockwise from north (`/mavros/global_position/compass_hdg`).
    pub fn on_heading(&mut self, degrees: f64, now_ns: i64) {
        if degrees.is_finite() {
            self.heading_deg = Some((degrees, now_ns));
        }
    }

    fn fresh(&self, v: Option<(f64, i64)>, now_ns: i64) -> Option<f64> {
        v.filter(|(_, t)| (now_ns - t) as f64 * 1e-9 <= self.p.max_pose_age_s).map(|(v, _)| v)
    }

    /// The newest waiting frame, if it closes a pair: its `SmokeFlow`, or `None` (the reason
    /// is counted for `/diagnostics`).
    pub fn process(&mut self, now_ns: i64) -> Option<SmokeFlow> {
        let img = self.waiting.take()?;
        let t = stamp_s(&img.header);
        if !self.estimator.wants(t) {
            return None;
        }
        let gray = match to_rgb(&img) {
            Ok(rgb) => Gray::from_rgb8(rgb.width, rgb.height, 3 * rgb.width, &rgb.data),
            Err(e) => {
                self.bad_images += 1;
                self.last_skip = format!("bad image: {e}");
                return None;
            }
        };
        match self.estimator.on_frame(t, gray) {
            Ok(f) => {
                self.estimates += 1;
                self.rate.tick(now_ns);
                Some(self.message(img.header, &f, now_ns))
            }
            Err(s) => {
                *self.skips.entry(s.kind()).or_default() += 1;
                self.last_skip = s.to_string();
                None
            }
        }
    }

    fn message(&self, header: Header, f: &FlowEstimate, now_ns: i64) -> SmokeFlow {
        let height = self.fresh(self.height, now_ns).map(|h| h - self.p.smoke_height_m).filter(|h| *h > 0.0);
        let yaw = self.fresh(self.heading_deg, now_ns).map(|hdg| plume_frames::wrap_pi((90.0 - hdg).to_radians()));
        let (speed_mps, direction_enu) = match (height, yaw, self.camera) {
            (Some(h), Some(yaw), Some((fx, fy))) => on_ground(f.u_px_s, f.v_px_s, h, fx, fy, yaw),
            _ => (f64::NAN, f64::NAN),
        };
        SmokeFlow {
            header,
            u_px_s: f.u_px_s as f32,
            v_px_s: f.v_px_s as f32,
            speed_px_s: f.speed_px_s as f32,
            direction_image_rad: f.direction_image_rad as f32,
            speed_mps: speed_mps as f32,
            direction_enu_rad: direction_enu as f32,
            coherence: f.coherence as f32,
            sample_count: f.smoke_vectors as u32,
            background_count: f.background_vectors as u32,
            background_u_px_s: f.background_px_s[0] as f32,
            background_v_px_s: f.background_px_s[1] as f32,
            dt_s: f.dt_s as f32,
        }
    }

    pub fn estimates(&self) -> u64 {
        self.estimates
    }

    pub fn diagnostics(&mut self, now_ns: i64, name: &str, hardware_id: &str) -> Vec<DiagnosticStatus> {
        let counted: u64 = self.skips.iter().filter(|(k, _)| **k != "not_yet").map(|(_, n)| n).sum();
        let mut values = vec![
            kv("frames received", self.frames.to_string()),
            kv("frames superseded", self.superseded.to_string()),
            kv("bad images", self.bad_images.to_string()),
            kv("estimates", self.estimates.to_string()),
            kv("camera_info", if self.camera.is_some() { "yes" } else { "not yet" }),
            kv(
                "height and heading",
                if self.fresh(self.height, now_ns).is_some() && self.fresh(self.heading_deg, now_ns).is_some() { "fresh" } else { "missing or stale" },
            ),
            kv("last skip", self.last_skip.clone()),
        ];
        values.extend(self.skips.iter().map(|(k, n)| kv(&format!("skipped: {k}"), n.to_string())));
        let status = DiagnosticStatus {
            level: if self.bad_images > 0 { DiagnosticStatus::WARN } else { DiagnosticStatus::OK },
            name: format!("{name}: flow"),
            message: format!("{} estimates, {} pairs skipped", self.estimates, counted),
            hardware_id: hardware_id.to_owned(),
            values,
        };
        vec![status, self.rate.status(now_ns, hardware_id)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::{Scene, Texture};
    use plume_interfaces::builtin_interfaces::Time;
    use plume_interfaces::vision_msgs::Detection2D;
    use std::f64::consts::FRAC_PI_2;

    const S: i64 = 1_000_000_000;

    fn scene() -> Scene {
        Scene {
            width: 320,
            height: 240,
            ground: Texture::new(11, 14.0),
            smoke: Texture { seed: 5, cell_px: 18.0, octaves: 3, mean: 200.0, contrast: 50.0 },
            smoke_centre: [160.0, 120.0],
            smoke_axes: [80.0, 55.0],
            smoke_opacity: 0.95,
            ground_px: [0.0, 0.0],
            smoke_px: [0.0, -4.0],
        }
    }

    fn detections(sc: &Scene, k: u32, t_ns: i64, score: f64) -> Detection2DArray {
        let header = Header::new(Time::from_nanos(t_ns), "camera");
        let det = Detection2D::from_corners(header.clone(), "smoke".into(), score, sc.smoke_box(k).map(f64::from));
        Detection2DArray { header, detections: vec![det] }
    }

    #[test]
    fn a_nadir_view_gives_the_smokes_ground_velocity_in_enu() {
        // facing east (heading 90°): image up is east; smoke 4 px up the image per 0.1 s, 40 m up,
        // fx 400: 40 px/s · 40/400 = 4 m/s toward the east
        let sc = scene();
        let mut n = SmokeFlowNode::new(FlowParams::default(), "smoke_flow");
        let info = CameraInfo { k: [400.0, 0.0, 160.0, 0.0, 400.0, 120.0, 0.0, 0.0, 1.0], ..Default::default() };
        n.on_camera_info(&info);
        let mut out = vec![];
        for k in 0..4u32 {
            let t = k as i64 * S / 10;
            n.on_height(40.0, t);
            n.on_heading(90.0, t);
            n.on_detections(&detections(&sc, k, t, 0.8));
            n.on_image(sc.image(k, t));
            out.extend(n.process(t));
        }
        assert_eq!(out.len(), 3);
        for f in &out {
            assert!((f.direction_image_rad as f64 - FRAC_PI_2).abs() < 3f64.to_radians(), "{f:?}");
            assert!((f.speed_mps - 4.0).abs() < 0.4 && f.direction_enu_rad.abs() < 3f32.to_radians(), "{f:?}");
        }
    }

    #[test]
    fn without_height_heading_or_camera_the_ground_figures_are_nan() {
        let sc = scene();
        let mut n = SmokeFlowNode::new(FlowParams::default(), "smoke_flow");
        let mut out = vec![];
        for k in 0..2u32 {
            let t = k as i64 * S / 10;
            n.on_detections(&detections(&sc, k, t, 0.8));
            n.on_image(sc.image(k, t));
            out.extend(n.process(t));
        }
        assert_eq!(out.len(), 1);
        assert!(out[0].speed_mps.is_nan() && out[0].direction_enu_rad.is_nan() && out[0].speed_px_s > 30.0, "{:?}", out[0]);
    }

    #[test]
    fn low_scores_bad_images_and_superseded_frames_are_counted() {
        let sc = scene();
        let mut n = SmokeFlowNode::new(FlowParams::default(), "smoke_flow");
        n.on_detections(&detections(&sc, 0, 0, 0.2));
        n.on_image(sc.image(0, 0));
        assert!(n.process(0).is_none());
        n.on_image(sc.image(1, S / 20));
        n.on_image(sc.image(1, S / 10));
        assert!(n.process(S / 10).is_none(), "a box under min_box_score was used");
        let mut bad = sc.image(2, S / 5);
        bad.encoding = "yuv422".into();
        n.on_image(bad);
        assert!(n.process(S / 5).is_none());
        let d = n.diagnostics(S / 5, "smoke_flow", "/smoke_flow");
        let get = |k: &str| d[0].values.iter().find(|v| v.key == k).map(|v| v.value.clone()).unwrap_or_default();
        assert_eq!(get("frames superseded"), "1");
        assert_eq!(get("bad images"), "1");
        assert_eq!(get("skipped: no_box"), "1");
        assert!(get("last skip").contains("yuv422"), "{}", get("last skip"));
        assert_eq!(d[0].level, DiagnosticStatus::WARN);
    }
}
