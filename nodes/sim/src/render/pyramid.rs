//! The column pyramid: smoke column density over the image at a few resolutions, refined where
//! the smoke is.

use super::*;

#[derive(Debug, Clone, Default)]
pub(super) struct Level {
    /// Output pixels per sample, as a power of two.
    pub(super) shift: u32,
    pub(super) border: usize,
    /// Storage size (interior + 2·border).
    pub(super) sx: usize,
    pub(super) sy: usize,
    /// Normalised image coordinates of the storage columns / rows.
    pub(super) xs: Vec<f64>,
    pub(super) ys: Vec<f64>,
    /// 1 / |w| per sample.
    pub(super) invn: Vec<f64>,
    pub(super) col: Vec<f32>,
    pub(super) used: bool,
    /// Ray length to the ground per sample for the current frame (`SKY_RAY_M` for sky), filled on
    /// first use in a frame.
    pub(super) sg: Vec<f64>,
    pub(super) sg_valid: bool,
    /// f32 copies of `xs`, `invn` and `sg` for the vectorised loop.
    pub(super) xs32: Vec<f32>,
    pub(super) invn32: Vec<f32>,
    pub(super) sg32: Vec<f32>,
}

impl Level {
    pub(super) fn fill_ground_s(&mut self, fr: &Frame) {
        if self.sg_valid {
            return;
        }
        self.sg.resize(self.sx * self.sy, SKY_RAY_M);
        for j in 0..self.sy {
            let wz_row = fr.f[2] + self.ys[j] * fr.d[2];
            for i in 0..self.sx {
                let idx = j * self.sx + i;
                let wz = (wz_row + self.xs[i] * fr.r[2]) * self.invn[idx];
                self.sg[idx] = fr.ground_s(wz);
            }
        }
        self.sg32.clear();
        self.sg32.extend(self.sg.iter().map(|&v| v as f32));
        self.sg_valid = true;
    }

    pub(super) fn new(k: &Intrinsics, shift: u32, border: usize) -> Level {
        let step = (1u64 << shift) as f64;
        let nx = (k.width as usize).div_ceil(1 << shift);
        let ny = (k.height as usize).div_ceil(1 << shift);
        let (sx, sy) = (nx + 2 * border, ny + 2 * border);
        let xs: Vec<f64> = (0..sx).map(|i| (((i as f64 - border as f64) + 0.5) * step - k.cx) / k.fx).collect();
        let ys: Vec<f64> = (0..sy).map(|j| (((j as f64 - border as f64) + 0.5) * step - k.cy) / k.fy).collect();
        let mut invn = Vec::with_capacity(sx * sy);
        for y in &ys {
            for x in &xs {
                invn.push(1.0 / (1.0 + x * x + y * y).sqrt());
            }
        }
        let xs32 = xs.iter().map(|&v| v as f32).collect();
        let invn32 = invn.iter().map(|&v| v as f32).collect();
        Level { shift, border, sx, sy, xs, ys, invn, col: vec![0.0; sx * sy], used: false, sg: vec![], sg_valid: false, xs32, invn32, sg32: vec![] }
    }
}

#[derive(Debug, Clone, Default)]
pub(super) struct Pyramid {
    pub(super) k: Option<Intrinsics>,
    pub(super) l_min: usize,
    pub(super) levels: Vec<Level>,
}

/// Interpolation table from a coarse level (border `bc`, `nc` storage samples) to the next finer one
/// (`nf` storage samples, border `bf`): per fine sample, the two coarse samples and their weights.
pub(super) fn interp_table(nf: usize, bf: usize, bc: usize, nc: usize) -> Vec<(usize, usize, f32, f32)> {
    (0..nf)
        .map(|a| {
            let c = (a as f64 - bf as f64) / 2.0 - 0.25;
            let k0 = floor_i(c);
            let w1 = (c - k0 as f64) as f32;
            let i0 = (k0 + bc as i64).clamp(0, nc as i64 - 1) as usize;
            let i1 = (k0 + 1 + bc as i64).clamp(0, nc as i64 - 1) as usize;
            (i0, i1, 1.0 - w1, w1)
        })
        .collect()
}

impl Pyramid {
    pub(super) fn ensure(&mut self, k: &Intrinsics, l_min: usize) {
        if self.k.as_ref() == Some(k) && self.l_min == l_min {
            return;
        }
        self.levels.clear();
        for l in 0..=MAX_LEVEL {
            let n = (k.width.min(k.height) as usize).div_ceil(1 << l);
            if l > l_min && n < 2 {
                break;
            }
            if l < l_min {
                self.levels.push(Level::default());
            } else {
                self.levels.push(Level::new(k, l as u32, if l == 0 { 0 } else { LEVEL_BORDER }));
            }
        }
        self.k = Some(*k);
        self.l_min = l_min;
    }

