//! How far the segmentation model's masks are from the ground truth, frame by frame in the loop:
//! what the tracking environment's [`plume_sim::mask_noise::MaskNoise`] has to reproduce for a
//! policy trained on simulated masks to meet the model's in flight (`plume_eval --mask-fidelity`).
//!
//! Both masks are compared as the DRL controller receives them: `smoke/mask`'s square
//! 320 × 320 (perception's chosen instance), against the ground-truth dense-smoke mask rendered at
//! the same size and pose. Per frame:
//! - seen or not: a mask counts with at least `min_area_px` pixels; a frame the truth has smoke in
//!   and the model not is a miss, the other way round a false alarm;
//! - with both seen: IoU; the boundary offset, (|model| − |truth|) / the truth's boundary length
//!   (px; positive: the model's outline lies outside the truth's), from frames whose smoke edge is
//!   at least [`MIN_BOUNDARY_PX`] long (a mask that nearly fills the frame has almost no edge, and
//!   the ratio means nothing there); the centroid offset (px, x right, y down); the model's pixels
//!   outside its largest 4-connected region (speckle).
use plume_sim::metrics::MeanStd;
use serde::Serialize;

/// Shortest smoke edge (px of the truth's outline inside the frame) a frame's boundary offset is
/// taken from: a fifth of the mask's side.
pub const MIN_BOUNDARY_PX: u64 = 64;

/// Counts and per-frame values; [`Fidelity::summary`] gives the figures.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Fidelity {
    frames: u64,
    truth_seen: u64,
    missed: u64,
    false_alarms: u64,
    both: u64,
    inter: u64,
    union: u64,
    iou_sum: f64,
    /// Per-frame values, for their means and standard deviations.
    boundary: Vec<f64>,
    dx: Vec<f64>,
    dy: Vec<f64>,
    speckle_px: u64,
    model_px: u64,
}

/// The figures, for results.json and the environment's noise parameters.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FidelitySummary {
    pub frames: u64,
    /// Frames with smoke in the ground truth.
    pub truth_seen: u64,
    /// Of those, the fraction the model saw nothing in (`noise.miss_prob`).
    pub miss_rate: f64,
    /// Of the frames without smoke in the truth, the fraction the model saw some in.
    pub false_alarm_rate: f64,
    /// Total intersection over total union, and the mean per-frame IoU, of frames both saw.
    pub iou_pooled: f64,
    pub iou_mean: f64,
    /// Boundary offset per frame, px (`noise.boundary_px_mean`, `boundary_px_sd`), and the frames
    /// it is taken from.
    pub boundary_px_mean: f64,
    pub boundary_px_sd: f64,
    pub boundary_frames: u64,
    /// Centroid offset per frame, px: mean and standard deviation per axis (`noise.shift_px_sd`
    /// is their sds' mean).
    pub centroid_dx_px: [f64; 2],
    pub centroid_dy_px: [f64; 2],
    /// The model's pixels outside its largest region, fraction of all its pixels.
    pub speckle_fraction: f64,
}

fn ratio(a: f64, b: f64) -> f64 {
    if b > 0.0 {
        a / b
    } else {
        f64::NAN
    }
}

impl Fidelity {
    /// Compares one frame: `model` and `truth` are `side` × `side`, non-zero is smoke.
    pub fn add(&mut self, model: &[u8], truth: &[u8], side: usize, min_area_px: usize) {
        assert!(model.len() == side * side && truth.len() == side * side, "Fidelity::add: masks are not {side} x {side}");
        self.frames += 1;
        let (mut inter, mut union, mut nm, mut nt) = (0u64, 0u64, 0u64, 0u64);
        for (&m, &t) in model.iter().zip(truth) {
            let (m, t) = (m != 0, t != 0);
            inter += u64::from(m && t);
            union += u64::from(m || t);
            nm += u64::from(m);
            nt += u64::from(t);
        }
        let (seen_m, seen_t) = (nm as usize >= min_area_px.max(1), nt as usize >= min_area_px.max(1));
        self.truth_seen += u64::from(seen_t);
        self.missed += u64::from(seen_t && !seen_m);
        self.false_alarms += u64::from(!seen_t && seen_m);
        if !(seen_m && seen_t) {
            return;
        }
        self.both += 1;
        self.inter += inter;
        self.union += union;
        self.iou_sum += inter as f64 / union as f64;
        let boundary = boundary_px(truth, side);
        if boundary >= MIN_BOUNDARY_PX {
            self.boundary.push((nm as f64 - nt as f64) / boundary as f64);
        }
        let (mx, my) = centroid(model, side);
        let (tx, ty) = centroid(truth, side);
        self.dx.push(mx - tx);
        self.dy.push(my - ty);
        let largest = plume_tracking::segment::largest_region(model, side, side, 0).area_px as u64;
        self.speckle_px += nm - largest;
        self.model_px += nm;
    }

