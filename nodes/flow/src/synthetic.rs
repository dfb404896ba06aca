//! Synthetic scenes with known motion, for the tests, the benchmark and the accuracy check:
//! textures defined everywhere in the plane (so a moved texture is rendered exactly, not
//! resampled) and a smoke layer over a ground layer, each moving its own way.
use plume_interfaces::builtin_interfaces::Time;
use plume_interfaces::sensor_msgs::Image;
use plume_interfaces::std_msgs::Header;

use crate::pyramid::Gray;

/// Value noise: `octaves` layers of a random lattice (cell `cell_px`, halving each octave)
/// interpolated with smoothstep, in 0–255.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Texture {
    pub seed: u64,
    pub cell_px: f32,
    pub octaves: u32,
    /// Intensity around which it varies, and how far (±).
    pub mean: f32,
    pub contrast: f32,
}

fn lattice(seed: u64, x: i64, y: i64) -> f32 {
    // splitmix64 of the cell's coordinates
    let mut z = seed ^ (x as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (y as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0
}

impl Texture {
    pub fn new(seed: u64, cell_px: f32) -> Texture {
        Texture { seed, cell_px, octaves: 3, mean: 128.0, contrast: 90.0 }
    }

    /// The texture's value at plane point (x, y).
    pub fn at(&self, x: f32, y: f32) -> f32 {
        let (mut sum, mut norm, mut cell, mut amp) = (0.0f32, 0.0f32, self.cell_px, 1.0f32);
        for o in 0..self.octaves {
            let (u, v) = (x / cell, y / cell);
            let (x0, y0) = (u.floor(), v.floor());
            let s = |t: f32| t * t * (3.0 - 2.0 * t);
            let (fx, fy) = (s(u - x0), s(v - y0));
            let seed = self.seed.wrapping_add(o as u64 * 7919);
            let c = |dx: i64, dy: i64| lattice(seed, x0 as i64 + dx, y0 as i64 + dy);
            let top = c(0, 0) + fx * (c(1, 0) - c(0, 0));
            let bottom = c(0, 1) + fx * (c(1, 1) - c(0, 1));
            sum += amp * (top + fy * (bottom - top));
            norm += amp;
            cell *= 0.5;
            amp *= 0.6;
        }
        self.mean + self.contrast * sum / norm
    }

    /// A `width` x `height` image of the texture moved by `offset` px (image content at x was at
    /// x − offset).
    pub fn render(&self, width: usize, height: usize, offset: [f32; 2]) -> Gray {
        let data = (0..width * height).map(|i| self.at((i % width) as f32 - offset[0], (i / width) as f32 - offset[1]).clamp(0.0, 255.0)).collect();
        Gray::new(width, height, data)
    }
}

/// A smoke layer over a ground layer. The ground moves by `ground_px` per frame (the camera's own
/// drift), the smoke by `smoke_px` per frame in the image (its motion over the ground plus the
/// drift). The smoke covers an ellipse, opaque over its inner half and thinning to nothing at
/// its edge (an optically thick core, as the renderer's plume has); its opacity moves with it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scene {
    pub width: usize,
    pub height: usize,
    pub ground: Texture,
    pub smoke: Texture,
    /// The ellipse at frame 0: centre and semi-axes, px; most opaque in the middle.
    pub smoke_centre: [f32; 2],
    pub smoke_axes: [f32; 2],
    pub smoke_opacity: f32,
    pub ground_px: [f32; 2],
    pub smoke_px: [f32; 2],
}

impl Scene {
    /// Frame `k`.
    pub fn frame(&self, k: u32) -> Gray {
        let t = k as f32;
        let (g, s) = ([self.ground_px[0] * t, self.ground_px[1] * t], [self.smoke_px[0] * t, self.smoke_px[1] * t]);
        let c = [self.smoke_centre[0] + s[0], self.smoke_centre[1] + s[1]];
        let data = (0..self.width * self.height)
            .map(|i| {
                let (x, y) = ((i % self.width) as f32, (i / self.width) as f32);
                let e = ((x - c[0]) / self.smoke_axes[0]).powi(2) + ((y - c[1]) / self.smoke_axes[1]).powi(2);
                let alpha = self.smoke_opacity * (2.0 * (1.0 - e)).clamp(0.0, 1.0);
                let ground = self.ground.at(x - g[0], y - g[1]);
                let smoke = self.smoke.at(x - s[0], y - s[1]);
                ((1.0 - alpha) * ground + alpha * smoke).clamp(0.0, 255.0)
            })
            .collect();
        Gray::new(self.width, self.height, data)
    }

    /// Frame `k` as the camera sends it: rgb8 (grey in all three channels), stamped `t_ns`.
    pub fn image(&self, k: u32, t_ns: i64) -> Image {
        let data: Vec<u8> = self.frame(k).data.iter().flat_map(|v| [*v as u8; 3]).collect();
        Image {
            header: Header::new(Time::from_nanos(t_ns), "camera"),
            height: self.height as u32,
            width: self.width as u32,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: 3 * self.width as u32,
            data,
        }
    }

    /// The smoke's bounding box at frame `k`: x0, y0, x1, y1 px.
    pub fn smoke_box(&self, k: u32) -> [f32; 4] {
        let t = k as f32;
        let c = [self.smoke_centre[0] + self.smoke_px[0] * t, self.smoke_centre[1] + self.smoke_px[1] * t];
        [c[0] - self.smoke_axes[0], c[1] - self.smoke_axes[1], c[0] + self.smoke_axes[0], c[1] + self.smoke_axes[1]]
    }
}