    pub(super) fn clear(&mut self) {
        for lv in &mut self.levels {
            lv.sg_valid = false;
            if lv.used {
                lv.col.iter_mut().for_each(|c| *c = 0.0);
                lv.used = false;
            }
        }
    }

    /// Adds every coarse level into the next finer one, down to `l_min`.
    pub(super) fn cascade(&mut self, tmp: &mut Vec<f32>) {
        for l in (self.l_min + 1..self.levels.len()).rev() {
            if !self.levels[l].used {
                continue;
            }
            let (fine, coarse) = self.levels.split_at_mut(l);
            let (f, c) = (&mut fine[l - 1], &coarse[0]);
            let tx = interp_table(f.sx, f.border, c.border, c.sx);
            let ty = interp_table(f.sy, f.border, c.border, c.sy);
            tmp.resize(c.sx, 0.0);
            for (b, &(r0, r1, w0, w1)) in ty.iter().enumerate() {
                let (ra, rb) = (&c.col[r0 * c.sx..(r0 + 1) * c.sx], &c.col[r1 * c.sx..(r1 + 1) * c.sx]);
                for ((t, a), bb) in tmp.iter_mut().zip(ra).zip(rb) {
                    *t = w0 * a + w1 * bb;
                }
                let row = &mut f.col[b * f.sx..(b + 1) * f.sx];
                for (v, &(c0, c1, u0, u1)) in row.iter_mut().zip(&tx) {
                    *v += u0 * tmp[c0] + u1 * tmp[c1];
                }
            }
            f.used = true;
        }
    }
}

/// What one splat pass did (for benchmarks and tests).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SplatStats {
    /// Puffs considered.
    pub puffs: usize,
    /// Puffs and images splatted (not culled).
    pub blobs: usize,
    /// Samples evaluated, all levels.
    pub samples: u64,
}

pub(super) struct SplatCfg {
    pub(super) eps_kgpm2: f64,
    pub(super) samples_per_sigma: f64,
    /// Refine the level of puffs cut by the ground at grazing angles (see `splat_plume`) by at most
    /// 1 / `grazing_floor` (1: not at all).
    pub(super) grazing_floor: f64,
}

/// One puff or image in camera coordinates, ready to splat.
pub(super) struct Blob {
    pub(super) c: [f64; 3],
    pub(super) amp: f64,
    pub(super) inv2s2: f64,
    pub(super) kerf: f64,
    pub(super) rad: f64,
    pub(super) lo: bool,
    pub(super) hi: bool,
}

pub(super) fn splat_plume(pyr: &mut Pyramid, puffs: &[Puff], fr: &Frame, cfg: &SplatCfg) -> SplatStats {
    let k = match pyr.k {
        Some(k) => k,
        None => return SplatStats::default(),
    };
    let fmin = k.fx.min(k.fy);
    let top = pyr.levels.len() - 1;
    let tab = erf_table();
    let mut st = SplatStats { puffs: puffs.len(), ..Default::default() };
    let eps = cfg.eps_kgpm2.max(1e-30);
    for p in puffs {
        let s2 = p.sigma2;
        if !(s2 > 0.0 && p.mass_kg > 0.0) {
            continue;
        }
        let amp = p.mass_kg / (TAU * s2);
        if !(amp > eps) {
            continue;
        }
        let sigma = s2.sqrt();
        let rad = sigma * (2.0 * (amp / eps).ln()).sqrt();
        let real = fr.cam(p.pos);
        let img = fr.cam([p.pos[0], p.pos[1], -p.pos[2]]);
        let real_on = real[2] > -rad;
        let img_on = p.pos[2] < rad && img[2] > -rad;
        if !(real_on || img_on) {
            continue;
        }
        // the real puff is nearer than its image (the camera is above the ground)
        let dist = norm(real).max(sigma);
        // a puff that reaches the ground, seen at a grazing angle, is cut by the ground along a line
        // that sweeps through it over an angle h/dist times its own angular size (the ground hit
        // distance changes as dist²/h per radian): sample that finer
        let graze = if p.pos[2] < rad { (fr.h / dist).clamp(cfg.grazing_floor, 1.0) } else { 1.0 };
        let spx = fmin * sigma / dist * graze / cfg.samples_per_sigma;
        let lvl = if spx > 1.0 { (rough_log2(spx as f32).floor().max(0.0)) as usize } else { 0 };
        let lvl = lvl.clamp(pyr.l_min, top);
        let base = Blob { c: real, amp, inv2s2: 0.5 / s2, kerf: 1.0 / (SQRT_2 * sigma), rad, lo: false, hi: p.pos[2] < rad };
        let lv = &mut pyr.levels[lvl];
        if real_on {
            let b = Blob { lo: dot(real, real) < 2.0 * rad * rad, ..base };
            st.samples += splat_blob(lv, &k, fr, &b, tab);
            st.blobs += 1;
        }
        if img_on {
            let b = Blob { c: img, lo: dot(img, img) < 2.0 * rad * rad, hi: true, ..base };
            st.samples += splat_blob(lv, &k, fr, &b, tab);
            st.blobs += 1;
        }
    }
    st
}