    pub fn merge(&mut self, o: &Fidelity) {
        self.frames += o.frames;
        self.truth_seen += o.truth_seen;
        self.missed += o.missed;
        self.false_alarms += o.false_alarms;
        self.both += o.both;
        self.inter += o.inter;
        self.union += o.union;
        self.iou_sum += o.iou_sum;
        self.boundary.extend(&o.boundary);
        self.dx.extend(&o.dx);
        self.dy.extend(&o.dy);
        self.speckle_px += o.speckle_px;
        self.model_px += o.model_px;
    }

    pub fn summary(&self) -> FidelitySummary {
        let mean_sd = |v: &[f64]| MeanStd::of(v.iter().map(|&x| Some(x))).map_or([f64::NAN; 2], |m| [m.mean, m.std]);
        let [boundary_px_mean, boundary_px_sd] = mean_sd(&self.boundary);
        FidelitySummary {
            frames: self.frames,
            truth_seen: self.truth_seen,
            miss_rate: ratio(self.missed as f64, self.truth_seen as f64),
            false_alarm_rate: ratio(self.false_alarms as f64, (self.frames - self.truth_seen) as f64),
            iou_pooled: ratio(self.inter as f64, self.union as f64),
            iou_mean: ratio(self.iou_sum, self.both as f64),
            boundary_px_mean,
            boundary_px_sd,
            boundary_frames: self.boundary.len() as u64,
            centroid_dx_px: mean_sd(&self.dx),
            centroid_dy_px: mean_sd(&self.dy),
            speckle_fraction: ratio(self.speckle_px as f64, self.model_px as f64),
        }
    }
}

/// Pixels of the mask with a 4-neighbour inside the image that is empty: the outline's length
/// where it is the smoke's edge, not the frame's.
fn boundary_px(mask: &[u8], side: usize) -> u64 {
    let at = |x: usize, y: usize| mask[y * side + x] != 0;
    let mut n = 0;
    for y in 0..side {
        for x in 0..side {
            if at(x, y) && ((x > 0 && !at(x - 1, y)) || (x + 1 < side && !at(x + 1, y)) || (y > 0 && !at(x, y - 1)) || (y + 1 < side && !at(x, y + 1))) {
                n += 1;
            }
        }
    }
    n
}

/// The mean pixel centre of the mask's pixels, px.
fn centroid(mask: &[u8], side: usize) -> (f64, f64) {
    let (mut n, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for (i, _) in mask.iter().enumerate().filter(|(_, &v)| v != 0) {
        n += 1.0;
        sx += (i % side) as f64 + 0.5;
        sy += (i / side) as f64 + 0.5;
    }
    (sx / n, sy / n)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(side: usize, x0: usize, y0: usize, w: usize) -> Vec<u8> {
        (0..side * side).map(|i| if (x0..x0 + w).contains(&(i % side)) && (y0..y0 + w).contains(&(i / side)) { 255 } else { 0 }).collect()
    }

    #[test]
    fn a_mask_one_pixel_out_all_round_and_shifted_reads_so() {
        let mut f = Fidelity::default();
        // truth 20 x 20 at (20, 20), an edge of 76 px; model 22 x 22 at (20, 20): about one pixel
        // out ((484 - 400) / 76), centroid 1 px right and down
        f.add(&square(80, 20, 20, 22), &square(80, 20, 20, 20), 80, 20);
        let s = f.summary();
        assert!((s.boundary_px_mean - 84.0 / 76.0).abs() < 1e-9 && s.boundary_frames == 1, "{s:?}");
        assert!((s.centroid_dx_px[0] - 1.0).abs() < 1e-9 && (s.centroid_dy_px[0] - 1.0).abs() < 1e-9, "{s:?}");
        assert!((s.iou_pooled - 400.0 / 484.0).abs() < 1e-9);
        assert_eq!(s.speckle_fraction, 0.0);
        // a truth with a short edge (10 x 10: 36 px) counts for everything but the boundary
        f.add(&square(80, 10, 10, 12), &square(80, 10, 10, 10), 80, 20);
        assert_eq!(f.summary().boundary_frames, 1);
    }

    #[test]
    fn misses_false_alarms_and_speckle_are_counted() {
        let mut f = Fidelity::default();
        let empty = vec![0u8; 400];
        f.add(&empty, &square(20, 2, 2, 8), 20, 10); // a miss
        f.add(&square(20, 2, 2, 8), &empty, 20, 10); // a false alarm
        f.add(&empty, &empty, 20, 10); // nothing either way
        let mut speckled = square(20, 2, 2, 8);
        speckled[19 * 20 + 19] = 255;
        f.add(&speckled, &square(20, 2, 2, 8), 20, 10);
        let s = f.summary();
        assert_eq!((s.frames, s.truth_seen), (4, 2));
        assert_eq!((s.miss_rate, s.false_alarm_rate), (0.5, 0.5));
        assert!((s.speckle_fraction - 1.0 / 65.0).abs() < 1e-12);
        let mut g = Fidelity::default();
        g.merge(&f);
        assert_eq!(g, f);
    }
}
