//! Grey images and their Gaussian pyramids, with the gradients pyramidal Lucas–Kanade reads.

/// A grey image: intensities 0–255 as `f32`, row-major, `width * height` values.
#[derive(Debug, Clone, PartialEq)]
pub struct Gray {
    pub width: usize,
    pub height: usize,
    pub data: Vec<f32>,
}

impl Gray {
    pub fn new(width: usize, height: usize, data: Vec<f32>) -> Gray {
        assert_eq!(data.len(), width * height, "Gray::new: {width}x{height} wants {} values", width * height);
        Gray { width, height, data }
    }

    /// Luma (ITU-R BT.601 weights) of packed 8-bit RGB rows, `step` bytes apart.
    pub fn from_rgb8(width: usize, height: usize, step: usize, data: &[u8]) -> Gray {
        let mut out = Vec::with_capacity(width * height);
        for row in data.chunks(step).take(height) {
            out.extend(row[..3 * width].chunks_exact(3).map(|p| 0.299 * p[0] as f32 + 0.587 * p[1] as f32 + 0.114 * p[2] as f32));
        }
        Gray::new(width, height, out)
    }

    /// 8-bit grey rows, `step` bytes apart.
    pub fn from_mono8(width: usize, height: usize, step: usize, data: &[u8]) -> Gray {
        let mut out = Vec::with_capacity(width * height);
        for row in data.chunks(step).take(height) {
            out.extend(row[..width].iter().map(|&v| v as f32));
        }
        Gray::new(width, height, out)
    }

    #[inline]
    pub fn at(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.width + x]
    }

    /// Bilinear sample at (x, y), pixel centres at integers, clamped to the border.
    #[inline]
    pub fn sample(&self, x: f32, y: f32) -> f32 {
        let xm = (self.width - 1) as f32;
        let ym = (self.height - 1) as f32;
        let x = x.clamp(0.0, xm);
        let y = y.clamp(0.0, ym);
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        let (x1, y1) = ((x0 + 1).min(self.width - 1), (y0 + 1).min(self.height - 1));
        let (fx, fy) = (x - x0 as f32, y - y0 as f32);
        let top = self.at(x0, y0) + fx * (self.at(x1, y0) - self.at(x0, y0));
        let bottom = self.at(x0, y1) + fx * (self.at(x1, y1) - self.at(x0, y1));
        top + fy * (bottom - top)
    }

    /// Blurred with the 5-tap binomial kernel (1 4 6 4 1)/16 and subsampled by 2 (border
    /// replicated), as a Gaussian pyramid's next level.
    pub fn half(&self) -> Gray {
        const K: [f32; 5] = [1.0 / 16.0, 4.0 / 16.0, 6.0 / 16.0, 4.0 / 16.0, 1.0 / 16.0];
        let (w, h) = (self.width, self.height);
        let (hw, hh) = (w.div_ceil(2), h.div_ceil(2));
        let clamp = |v: isize, n: usize| v.clamp(0, n as isize - 1) as usize;
        // rows first, only at the kept columns
        let mut rows = vec![0.0f32; hw * h];
        for y in 0..h {
            let line = &self.data[y * w..(y + 1) * w];
            for ox in 0..hw {
                let x = (2 * ox) as isize;
                rows[y * hw + ox] = (0..5).map(|k| K[k] * line[clamp(x + k as isize - 2, w)]).sum();
            }
        }
        let mut out = vec![0.0f32; hw * hh];
        for oy in 0..hh {
            let y = (2 * oy) as isize;
            for ox in 0..hw {
                out[oy * hw + ox] = (0..5).map(|k| K[k] * rows[clamp(y + k as isize - 2, h) * hw + ox]).sum();
            }
        }
        Gray::new(hw, hh, out)
    }

    /// Horizontal and vertical gradients (Scharr 3x3, divided by 32: intensity per pixel),
    /// border replicated.
    pub fn gradients(&self) -> (Gray, Gray) {
        let (w, h) = (self.width, self.height);
        let mut gx = vec![0.0f32; w * h];
        let mut gy = vec![0.0f32; w * h];
        for y in 0..h {
            let (ya, yb) = (y.saturating_sub(1), (y + 1).min(h - 1));
            for x in 0..w {
                let (xa, xb) = (x.saturating_sub(1), (x + 1).min(w - 1));
                let p = |xx: usize, yy: usize| self.at(xx, yy);
                gx[y * w + x] = (3.0 * (p(xb, ya) - p(xa, ya)) + 10.0 * (p(xb, y) - p(xa, y)) + 3.0 * (p(xb, yb) - p(xa, yb))) / 32.0;
                gy[y * w + x] = (3.0 * (p(xa, yb) - p(xa, ya)) + 10.0 * (p(x, yb) - p(x, ya)) + 3.0 * (p(xb, yb) - p(xb, ya))) / 32.0;
            }
        }
        (Gray::new(w, h, gx), Gray::new(w, h, gy))
    }
}

