//! Perception's errors reproduced on a ground-truth mask, so that a policy trained on the
//! simulator's exact masks does not meet the segmentation model's masks for the first time in
//! flight. The error model and its defaults come from measuring the shipped model against ground
//! truth in the loop (`plume_eval --mask-fidelity`, docs/results.md): per frame the mask's boundary
//! sits a few pixels out or in, the whole mask is offset, and now and then the model misses the
//! smoke. The tracking environment draws one error per frame from [`MaskNoise`].

use serde::{Deserialize, Serialize};

use crate::rng::Rng;

/// How far the masks the environment shows differ from the ground truth. All zero (the default):
/// exact masks. Pixels are at the environment's `render_side` (perception's `smoke/mask` side).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MaskNoise {
    /// Probability that a frame's mask comes back empty (the model missed the smoke).
    pub miss_prob: f64,
    /// Boundary offset per frame, px, drawn N(mean, sd) and rounded: > 0 grows the mask by that
    /// many pixels (a square dilation), < 0 shrinks it.
    pub boundary_px_mean: f64,
    pub boundary_px_sd: f64,
    /// Shift of the whole mask per frame, px, each axis N(0, sd), rounded.
    pub shift_px_sd: f64,
    /// The observation shows the scene this long before the decision it is acted on (perception's
    /// inference and the transport), s; less than the environment's `dt_s`.
    pub latency_s: f64,
}

impl Default for MaskNoise {
    fn default() -> Self {
        MaskNoise { miss_prob: 0.0, boundary_px_mean: 0.0, boundary_px_sd: 0.0, shift_px_sd: 0.0, latency_s: 0.0 }
    }
}

/// The largest boundary offset or shift applied, px: a bound on the cost of a wild draw.
const MAX_OFFSET_PX: f64 = 32.0;

impl MaskNoise {
    /// Names the first field out of range.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.miss_prob.is_finite() && (0.0..=1.0).contains(&self.miss_prob)) {
            return Err(format!("noise.miss_prob must be within [0, 1], got {}", self.miss_prob));
        }
        for (name, v, lo) in [
            ("boundary_px_mean", self.boundary_px_mean, -MAX_OFFSET_PX),
            ("boundary_px_sd", self.boundary_px_sd, 0.0),
            ("shift_px_sd", self.shift_px_sd, 0.0),
            ("latency_s", self.latency_s, 0.0),
        ] {
            if !(v.is_finite() && v >= lo && v <= MAX_OFFSET_PX) {
                return Err(format!("noise.{name} must be within [{lo}, {MAX_OFFSET_PX}], got {v}"));
            }
        }
        Ok(())
    }

    /// No error at all: the masks are the ground truth.
    pub fn is_exact(&self) -> bool {
        *self == MaskNoise::default()
    }

    /// Applies one frame's draw to a `side` × `side` 0/255 mask in place.
    pub fn apply(&self, mask: &mut [u8], side: usize, rng: &mut Rng) {
        if self.miss_prob > 0.0 && rng.uniform() < self.miss_prob {
            mask.iter_mut().for_each(|v| *v = 0);
            return;
        }
        let draw = |rng: &mut Rng, mean: f64, sd: f64| if sd > 0.0 { mean + sd * rng.normal() } else { mean };
        let r = draw(rng, self.boundary_px_mean, self.boundary_px_sd).round().clamp(-MAX_OFFSET_PX, MAX_OFFSET_PX) as i64;
        match r {
            0 => {}
            r if r > 0 => morph(mask, side, r as usize, true),
            r => morph(mask, side, (-r) as usize, false),
        }
        if self.shift_px_sd > 0.0 {
            let dx = (self.shift_px_sd * rng.normal()).round().clamp(-MAX_OFFSET_PX, MAX_OFFSET_PX) as i64;
            let dy = (self.shift_px_sd * rng.normal()).round().clamp(-MAX_OFFSET_PX, MAX_OFFSET_PX) as i64;
            shift(mask, side, dx, dy);
        }
    }
}

