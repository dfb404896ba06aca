//! The node's logic: frames and detection boxes in, the smoke's flow out, one estimate per pair
//! of frames `1 / rate_hz` apart. No DDS here; the clock is the messages' stamps.
use crate::lk::{displacements, LkParams};
use crate::pyramid::{Gray, Pyramid};
use crate::separate::{split, SplitError, SplitParams, Vector};

/// How the estimator samples and when it skips a pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorParams {
    /// Pairs per second: a frame is used once `1 / rate_hz` has passed since the last one used,
    /// so the displacement grows to a few pixels (smoke at 4.5 m/s seen from 45 m moves ~1.4 px
    /// between 30 Hz frames, ~4 px in 0.1 s).
    pub rate_hz: f64,
    /// Two frames further apart than this are not a pair (a gap in the stream), s.
    pub max_pair_gap_s: f64,
    /// A box older than this at the frame's stamp is stale, s.
    pub max_box_age_s: f64,
    /// A box under this fraction of the image's width or height is skipped (too few pixels
    /// for a flow that means anything).
    pub min_box_fraction: f64,
    /// The ring around the box where the background is measured, as a fraction of the box's
    /// size on each side.
    pub ring_fraction: f64,
    /// Grid spacing of the tracked points, px; widened so that the box and the ring each hold at
    /// most `max_points`.
    pub grid_px: f64,
    pub max_points: usize,
    pub pyramid_levels: usize,
    pub lk: LkParams,
    pub split: SplitParams,
}

impl Default for EstimatorParams {
    fn default() -> EstimatorParams {
        EstimatorParams {
            rate_hz: 10.0,
            max_pair_gap_s: 0.5,
            max_box_age_s: 0.5,
            min_box_fraction: 0.10,
            ring_fraction: 0.25,
            grid_px: 8.0,
            max_points: 400,
            pyramid_levels: 3,
            lk: LkParams::default(),
            split: SplitParams::default(),
        }
    }
}

/// A detection box in image pixels: corners x0 < x1, y0 < y1, and its stamp, s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxPx {
    pub x0: f64,
    pub y0: f64,
    pub x1: f64,
    pub y1: f64,
    pub stamp_s: f64,
}

/// The smoke's flow over one pair of frames, in the image (x right, y down).
#[derive(Debug, Clone, PartialEq)]
pub struct FlowEstimate {
    pub stamp_s: f64,
    pub dt_s: f64,
    pub u_px_s: f64,
    pub v_px_s: f64,
    pub speed_px_s: f64,
    /// atan2(−v, u): 0 to the image's right, +π/2 up the image (counter-clockwise as seen, the
    /// `SmokeFlow` message's convention).
    pub direction_image_rad: f64,
    pub coherence: f64,
    pub smoke_vectors: usize,
    pub background_vectors: usize,
    /// The ground's own motion in the image (the camera's drift), px/s.
    pub background_px_s: [f64; 2],
}

/// Why a frame gave no estimate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Skip {
    #[error("waiting for {0:.3} s more before the next pair")]
    NotYet(f64),
    #[error("first frame, or the first after a gap: nothing to pair with")]
    NoPrevious,
    #[error("frames {0:.2} s apart: more than max_pair_gap_s")]
    Gap(f64),
    #[error("frame of {got_w}x{got_h} after one of {w}x{h}")]
    SizeChanged { w: usize, h: usize, got_w: usize, got_h: usize },
    #[error("no detection box yet")]
    NoBox,
    #[error("the detection box is {0:.2} s old: more than max_box_age_s")]
    StaleBox(f64),
    #[error("the box is {w:.0}x{h:.0} px, under min_box_fraction of the image in one axis")]
    SmallBox { w: f64, h: f64 },
    #[error(transparent)]
    Split(#[from] SplitError),
}

impl Skip {
    /// A short name per kind, for counting in diagnostics.
    pub fn kind(&self) -> &'static str {
        match self {
            Skip::NotYet(_) => "not_yet",
            Skip::NoPrevious => "no_previous",
            Skip::Gap(_) => "gap",
            Skip::SizeChanged { .. } => "size_changed",
            Skip::NoBox => "no_box",
            Skip::StaleBox(_) => "stale_box",
            Skip::SmallBox { .. } => "small_box",
            Skip::Split(SplitError::TooFewSmokeVectors { .. }) => "too_few_vectors",
            Skip::Split(SplitError::NoMotionAgainstBackground { .. }) => "no_motion",
        }
    }
}

