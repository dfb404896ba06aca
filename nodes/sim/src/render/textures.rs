//! Procedural textures of the ground and the sky.

use super::*;

/// A tileable four-channel 8-bit texture with its mip chain (level m is `size >> m` on a side); each
/// texel's channels are spread into the 16-bit lanes of a u64 for `sample`.
pub(super) struct Texture {
    pub(super) size: usize,
    pub(super) mips: Vec<Vec<u64>>,
}

pub(super) fn spread(p: [u8; 4]) -> u64 {
    p[0] as u64 | (p[1] as u64) << 16 | (p[2] as u64) << 32 | (p[3] as u64) << 48
}

pub(super) fn hash64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

pub(super) fn hash2(ix: i64, iy: i64, seed: u64) -> f64 {
    let h = hash64((ix as u64).wrapping_mul(0x8CB9_2BA7_2F3D_8DD7) ^ (iy as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ seed);
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Value noise in [0, 1] at (x, y) in cells, periodic with `period` cells.
pub(super) fn value_noise(x: f64, y: f64, period: i64, seed: u64) -> f64 {
    let (ix, iy) = (floor_i(x), floor_i(y));
    let (fx, fy) = (x - ix as f64, y - iy as f64);
    let fade = |t: f64| t * t * t * (t * (t * 6.0 - 15.0) + 10.0);
    let (ux, uy) = (fade(fx), fade(fy));
    let h = |a: i64, b: i64| hash2(a.rem_euclid(period), b.rem_euclid(period), seed);
    let a = h(ix, iy) + (h(ix + 1, iy) - h(ix, iy)) * ux;
    let b = h(ix, iy + 1) + (h(ix + 1, iy + 1) - h(ix, iy + 1)) * ux;
    a + (b - a) * uy
}

/// Fractal sum of value noise over cell sizes `cells_texels` (largest first) with weights halving,
/// normalised to [0, 1] and stretched by `contrast` about 0.5.
pub(super) fn fbm(tx: f64, ty: f64, size: usize, cells_texels: &[usize], seed: u64, contrast: f64) -> f64 {
    let (mut s, mut wsum, mut w) = (0.0, 0.0, 1.0);
    for (o, &c) in cells_texels.iter().enumerate() {
        s += w * value_noise(tx / c as f64, ty / c as f64, (size / c) as i64, seed.wrapping_add(o as u64 * 7919));
        wsum += w;
        w *= 0.5;
    }
    (0.5 + (s / wsum - 0.5) * contrast).clamp(0.0, 1.0)
}

pub(super) fn to_u8(v: f64) -> u8 {
    (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8
}

pub(super) fn build_mips(size: usize, level0: Vec<[u8; 4]>) -> Texture {
    let mut mips = vec![level0];
    let mut s = size;
    while s > 1 {
        let prev = &mips[mips.len() - 1];
        let h = s / 2;
        let mut next = vec![[0u8; 4]; h * h];
        for y in 0..h {
            for x in 0..h {
                for c in 0..4 {
                    let sum = prev[2 * y * s + 2 * x][c] as u32
                        + prev[2 * y * s + 2 * x + 1][c] as u32
                        + prev[(2 * y + 1) * s + 2 * x][c] as u32
                        + prev[(2 * y + 1) * s + 2 * x + 1][c] as u32;
                    next[y * h + x][c] = ((sum + 2) / 4) as u8;
                }
            }
        }
        mips.push(next);
        s = h;
    }
    Texture { size, mips: mips.into_iter().map(|m| m.into_iter().map(spread).collect()).collect() }
}

/// Ground texture channels: 0 detail (grass tufts, clods: fbm 8 m .. 0.5 m plus grain), 1 patches
/// (fbm 64 m .. 16 m), 2 crop rows / furrows (per field, along x or y, 1 m or 2 m apart, warped),
/// 3 per-field value (0 on the tracks between fields). Fields: a 4x4 patchwork per tile with warped
/// borders.
pub(super) fn ground_texture() -> &'static Texture {
    static T: OnceLock<Texture> = OnceLock::new();
    T.get_or_init(|| {
        let n = GROUND_TEX_SIZE;
        let field = n / 4;
        let mut px = Vec::with_capacity(n * n);
        for ty in 0..n {
            for tx in 0..n {
                let (x, y) = (tx as f64, ty as f64);
                let detail = 0.8 * fbm(x, y, n, &[32, 16, 8, 4, 2], 11, 2.2) + 0.2 * hash2(tx as i64, ty as i64, 12);
                let patch = fbm(x, y, n, &[256, 128, 64], 21, 2.4);
                let wx = (fbm(x, y, n, &[128, 64], 31, 1.0) - 0.5) * 60.0;
                let wy = (fbm(x, y, n, &[128, 64], 32, 1.0) - 0.5) * 60.0;
                let (fxw, fyw) = ((x + wx).rem_euclid(n as f64), (y + wy).rem_euclid(n as f64));
                let (fi, fj) = ((fxw / field as f64) as i64, (fyw / field as f64) as i64);
                let edge = {
                    let ex = fxw.rem_euclid(field as f64);
                    let ey = fyw.rem_euclid(field as f64);
                    ex.min(field as f64 - ex).min(ey.min(field as f64 - ey))
                };
                let fh = hash2(fi, fj, 41);
                let rows = if fh < 0.5 {
                    let period = if hash2(fi, fj, 42) < 0.6 { 4.0 } else { 8.0 };
                    let along_x = hash2(fi, fj, 43) < 0.5;
                    let warp = (fbm(x, y, n, &[64], 44, 1.0) - 0.5) * 6.0;
                    let coord = if along_x { y } else { x } + warp;
                    0.5 + 0.5 * (TAU * coord / period).sin()
                } else {
                    0.5
                };
                let fieldv = if edge < 3.0 { 0.0 } else { 0.2 + 0.8 * hash2(fi, fj, 45) };
                px.push([to_u8(detail), to_u8(patch), to_u8(rows), to_u8(fieldv)]);
            }
        }
        build_mips(n, px)
    })
}

/// A tileable one-channel 8-bit texture with its mip chain.
pub(super) struct Texture1 {
    pub(super) size: usize,
    pub(super) mips: Vec<Vec<u8>>,
}

impl Texture1 {
    /// Nearest-texel sample at (u, v) in level-0 texels, on mip `m`, in [−0.5, 0.5] (grain needs no
    /// filtering beyond the mip: a texel is at most two pixels where it is used).
    #[inline(always)]
    pub(super) fn nearest(&self, u: f64, v: f64, m: usize) -> f32 {
        let m = m.min(self.mips.len() - 1);
        let s = self.size >> m;
        let mask = s as i64 - 1;
        let inv = 1.0 / (1u64 << m) as f64;
        let (x, y) = ((floor_i(u * inv) & mask) as usize, (floor_i(v * inv) & mask) as usize);
        self.mips[m][y * s + x] as i32 as f32 * (1.0 / 255.0) - 0.5
    }
}

/// Micro-detail texture (grass blades, grit): fbm over 8 .. 1 texels plus grain.
pub(super) fn micro_texture() -> &'static Texture1 {
    static T: OnceLock<Texture1> = OnceLock::new();
    T.get_or_init(|| {
        let n = MICRO_TEX_SIZE;
        let mut level: Vec<u8> = Vec::with_capacity(n * n);
        for ty in 0..n {
            for tx in 0..n {
                let (x, y) = (tx as f64, ty as f64);
                level.push(to_u8(0.7 * fbm(x, y, n, &[8, 4, 2], 61, 2.0) + 0.3 * hash2(tx as i64, ty as i64, 62)));
            }
        }
        let mut mips = vec![level];
        let mut s = n;
        while s > 1 {
            let prev = &mips[mips.len() - 1];
            let h = s / 2;
            let next: Vec<u8> = (0..h * h)
                .map(|i| {
                    let (x, y) = (i % h, i / h);
                    let sum = prev[2 * y * s + 2 * x] as u32
                        + prev[2 * y * s + 2 * x + 1] as u32
                        + prev[(2 * y + 1) * s + 2 * x] as u32
                        + prev[(2 * y + 1) * s + 2 * x + 1] as u32;
                    ((sum + 2) / 4) as u8
                })
                .collect();
            mips.push(next);
            s = h;
        }
        Texture1 { size: n, mips }
    })
}

/// Cloud texture channels: 0 density (fbm 1.5 km .. 48 m, high contrast), 1 thickness (fbm).
pub(super) fn cloud_texture() -> &'static Texture {
    static T: OnceLock<Texture> = OnceLock::new();
    T.get_or_init(|| {
        let n = CLOUD_TEX_SIZE;
        let mut px = Vec::with_capacity(n * n);
        for ty in 0..n {
            for tx in 0..n {
                let (x, y) = (tx as f64, ty as f64);
                let d = fbm(x, y, n, &[128, 64, 32, 16, 8, 4], 51, 1.8);
                let t = fbm(x, y, n, &[64, 32, 16, 8], 52, 1.6);
                px.push([to_u8(d), to_u8(t), 0, 0]);
            }
        }
        build_mips(n, px)
    })
}