/// Square dilation (`grow`) or erosion by `r` px, separable: along rows, then along columns, a
/// pixel is set when any (dilation) or every (erosion) pixel within `r` of it in the image is set —
/// counted with prefix sums, so the cost does not grow with `r`. Outside the image counts as empty
/// for dilation and as smoke for erosion, so a mask that fills the frame stays full.
fn morph(mask: &mut [u8], side: usize, r: usize, grow: bool) {
    let mut line = vec![0u8; side];
    let mut prefix = vec![0u32; side + 1];
    let mut pass = |get: &dyn Fn(usize) -> usize, mask: &mut [u8]| {
        for l in 0..side {
            for (i, v) in line.iter_mut().enumerate() {
                *v = mask[get(l * side + i)];
            }
            for i in 0..side {
                prefix[i + 1] = prefix[i] + u32::from(line[i] != 0);
            }
            for i in 0..side {
                let (lo, hi) = (i.saturating_sub(r), (i + r).min(side - 1));
                let set = prefix[hi + 1] - prefix[lo];
                let on = if grow { set > 0 } else { set as usize == hi + 1 - lo };
                mask[get(l * side + i)] = if on { 255 } else { 0 };
            }
        }
    };
    // rows: index l·side + i is pixel (i, l); columns: pixel (l, i)
    pass(&|k| k, mask);
    pass(&|k| (k % side) * side + k / side, mask);
}

/// Moves the mask by (dx, dy) px (right, down); what comes in from outside is empty.
fn shift(mask: &mut [u8], side: usize, dx: i64, dy: i64) {
    let src = mask.to_vec();
    let n = side as i64;
    for y in 0..n {
        for x in 0..n {
            let (sx, sy) = (x - dx, y - dy);
            mask[(y * n + x) as usize] = if (0..n).contains(&sx) && (0..n).contains(&sy) { src[(sy * n + sx) as usize] } else { 0 };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(side: usize, x0: usize, y0: usize, w: usize) -> Vec<u8> {
        (0..side * side).map(|i| if (x0..x0 + w).contains(&(i % side)) && (y0..y0 + w).contains(&(i / side)) { 255 } else { 0 }).collect()
    }

    #[test]
    fn the_boundary_moves_out_or_in_by_the_drawn_pixels() {
        let mut m = square(20, 6, 6, 6);
        morph(&mut m, 20, 2, true);
        assert_eq!(m, square(20, 4, 4, 10));
        morph(&mut m, 20, 3, false);
        assert_eq!(m, square(20, 7, 7, 4));
        let mut full = vec![255u8; 100];
        morph(&mut full, 10, 2, false);
        assert!(full.iter().all(|&v| v == 255), "a full frame stays full");
    }

    #[test]
    fn a_shift_moves_the_mask_and_empties_what_it_uncovers() {
        let mut m = square(10, 0, 0, 3);
        shift(&mut m, 10, 2, 1);
        assert_eq!(m, square(10, 2, 1, 3));
        shift(&mut m, 10, -9, 0);
        assert!(m.iter().all(|&v| v == 0));
    }

    #[test]
    fn the_draws_follow_their_parameters() {
        let mut rng = Rng::new(1);
        let missed = MaskNoise { miss_prob: 0.25, ..MaskNoise::default() };
        let n = (0..4000)
            .filter(|_| {
                let mut m = square(16, 4, 4, 8);
                missed.apply(&mut m, 16, &mut rng);
                m.iter().all(|&v| v == 0)
            })
            .count();
        assert!((900..1100).contains(&n), "{n} of 4000 missed at p = 0.25");
        let grown = MaskNoise { boundary_px_mean: 1.0, ..MaskNoise::default() };
        let mut m = square(16, 4, 4, 8);
        grown.apply(&mut m, 16, &mut rng);
        assert_eq!(m, square(16, 3, 3, 10));
        let exact = MaskNoise::default();
        assert!(exact.is_exact());
        let mut m = square(16, 4, 4, 8);
        exact.apply(&mut m, 16, &mut rng);
        assert_eq!(m, square(16, 4, 4, 8));
        assert!(MaskNoise { miss_prob: 1.5, ..MaskNoise::default() }.validate().unwrap_err().contains("miss_prob"));
        assert!(MaskNoise { shift_px_sd: -1.0, ..MaskNoise::default() }.validate().unwrap_err().contains("shift_px_sd"));
    }
}