/// Grid points of the rectangle [x0, x1) x [y0, y1) at `spacing`, centred in it, minus those in
/// `hole` (if any).
fn grid(r: [f64; 4], spacing: f64, hole: Option<[f64; 4]>) -> Vec<[f32; 2]> {
    let (w, h) = (r[2] - r[0], r[3] - r[1]);
    if w <= 0.0 || h <= 0.0 {
        return vec![];
    }
    let (nx, ny) = ((w / spacing).floor().max(1.0) as usize, (h / spacing).floor().max(1.0) as usize);
    let (ox, oy) = (r[0] + 0.5 * (w - (nx - 1) as f64 * spacing), r[1] + 0.5 * (h - (ny - 1) as f64 * spacing));
    let mut out = Vec::with_capacity(nx * ny);
    for j in 0..ny {
        for i in 0..nx {
            let (x, y) = (ox + i as f64 * spacing, oy + j as f64 * spacing);
            if hole.is_some_and(|b| x >= b[0] && x < b[2] && y >= b[1] && y < b[3]) {
                continue;
            }
            out.push([x as f32, y as f32]);
        }
    }
    out
}

/// A spacing no finer than `min_px` that puts at most `max_points` on `area_px2`.
fn spacing_for(area_px2: f64, min_px: f64, max_points: usize) -> f64 {
    min_px.max((area_px2 / max_points.max(1) as f64).sqrt())
}

/// Frames in, estimates out.
pub struct FlowEstimator {
    params: EstimatorParams,
    previous: Option<(f64, Pyramid)>,
    last_box: Option<BoxPx>,
}

impl FlowEstimator {
    pub fn new(params: EstimatorParams) -> FlowEstimator {
        FlowEstimator { params, previous: None, last_box: None }
    }

    pub fn params(&self) -> &EstimatorParams {
        &self.params
    }

    /// The newest box (a detection of the frame it came from).
    pub fn on_box(&mut self, b: BoxPx) {
        if self.last_box.is_none_or(|old| b.stamp_s >= old.stamp_s) {
            self.last_box = Some(b);
        }
    }

    /// Forgets the frame to pair with (after a mode change, say).
    pub fn reset(&mut self) {
        self.previous = None;
        self.last_box = None;
    }

    /// Whether a frame at `stamp_s` would be used (so a caller can skip converting it).
    pub fn wants(&self, stamp_s: f64) -> bool {
        self.previous.as_ref().is_none_or(|(t, _)| stamp_s - t >= 1.0 / self.params.rate_hz - 1e-6 || stamp_s < *t)
    }

    /// One frame: the estimate over the pair it closes, or why there is none.
    pub fn on_frame(&mut self, stamp_s: f64, image: Gray) -> Result<FlowEstimate, Skip> {
        if let Some((t, _)) = &self.previous {
            let wait = 1.0 / self.params.rate_hz - (stamp_s - t);
            if stamp_s >= *t && wait > 1e-6 {
                return Err(Skip::NotYet(wait));
            }
        }
        let (w, h) = (image.width, image.height);
        let pyramid = Pyramid::new(image, self.params.pyramid_levels, 2 * self.params.lk.window_radius + 2);
        let Some((t0, a)) = self.previous.replace((stamp_s, pyramid)) else {
            return Err(Skip::NoPrevious);
        };
        let dt = stamp_s - t0;
        if !(dt > 0.0 && dt <= self.params.max_pair_gap_s) {
            return Err(Skip::Gap(dt));
        }
        if (a.width(), a.height()) != (w, h) {
            return Err(Skip::SizeChanged { w: a.width(), h: a.height(), got_w: w, got_h: h });
        }
        let b = self.last_box.ok_or(Skip::NoBox)?;
        let age = stamp_s - b.stamp_s;
        if age > self.params.max_box_age_s {
            return Err(Skip::StaleBox(age));
        }
        let r = [b.x0.max(0.0), b.y0.max(0.0), b.x1.min(w as f64), b.y1.min(h as f64)];
        let (bw, bh) = (r[2] - r[0], r[3] - r[1]);
        if bw < self.params.min_box_fraction * w as f64 || bh < self.params.min_box_fraction * h as f64 {
            return Err(Skip::SmallBox { w: bw.max(0.0), h: bh.max(0.0) });
        }
        let rf = self.params.ring_fraction;
        let outer = [(r[0] - rf * bw).max(0.0), (r[1] - rf * bh).max(0.0), (r[2] + rf * bw).min(w as f64), (r[3] + rf * bh).min(h as f64)];
        let inside = grid(r, spacing_for(bw * bh, self.params.grid_px, self.params.max_points), None);
        let ring_area = (outer[2] - outer[0]) * (outer[3] - outer[1]) - bw * bh;
        let ring = grid(outer, spacing_for(ring_area, self.params.grid_px, self.params.max_points), Some(r));
        let current = &self.previous.as_ref().expect("just stored").1;
        let points: Vec<[f32; 2]> = inside.iter().chain(&ring).copied().collect();
        let vectors: Vec<Vector> = displacements(&a, current, &points, &self.params.lk)
            .into_iter()
            .enumerate()
            .filter_map(|(i, d)| d.map(|d| Vector { d, inside: i < inside.len() }))
            .collect();
        let s = split(&vectors, &self.params.split)?;
        let (u, v) = (s.smoke[0] as f64 / dt, s.smoke[1] as f64 / dt);
        Ok(FlowEstimate {
            stamp_s,
            dt_s: dt,
            u_px_s: u,
            v_px_s: v,
            speed_px_s: u.hypot(v),
            direction_image_rad: (-v).atan2(u),
            coherence: s.coherence as f64,
            smoke_vectors: s.smoke_vectors,
            background_vectors: s.background_vectors,
            background_px_s: [s.background[0] as f64 / dt, s.background[1] as f64 / dt],
        })
    }
}