/// The normalised image coordinates (along one axis, within [lo, hi]) of rays that can hit a sphere
/// of radius `rad` at camera coordinates (`a` across, `z` forward): x such that the plane through the
/// camera containing the other image axis and the ray x meets the sphere, i.e.
/// (a − x·z)² ≤ rad²·(1 + x²). Exact for a sphere in front (z > rad: one interval between the
/// tangent planes), conservative when it reaches the camera's image plane (two half-lines, hulled
/// within [lo, hi]). `None`: no ray within [lo, hi] hits it.
pub(super) fn axis_range(a: f64, z: f64, rad: f64, lo: f64, hi: f64) -> Option<(f64, f64)> {
    let qa = z * z - rad * rad;
    let disc = a * a + qa; // (a² + z² − rad²); roots exist when ≥ 0
    if disc < 0.0 {
        return Some((lo, hi)); // the camera is inside the sphere's cylinder: every x
    }
    if qa.abs() < 1e-12 * rad * rad {
        return Some((lo, hi));
    }
    let sq = rad * disc.sqrt();
    let (r1, r2) = ((a * z - sq) / qa, (a * z + sq) / qa);
    let (r1, r2) = if r1 <= r2 { (r1, r2) } else { (r2, r1) };
    if qa > 0.0 {
        // between the roots
        let (l, h) = (r1.max(lo), r2.min(hi));
        if l <= h {
            Some((l, h))
        } else {
            None
        }
    } else {
        // outside the roots: (−∞, r1] ∪ [r2, ∞)
        let left = if r1 >= lo { Some((lo, r1.min(hi))) } else { None };
        let right = if r2 <= hi { Some((r2.max(lo), hi)) } else { None };
        match (left, right) {
            (Some(l), Some(r)) => Some((l.0, r.1)),
            (Some(l), None) => Some(l),
            (None, Some(r)) => Some(r),
            (None, None) => None,
        }
    }
}

/// Storage index range of a level covering normalised coordinates [lo, hi] along one axis.
#[inline]
pub(super) fn index_range(lo: f64, hi: f64, f: f64, c: f64, shift: u32, border: usize, n: usize) -> (usize, usize) {
    let step = (1u64 << shift) as f64;
    let a = floor_i((lo * f + c) / step - 0.5) + border as i64;
    let b = floor_i((hi * f + c) / step - 0.5) + 1 + border as i64;
    (a.clamp(0, n as i64) as usize, (b + 1).clamp(0, n as i64) as usize)
}

pub(super) fn splat_blob(lv: &mut Level, k: &Intrinsics, fr: &Frame, b: &Blob, tab: &[f64]) -> u64 {
    let [cx, cy, cz] = b.c;
    let r2 = cx * cx + cy * cy + cz * cz;
    // the level's extent in normalised coordinates, half a sample beyond its outer samples
    let (hx, hy) = (0.5 * (1u64 << lv.shift) as f64 / k.fx, 0.5 * (1u64 << lv.shift) as f64 / k.fy);
    let (xlo, xhi) = (lv.xs[0] - hx, lv.xs[lv.sx - 1] + hx);
    let (ylo, yhi) = (lv.ys[0] - hy, lv.ys[lv.sy - 1] + hy);
    let (xr, yr) = match (axis_range(cx, cz, b.rad, xlo, xhi), axis_range(cy, cz, b.rad, ylo, yhi)) {
        (Some(x), Some(y)) => (x, y),
        _ => return 0,
    };
    let (i0, i1) = index_range(xr.0, xr.1, k.fx, k.cx, lv.shift, lv.border, lv.sx);
    let (j0, j1) = index_range(yr.0, yr.1, k.fy, k.cy, lv.shift, lv.border, lv.sy);
    if i0 >= i1 || j0 >= j1 {
        return 0;
    }
    lv.used = true;
    if b.hi {
        lv.fill_ground_s(fr);
    }
    let rad2 = b.rad * b.rad;
    match (b.lo, b.hi) {
        (false, false) => splat_rows_f32::<false>(lv, fr, b, (i0, i1, j0, j1)),
        (true, false) => splat_rows::<true, false>(lv, fr, b, r2, rad2, (i0, i1, j0, j1), tab),
        (false, true) => splat_rows_f32::<true>(lv, fr, b, (i0, i1, j0, j1)),
        (true, true) => splat_rows::<true, true>(lv, fr, b, r2, rad2, (i0, i1, j0, j1), tab),
    }
    ((i1 - i0) * (j1 - j0)) as u64
}