/// One pyramid level: the image and its gradients.
#[derive(Debug, Clone)]
pub struct Level {
    pub image: Gray,
    pub gx: Gray,
    pub gy: Gray,
}

/// A Gaussian pyramid, level 0 the full image.
#[derive(Debug, Clone)]
pub struct Pyramid {
    pub levels: Vec<Level>,
}

impl Pyramid {
    /// Up to `levels` levels; it stops early where a level would be under `min_side` pixels on
    /// a side.
    pub fn new(image: Gray, levels: usize, min_side: usize) -> Pyramid {
        let mut out = Vec::with_capacity(levels);
        let mut current = image;
        loop {
            let (gx, gy) = current.gradients();
            let next = (out.len() + 1 < levels && current.width / 2 >= min_side && current.height / 2 >= min_side).then(|| current.half());
            out.push(Level { image: current, gx, gy });
            match next {
                Some(n) => current = n,
                None => break,
            }
        }
        Pyramid { levels: out }
    }

    pub fn width(&self) -> usize {
        self.levels[0].image.width
    }

    pub fn height(&self) -> usize {
        self.levels[0].image.height
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp(w: usize, h: usize) -> Gray {
        Gray::new(w, h, (0..w * h).map(|i| (2 * (i % w) + 3 * (i / w)) as f32).collect())
    }

    #[test]
    fn bilinear_sampling_interpolates_and_clamps() {
        let g = ramp(8, 6);
        assert_eq!(g.sample(2.0, 3.0), 2.0 * 2.0 + 3.0 * 3.0);
        assert!((g.sample(2.5, 3.25) - (5.0 + 9.75)).abs() < 1e-5);
        assert_eq!(g.sample(-4.0, -1.0), 0.0);
        assert_eq!(g.sample(100.0, 100.0), g.at(7, 5));
    }

    #[test]
    fn gradients_of_a_ramp_are_its_slopes() {
        let (gx, gy) = ramp(10, 10).gradients();
        assert!((gx.at(5, 5) - 2.0).abs() < 1e-6, "{}", gx.at(5, 5));
        assert!((gy.at(5, 5) - 3.0).abs() < 1e-6, "{}", gy.at(5, 5));
    }

    #[test]
    fn half_keeps_a_constant_image_and_halves_the_size() {
        let g = Gray::new(7, 5, vec![42.0; 35]);
        let h = g.half();
        assert_eq!((h.width, h.height), (4, 3));
        assert!(h.data.iter().all(|v| (v - 42.0).abs() < 1e-5));
    }

    #[test]
    fn the_pyramid_stops_at_the_smallest_side() {
        let p = Pyramid::new(Gray::new(64, 40, vec![0.0; 64 * 40]), 6, 10);
        let sides: Vec<_> = p.levels.iter().map(|l| (l.image.width, l.image.height)).collect();
        assert_eq!(sides, vec![(64, 40), (32, 20), (16, 10)]);
    }

    #[test]
    fn rgb_and_mono_rows_honour_the_step() {
        let rgb = [255u8, 0, 0, 0, 255, 0, 9, 9, 0, 0, 255, 0, 0, 0, 9, 9];
        let g = Gray::from_rgb8(2, 2, 8, &rgb);
        assert!((g.at(0, 0) - 0.299 * 255.0).abs() < 1e-3 && (g.at(1, 0) - 0.587 * 255.0).abs() < 1e-3);
        assert!((g.at(0, 1) - 0.114 * 255.0).abs() < 1e-3 && g.at(1, 1) == 0.0);
        let m = Gray::from_mono8(2, 2, 3, &[1, 2, 77, 3, 4, 77]);
        assert_eq!(m.data, vec![1.0, 2.0, 3.0, 4.0]);
    }
}