/// The flow on the ground seen by a camera looking straight down whose image top is the
/// vehicle's heading (the gimbal at −90°): speed, m/s, and direction in ENU (rad from east,
/// counter-clockwise), from the height above the smoke, m, the focal lengths, px, and the
/// vehicle's ENU yaw, rad. Image right is the vehicle's right, image down its back.
pub fn on_ground(u_px_s: f64, v_px_s: f64, height_m: f64, fx_px: f64, fy_px: f64, yaw_enu_rad: f64) -> (f64, f64) {
    let right = u_px_s * height_m / fx_px;
    let back = v_px_s * height_m / fy_px;
    let (forward, left) = (-back, -right);
    let direction = plume_frames::wrap_pi(yaw_enu_rad + left.atan2(forward));
    (forward.hypot(left), direction)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::{Scene, Texture};
    use std::f64::consts::{FRAC_PI_2, PI};

    fn scene(ground_px: [f32; 2], smoke_px: [f32; 2]) -> Scene {
        Scene {
            width: 320,
            height: 240,
            ground: Texture::new(11, 14.0),
            smoke: Texture { seed: 5, cell_px: 18.0, octaves: 3, mean: 200.0, contrast: 50.0 },
            smoke_centre: [150.0, 120.0],
            smoke_axes: [80.0, 55.0],
            smoke_opacity: 0.9,
            ground_px,
            smoke_px,
        }
    }

    fn run(sc: &Scene, frames: u32) -> Vec<FlowEstimate> {
        let mut e = FlowEstimator::new(EstimatorParams { rate_hz: 10.0, ..EstimatorParams::default() });
        let mut out = vec![];
        for k in 0..frames {
            let t = k as f64 * 0.1;
            let bx = sc.smoke_box(k);
            e.on_box(BoxPx { x0: bx[0] as f64, y0: bx[1] as f64, x1: bx[2] as f64, y1: bx[3] as f64, stamp_s: t });
            match e.on_frame(t, sc.frame(k)) {
                Ok(f) => out.push(f),
                Err(Skip::NoPrevious) if k == 0 => {}
                Err(s) => panic!("frame {k}: {s}"),
            }
        }
        out
    }

    fn angle_error_deg(a: f64, b: f64) -> f64 {
        plume_frames::wrap_pi(a - b).abs().to_degrees()
    }

    #[test]
    fn smoke_moving_over_a_still_ground_is_measured() {
        let sc = scene([0.0, 0.0], [3.0, -1.5]);
        for f in run(&sc, 4) {
            let truth = 1.5f64.atan2(3.0);
            assert!(angle_error_deg(f.direction_image_rad, truth) < 3.0, "{f:?}");
            let speed = 3.0f64.hypot(1.5) / 0.1;
            assert!((f.speed_px_s - speed).abs() < 0.1 * speed, "{f:?}");
            assert!(f.background_vectors > 0 && f.background_px_s[0].abs() < 1.0, "{f:?}");
        }
    }

    #[test]
    fn the_cameras_drift_is_taken_out() {
        // the ground slides (-2, 1) px a frame under a drifting camera; the smoke moves (2.5, 2.0)
        // over the ground, so (0.5, 3.0) in the image
        let sc = scene([-2.0, 1.0], [0.5, 3.0]);
        for f in run(&sc, 4) {
            assert!(angle_error_deg(f.direction_image_rad, (-2.0f64).atan2(2.5)) < 3.0, "{f:?}");
            let speed = 2.5f64.hypot(2.0) / 0.1;
            assert!((f.speed_px_s - speed).abs() < 0.1 * speed, "{f:?}");
            assert!((f.background_px_s[0] + 20.0).abs() < 2.0 && (f.background_px_s[1] - 10.0).abs() < 2.0, "{f:?}");
        }
    }

    #[test]
    fn frames_are_paired_at_the_rate() {
        let sc = scene([0.0, 0.0], [1.0, 0.0]);
        let mut e = FlowEstimator::new(EstimatorParams::default());
        e.on_box(BoxPx { x0: 70.0, y0: 65.0, x1: 230.0, y1: 175.0, stamp_s: 0.0 });
        assert_eq!(e.on_frame(0.0, sc.frame(0)), Err(Skip::NoPrevious));
        assert!(!e.wants(0.033));
        assert!(matches!(e.on_frame(0.033, sc.frame(0)), Err(Skip::NotYet(_))));
        assert!(e.wants(0.1));
        assert!(e.on_frame(0.1, sc.frame(1)).is_ok());
        // a gap: no pair, and the frame after it is the new start
        assert!(matches!(e.on_frame(0.9, sc.frame(1)), Err(Skip::Gap(g)) if (g - 0.8).abs() < 1e-9));
        e.on_box(BoxPx { x0: 70.0, y0: 65.0, x1: 230.0, y1: 175.0, stamp_s: 1.0 });
        assert!(e.on_frame(1.0, sc.frame(2)).is_ok());
    }

    #[test]
    fn stale_small_and_missing_boxes_are_skipped() {
        let sc = scene([0.0, 0.0], [1.0, 0.0]);
        let mut e = FlowEstimator::new(EstimatorParams::default());
        let _ = e.on_frame(0.0, sc.frame(0));
        assert_eq!(e.on_frame(0.1, sc.frame(1)), Err(Skip::NoBox));
        e.on_box(BoxPx { x0: 10.0, y0: 10.0, x1: 40.0, y1: 200.0, stamp_s: 0.2 });
        assert_eq!(e.on_frame(0.2, sc.frame(2)), Err(Skip::SmallBox { w: 30.0, h: 190.0 }));
        e.on_box(BoxPx { x0: 70.0, y0: 65.0, x1: 230.0, y1: 175.0, stamp_s: 0.2 });
        let _ = e.on_frame(0.6, sc.frame(3));
        assert!(matches!(e.on_frame(0.8, sc.frame(4)), Err(Skip::StaleBox(age)) if (age - 0.6).abs() < 1e-9));
        // an older box never replaces a newer one
        e.on_box(BoxPx { x0: 0.0, y0: 0.0, x1: 1.0, y1: 1.0, stamp_s: 0.1 });
        assert_eq!(e.last_box.unwrap().stamp_s, 0.2);
    }

    #[test]
    fn ground_speed_and_enu_direction_of_a_nadir_view() {
        // facing north (yaw π/2): image up is north, image right is east
        let (speed, dir) = on_ground(0.0, -10.0, 40.0, 400.0, 400.0, FRAC_PI_2);
        assert!((speed - 1.0).abs() < 1e-12 && angle_error_deg(dir, FRAC_PI_2) < 1e-9, "{speed} {dir}");
        let (_, dir) = on_ground(10.0, 0.0, 40.0, 400.0, 400.0, FRAC_PI_2);
        assert!(angle_error_deg(dir, 0.0) < 1e-9, "{dir}");
        // facing west (yaw π): image right is north; across ±π the angle stays wrapped
        let (_, dir) = on_ground(10.0, 0.0, 40.0, 400.0, 400.0, PI);
        assert!(angle_error_deg(dir, FRAC_PI_2) < 1e-9, "{dir}");
        let (_, dir) = on_ground(0.0, -10.0, 40.0, 400.0, 400.0, PI - 0.01);
        assert!(dir > 3.0 && angle_error_deg(dir, PI - 0.01) < 1e-9, "{dir}");
    }
}