impl Texture {
    /// Bilinear sample at (u, v) in level-0 texels, on mip `m`; channels in [0, 1]. Integer
    /// arithmetic on the four channels at once (16-bit lanes of a u64, 8-bit weights).
    #[inline(always)]
    pub(super) fn sample(&self, u: f64, v: f64, m: usize) -> [f32; 4] {
        const LANES: u64 = 0x00ff_00ff_00ff_00ff;
        const HALF: u64 = 0x0080_0080_0080_0080;
        let m = m.min(self.mips.len() - 1);
        let s = self.size >> m;
        let mask = s as i64 - 1;
        let inv = 1.0 / (1u64 << m) as f64;
        let (x, y) = (u * inv - 0.5, v * inv - 0.5);
        let (x0, y0) = (floor_i(x), floor_i(y));
        // f64 -> i32 -> u64: one cvttsd2si (a direct f64 -> u64 cast needs a range fix-up)
        let wx = ((x - x0 as f64) * 256.0) as i32 as u64;
        let wy = ((y - y0 as f64) * 256.0) as i32 as u64;
        let (xa, xb) = ((x0 & mask) as usize, ((x0 + 1) & mask) as usize);
        let (ya, yb) = ((y0 & mask) as usize, ((y0 + 1) & mask) as usize);
        let t = &self.mips[m];
        let (ra, rb) = (&t[ya * s..ya * s + s], &t[yb * s..yb * s + s]);
        let a = ((ra[xa] * (256 - wx) + ra[xb] * wx + HALF) >> 8) & LANES;
        let b = ((rb[xa] * (256 - wx) + rb[xb] * wx + HALF) >> 8) & LANES;
        let c = ((a * (256 - wy) + b * wy + HALF) >> 8) & LANES;
        [0, 1, 2, 3].map(|i| ((c >> (16 * i)) & 0xff) as u32 as i32 as f32 * (1.0 / 255.0))
    }
}