/// erf in f32 without branches or tables (Abramowitz & Stegun 7.1.26, |error| < 1.5e-7 plus f32
/// rounding), so that the common splat loop vectorises.
#[inline(always)]
pub(super) fn erf_f32(x: f32) -> f32 {
    let ax = x.abs().min(8.0);
    let t = 1.0 / (1.0 + 0.327_591_1 * ax);
    let y = 1.0 - (((((1.061_405_4 * t - 1.453_152) * t) + 1.421_413_8) * t - 0.284_496_74) * t + 0.254_829_6) * t * fast_exp_f32(-ax * ax);
    y.copysign(x)
}

/// The common inner loop, in f32 and branch-free so that it vectorises: a puff in front of the
/// camera (no lower erf), with (`HI`) or without the upper erf at the ground hit. The perpendicular
/// distance comes from the cross product r × w (no cancellation for far puffs).
#[inline(always)]
pub(super) fn splat_rows_f32<const HI: bool>(lv: &mut Level, fr: &Frame, b: &Blob, rect: (usize, usize, usize, usize)) {
    let (i0, i1, j0, j1) = rect;
    let [cx, cy, cz] = b.c;
    let sx = lv.sx;
    let (amp, inv2s2, kerf, rad2) = (b.amp as f32, b.inv2s2 as f32, b.kerf as f32, (b.rad * b.rad) as f32);
    let _ = fr;
    // camera coordinates: w = (x, y, 1); r × w = (cy − cz·y, cz·x − cx, cx·y − cy·x)
    for j in j0..j1 {
        let y = lv.ys[j];
        let (c0, c2y) = ((cy - cz * y) as f32, (cx * y) as f32);
        let a_row = (cz + cy * y) as f32;
        let (czf, cxf, cyf) = (cz as f32, cx as f32, cy as f32);
        let base = j * sx;
        let invn = &lv.invn32[base + i0..base + i1];
        let xs = &lv.xs32[i0..i1];
        let sg = if HI { &lv.sg32[base + i0..base + i1] } else { &lv.invn32[base + i0..base + i1] };
        let out = &mut lv.col[base + i0..base + i1];
        for (((o, &x), &inv), &smax) in out.iter_mut().zip(xs).zip(invn).zip(sg) {
            let c1 = czf * x - cxf;
            let c2 = c2y - cyf * x;
            let perp2 = (c0 * c0 + c1 * c1 + c2 * c2) * inv * inv;
            let mut v = amp * fast_exp_f32(-perp2 * inv2s2);
            if HI {
                let sc = (a_row + cxf * x) * inv;
                v *= 0.5 * (1.0 + erf_f32((smax - sc) * kerf));
            }
            *o += if perp2 > rad2 { 0.0 } else { v };
        }
    }
}

/// The inner loop: the analytic line integral of one Gaussian at every sample of a rectangle.
/// `LO`: the puff reaches behind the camera (lower erf); `HI`: it reaches below the ground (upper
/// erf at the ground hit).
#[inline(always)]
pub(super) fn splat_rows<const LO: bool, const HI: bool>(
    lv: &mut Level,
    fr: &Frame,
    b: &Blob,
    r2: f64,
    rad2: f64,
    rect: (usize, usize, usize, usize),
    tab: &[f64],
) {
    let (i0, i1, j0, j1) = rect;
    let [cx, cy, cz] = b.c;
    let sx = lv.sx;
    let _ = fr;
    for j in j0..j1 {
        let y = lv.ys[j];
        let a_row = cz + cy * y;
        let invn = &lv.invn[j * sx + i0..j * sx + i1];
        let sg = if HI { &lv.sg[j * sx + i0..j * sx + i1] } else { &lv.invn[j * sx + i0..j * sx + i1] };
        let xs = &lv.xs[i0..i1];
        let out = &mut lv.col[j * sx + i0..j * sx + i1];
        for (((o, &x), &inv), &smax) in out.iter_mut().zip(xs).zip(invn).zip(sg) {
            let sc = (a_row + cx * x) * inv;
            let perp2 = r2 - sc * sc;
            if perp2 > rad2 {
                continue;
            }
            let mut v = b.amp * fast_exp_f32((-perp2 * b.inv2s2) as f32) as f64;
            if LO || HI {
                let lo = if LO { erf_fast(-sc * b.kerf, tab) } else { -1.0 };
                let hi = if HI { erf_fast((smax - sc) * b.kerf, tab) } else { 1.0 };
                v *= 0.5 * (hi - lo);
            }
            *o += v as f32;
        }
    }
}
