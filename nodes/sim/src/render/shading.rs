//! Per-frame shading constants: light, sky, smoke optics and the tone curve, computed once per
//! frame.

use super::*;

/// Ground palette: reflectance = base + Σ coef_i · (channel_i − 0.5) (+ large-scale term), and glare.
pub(super) fn palette(kind: GroundKind) -> ([f32; 3], [[f32; 3]; 5], f32) {
    let sc = |c: [f32; 3], s: f32| [c[0] * s, c[1] * s, c[2] * s];
    match kind {
        GroundKind::GreenField => {
            let b = [0.075, 0.14, 0.04];
            (b, [sc(b, 0.7), [0.06, 0.035, 0.0], sc(b, 0.2), [0.10, 0.07, 0.02], sc(b, 0.5)], 0.0)
        }
        GroundKind::DryGrass => {
            let b = [0.26, 0.21, 0.11];
            (b, [sc(b, 0.5), [-0.08, -0.02, -0.04], sc(b, 0.25), sc(b, 0.35), sc(b, 0.35)], 0.0)
        }
        GroundKind::BareSoil => {
            let b = [0.19, 0.13, 0.085];
            (b, [sc(b, 0.7), sc(b, 0.4), sc(b, 0.35), sc(b, 0.3), sc(b, 0.3)], 0.0)
        }
        GroundKind::Concrete => {
            let b = [0.42, 0.41, 0.39];
            (b, [sc(b, 0.18), sc(b, 0.16), [0.0; 3], sc(b, 0.12), sc(b, 0.1)], 0.06)
        }
        GroundKind::Snow => {
            let b = [0.80, 0.82, 0.86];
            (b, [sc(b, 0.06), [-0.05, -0.04, -0.02], sc(b, 0.04), sc(b, 0.03), sc(b, 0.05)], 0.15)
        }
    }
}

pub(super) struct Shade {
    pub(super) sun: [f64; 3],
    pub(super) e_sun: [f32; 3],
    pub(super) zenith: [f32; 3],
    pub(super) horizon: [f32; 3],
    /// Ground radiance coefficients: base, then one per texture channel, then large-scale.
    pub(super) ground: [[f32; 3]; 6],
    pub(super) glare: [f32; 3],
    pub(super) haze_per_m: f64,
    pub(super) tex_per_m: f64,
    pub(super) cloud_lo: f32,
    pub(super) cloud_hi: f32,
    pub(super) cloud_lit: [f32; 3],
    pub(super) k_ext: f64,
    pub(super) g: f32,
    pub(super) shadow_c: f32,
    pub(super) sun_term: [f32; 3],
    pub(super) amb_term: [f32; 3],
    pub(super) exposure: f32,
    pub(super) sun_disc_cos: f32,
    pub(super) clouds_on: bool,
}

impl Shade {
    pub(super) fn new(l: &Look) -> Shade {
        let fin = |v: f64, d: f64| if v.is_finite() { v } else { d };
        let sun = {
            let s = l.sun_dir();
            if s.iter().all(|v| v.is_finite()) {
                s
            } else {
                Look::default().sun_dir()
            }
        };
        let sin_e = sun[2].max(0.0) as f32;
        // the sun reddens toward the horizon
        let warm = smoothstep(0.05, 0.6, sin_e);
        let sun_col = lerp3([1.0, 0.62, 0.35], [1.0, 0.97, 0.92], warm);
        let e_sun = sun_col.map(|c| c * E_SUN * smoothstep(-0.02, 0.05, sin_e));
        let haze_km = fin(l.haze_per_km, 0.2).clamp(0.0, 50.0) as f32;
        let pale = haze_km / (haze_km + HAZE_PALE_PER_KM);
        let day = 0.55 + 0.45 * smoothstep(0.0, 0.5, sin_e);
        let horizon = lerp3(SKY_HORIZON, [0.80, 0.80, 0.80], 0.5 * pale).map(|c| c * day);
        let zenith = lerp3(SKY_ZENITH, SKY_HORIZON, pale).map(|c| c * day);
        let sky_mean = lerp3(zenith, horizon, 0.5);
        let sky_lum = (sky_mean[0] + sky_mean[1] + sky_mean[2]) / 3.0;
        let e_sky = sky_mean.map(|c| c / sky_lum.max(1e-6) * E_SKY * day);
        let e_ground = [0, 1, 2].map(|i| (e_sun[i] * sin_e + e_sky[i]) / std::f32::consts::PI);
        let (base, coef, gloss) = palette(l.ground);
        let tint = l.ground_tint.map(|t| fin(t, 1.0).clamp(0.0, 3.0) as f32);
        let mut ground = [[0.0f32; 3]; 6];
        for i in 0..3 {
            let s = e_ground[i] * tint[i];
            ground[0][i] = base[i] * s;
            for (c, row) in coef.iter().enumerate() {
                ground[c + 1][i] = row[i] * s;
            }
        }
        let mean_albedo = (base[0] * tint[0] + base[1] * tint[1] + base[2] * tint[2]) / 3.0;
        let glare = e_sun.map(|c| c * gloss);
        let cover = fin(l.cloud_cover, 0.0).clamp(0.0, 1.0) as f32;
        // fbm density is about 0.5 ± 0.2: threshold from 0.95 (no clouds) down to 0.2 (overcast)
        let thr = 0.95 - 0.75 * cover;
        let cloud_lit = [0, 1, 2].map(|i| (e_sun[i] * 0.7 + e_sky[i] * 1.3) * CLOUD_ALBEDO / std::f32::consts::PI);
        let albedo = fin(l.smoke_albedo, 0.95).clamp(0.0, 1.0) as f32;
        let stint = l.smoke_tint.map(|t| fin(t, 1.0).clamp(0.0, 2.0) as f32);
        let amb = [0, 1, 2].map(|i| e_sky[i] + GROUND_BOUNCE * mean_albedo * e_ground[i] * std::f32::consts::PI);
        Shade {
            sun,
            e_sun,
            zenith,
            horizon,
            ground,
            glare,
            haze_per_m: haze_km as f64 * 1e-3,
            tex_per_m: 1.0 / (GROUND_TEXEL_M * fin(l.ground_scale, 1.0).clamp(0.05, 20.0)),
            cloud_lo: thr - 0.06,
            cloud_hi: thr + 0.10,
            cloud_lit,
            k_ext: fin(l.extinction_m2pkg, crate::appearance::DEFAULT_EXTINCTION_M2PKG).clamp(1e-3, 1e6),
            g: fin(l.phase_g, 0.45).clamp(-0.95, 0.95) as f32,
            shadow_c: fin(l.self_shadow, 0.6).clamp(0.0, 20.0) as f32,
            sun_term: [0, 1, 2].map(|i| albedo * stint[i] * e_sun[i] / std::f32::consts::PI),
            amb_term: [0, 1, 2].map(|i| albedo * stint[i] * amb[i] / std::f32::consts::PI),
            exposure: fin(l.exposure, 1.0).clamp(1e-3, 100.0) as f32,
            sun_disc_cos: SUN_DISC_RAD.cos() as f32,
            clouds_on: cover > 1e-3,
        }
    }

    /// Background radiance (sky, clouds, ground, haze) of one image row: `y` is the row's normalised
    /// image coordinate, `xs` the pixels' x, `nrm` their |w| (w = forward + x·right + y·down). The
    /// row is cut into runs of ground and sky pixels (at most two for a straight horizon) and each
    /// run is done in passes (geometry, texture fetches, colour) so that the arithmetic vectorises
    /// and the fetches overlap.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn background_row(
        &self,
        fr: &Frame,
        y: f64,
        xs: &[f64],
        nrm: &[f32],
        fpx: f64,
        gtex: &Texture,
        ctex: &Texture,
        sc: &mut RowScratch,
        out: &mut [[f32; 3]],
    ) {
        let b = [fr.f[0] + y * fr.d[0], fr.f[1] + y * fr.d[1], fr.f[2] + y * fr.d[2]];
        let n = xs.len();
        sc.resize(n);
        let is_ground = |i: usize| (b[2] + xs[i] * fr.r[2]) < -1e-6 * nrm[i] as f64;
        let mut i0 = 0;
        while i0 < n {
            let g = is_ground(i0);
            let mut i1 = i0 + 1;
            while i1 < n && is_ground(i1) == g {
                i1 += 1;
            }
            if g {
                self.ground_run(fr, b, &xs[i0..i1], &nrm[i0..i1], fpx, gtex, sc, &mut out[i0..i1]);
            } else {
                // the sky is smooth: shade every other pixel (and the last) and interpolate
                let (mut sx, mut sn, mut so) = (std::mem::take(&mut sc.sub_xs), std::mem::take(&mut sc.sub_nrm), std::mem::take(&mut sc.sub_out));
                sx.clear();
                sn.clear();
                let mut k = i0;
                while k < i1 {
                    sx.push(xs[k]);
                    sn.push(nrm[k]);
                    k += 2;
                }
                let odd_last = (i1 - i0) % 2 == 0;
                if odd_last {
                    sx.push(xs[i1 - 1]);
                    sn.push(nrm[i1 - 1]);
                }
                so.resize(sx.len(), [0.0; 3]);
                self.sky_run(fr, b, &sx, &sn, fpx, ctex, sc, &mut so);
                for k in i0..i1 {
                    let d = k - i0;
                    out[k] = if d % 2 == 0 {
                        so[d / 2]
                    } else if k + 1 < i1 {
                        let (p, q) = (so[d / 2], so[d / 2 + 1]);
                        [0.5 * (p[0] + q[0]), 0.5 * (p[1] + q[1]), 0.5 * (p[2] + q[2])]
                    } else {
                        so[so.len() - 1]
                    };
                }
                (sc.sub_xs, sc.sub_nrm, sc.sub_out) = (sx, sn, so);
            }
            i0 = i1;
        }
    }

    #[allow(clippy::too_many_arguments)]
    pub(super) fn ground_run(&self, fr: &Frame, b: [f64; 3], xs: &[f64], nrm: &[f32], fpx: f64, gtex: &Texture, sc: &mut RowScratch, out: &mut [[f32; 3]]) {
        let n = xs.len();
        let r = fr.r;
        let hk = fr.h * self.tex_per_m / fpx;
        let hk2 = hk * hk;
        let (u, v, lod, haze) = (&mut sc.u[..n], &mut sc.v[..n], &mut sc.lod[..n], &mut sc.cs[..n]);
        // pass 1: ground hit, texture coordinates, footprint, haze
        for i in 0..n {
            let x = xs[i];
            let (wx, wy, wz) = (b[0] + x * r[0], b[1] + x * r[1], b[2] + x * r[2]);
            let inz = 1.0 / -wz;
            let t = fr.h * inz;
            u[i] = (fr.o[0] + t * wx) * self.tex_per_m;
            v[i] = (fr.o[1] + t * wy) * self.tex_per_m;
            let nw = nrm[i] as f64;
            let q = inz * nw;
            lod[i] = 0.5 * rough_log2((hk2 * q * q * q) as f32);
            haze[i] = fast_exp_f32((-self.haze_per_m * t * nw) as f32);
        }
        // pass 2: texture fetches (main, micro-detail where magnified, large-scale every few pixels)
        let nm = gtex.mips.len();
        let mtex = micro_texture();
        let s = &mut sc.s[..n];
        // where the texture is magnified by HALF_RATE_LOD or more (two pixels per texel) the
        // bilinear texture is sampled at every other pixel and interpolated in between
        let raw = &mut sc.raw[..n];
        let half = |i: usize| i % 2 == 1 && i + 1 < n && lod[i - 1] < HALF_RATE_LOD && lod[i + 1] < HALF_RATE_LOD;
        for i in 0..n {
            if !half(i) {
                raw[i] = gtex.sample(u[i], v[i], mip_of(lod[i], nm));
            }
        }
        for i in 0..n {
            if half(i) {
                let (a, b) = (raw[i - 1], raw[i + 1]);
                raw[i] = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), 0.5 * (a[2] + b[2]), 0.5 * (a[3] + b[3])];
            }
        }
        for i in 0..n {
            let mut t = raw[i];
            if lod[i] < MICRO_LOD {
                let m = mtex.nearest(u[i] * MICRO_SCALE, v[i] * MICRO_SCALE, mip_of(lod[i] + MICRO_LOD_SHIFT, mtex.mips.len()));
                t[0] += MICRO_WEIGHT * m * ((MICRO_LOD - lod[i]).min(1.0));
            }
            s[i] = t;
        }
        let large = &mut sc.large;
        large.clear();
        let inv_l = 1.0 / GROUND_LARGE_SCALE;
        let mut i = 0;
        loop {
            let ic = i.min(n - 1);
            large.push(gtex.sample(u[ic] * inv_l, v[ic] * inv_l, mip_of(lod[ic] - GROUND_LARGE_LOD_SHIFT, nm))[1]);
            if ic == n - 1 {
                break;
            }
            i += LARGE_STEP_PX;
        }
        large.push(large[large.len() - 1]);
        // pass 3: colour, glare, haze
        let g = &self.ground;
        let inv_step = 1.0 / LARGE_STEP_PX as f32;
        for i in 0..n {
            let f = i as f32 * inv_step;
            let k0 = f as usize;
            let lg = large[k0] + (large[k0 + 1] - large[k0]) * (f - k0 as f32);
            let t = s[i];
            let mut c = [0.0f32; 3];
            for ch in 0..3 {
                let val =
                    g[0][ch] + g[1][ch] * (t[0] - 0.5) + g[2][ch] * (t[1] - 0.5) + g[3][ch] * (t[2] - 0.5) + g[4][ch] * (t[3] - 0.5) + g[5][ch] * (lg - 0.5);
                c[ch] = val.max(0.0);
            }
            if self.glare[0] > 0.0 {
                let x = xs[i];
                let (wx, wy, wz) = (b[0] + x * r[0], b[1] + x * r[1], b[2] + x * r[2]);
                let cs = ((wx * self.sun[0] + wy * self.sun[1] - wz * self.sun[2]) / nrm[i] as f64).max(0.0) as f32;
                let lobe = cs.powi(GLARE_EXPONENT);
                for ch in 0..3 {
                    c[ch] += self.glare[ch] * lobe;
                }
            }
            let a = haze[i];
            out[i] = [0, 1, 2].map(|ch| c[ch] * a + self.horizon[ch] * (1.0 - a));
        }
    }

    #[allow(clippy::too_many_arguments)]
    pub(super) fn sky_run(&self, fr: &Frame, b: [f64; 3], xs: &[f64], nrm: &[f32], fpx: f64, ctex: &Texture, sc: &mut RowScratch, out: &mut [[f32; 3]]) {
        let n = xs.len();
        let r = fr.r;
        let cloud_h = (CLOUD_BASE_M - fr.o[2]).max(1.0);
        let cloud_k2 = 1.0 / (CLOUD_TEXEL_M * fpx * CLOUD_TEXEL_M * fpx);
        let inv_texel = 1.0 / CLOUD_TEXEL_M;
        let (u, v, lod, dist, cs_) = (&mut sc.u[..n], &mut sc.v[..n], &mut sc.lod[..n], &mut sc.dist[..n], &mut sc.cs[..n]);
        // pass 1: gradient, sun glow, cloud-layer coordinates
        for i in 0..n {
            let x = xs[i];
            let (wx, wy, wz) = (b[0] + x * r[0], b[1] + x * r[1], b[2] + x * r[2]);
            let inv = 1.0 / nrm[i] as f64;
            let wzn = wz * inv;
            let e = wzn.max(0.0) as f32;
            let t = 1.0 - e;
            let t2 = t * t;
            let hz = t2 * t2 * t;
            let mut c = lerp3(self.zenith, self.horizon, hz);
            let cs = ((wx * self.sun[0] + wy * self.sun[1] + wz * self.sun[2]) * inv) as f32;
            let cp = cs.max(0.0);
            let c2 = cp * cp;
            let c4 = c2 * c2;
            let c8 = c4 * c4;
            let c16 = c8 * c8;
            let c32 = c16 * c16;
            let c64 = c32 * c32;
            let disc = if cs > self.sun_disc_cos { SUN_DISC_RADIANCE } else { 0.0 };
            let glow = 0.12 * c8 * (0.5 + hz) + 0.5 * c64 + disc;
            for ch in 0..3 {
                c[ch] += self.e_sun[ch] * (1.0 / E_SUN) * glow;
            }
            out[i] = c;
            cs_[i] = cp;
            // cloud layer (NaN-free: rays below CLOUD_MIN_ELEVATION get lod = +inf and are skipped)
            let tc = cloud_h / wz.max(1e-9);
            u[i] = (fr.o[0] + tc * wx) * inv_texel;
            v[i] = (fr.o[1] + tc * wy) * inv_texel;
            let d = tc * nrm[i] as f64;
            dist[i] = d;
            lod[i] = if wzn > CLOUD_MIN_ELEVATION { 0.5 * rough_log2((d * d * cloud_k2 / wzn) as f32) } else { f32::INFINITY };
        }
        if !self.clouds_on {
            return;
        }
        // pass 2: cloud fetches and blend
        let nm = ctex.mips.len();
        let inv_w = 1.0 / (self.cloud_hi - self.cloud_lo);
        for i in 0..n {
            if lod[i] == f32::INFINITY {
                continue;
            }
            let s = ctex.sample(u[i], v[i], mip_of(lod[i], nm));
            let tt = ((s[0] - self.cloud_lo) * inv_w).clamp(0.0, 1.0);
            let d = tt * tt * (3.0 - 2.0 * tt);
            if d > 0.0 {
                let a = d * fast_exp(-self.haze_per_m * CLOUD_HAZE_FACTOR * dist[i]) as f32;
                let shade = 1.0 - 0.45 * s[1] * d;
                let fwd = 1.0 + 0.6 * cs_[i] * cs_[i];
                let c = &mut out[i];
                for ch in 0..3 {
                    c[ch] += (self.cloud_lit[ch] * shade * fwd - c[ch]) * a;
                }
            }
        }
    }
}

/// Per-row scratch arrays of the background passes.
#[derive(Debug, Clone, Default)]
pub(super) struct RowScratch {
    pub(super) u: Vec<f64>,
    pub(super) v: Vec<f64>,
    pub(super) dist: Vec<f64>,
    pub(super) lod: Vec<f32>,
    pub(super) cs: Vec<f32>,
    pub(super) s: Vec<[f32; 4]>,
    pub(super) raw: Vec<[f32; 4]>,
    pub(super) large: Vec<f32>,
    pub(super) sub_xs: Vec<f64>,
    pub(super) sub_nrm: Vec<f32>,
    pub(super) sub_out: Vec<[f32; 3]>,
}

impl RowScratch {
    pub(super) fn resize(&mut self, n: usize) {
        if self.u.len() < n {
            self.u.resize(n, 0.0);
            self.v.resize(n, 0.0);
            self.dist.resize(n, 0.0);
            self.lod.resize(n, 0.0);
            self.cs.resize(n, 0.0);
            self.s.resize(n, [0.0; 4]);
            self.raw.resize(n, [0.0; 4]);
        }
    }
}

/// Mip level for a level-of-detail `lod` (log2 of the footprint in texels), rounded.
#[inline]
pub(super) fn mip_of(lod: f32, n: usize) -> usize {
    if lod <= 0.5 {
        0
    } else {
        ((lod.min(64.0) + 0.5) as i32 as usize).min(n - 1)
    }
}

/// The tone curve: scene-linear (after exposure) to sRGB 8-bit, with a soft shoulder above
/// `TONE_KNEE` that reaches white asymptotically.
pub(super) fn tone_table() -> &'static [u8] {
    static T: OnceLock<Vec<u8>> = OnceLock::new();
    T.get_or_init(|| {
        (0..TONE_LUT_N)
            .map(|i| {
                let x = (i as f32 + 0.5) * TONE_MAX / TONE_LUT_N as f32;
                let w = 1.0 - TONE_KNEE;
                let y = if x < TONE_KNEE { x } else { TONE_KNEE + w * (1.0 - (-(x - TONE_KNEE) / w).exp()) };
                let s = if y <= 0.003_130_8 { 12.92 * y } else { 1.055 * y.powf(1.0 / 2.4) - 0.055 };
                (s.clamp(0.0, 1.0) * 255.0 + 0.5) as u8
            })
            .collect()
    })
}

/// Standard-normal quantiles for the sensor noise.
pub(super) fn noise_table() -> &'static [f32] {
    static T: OnceLock<Vec<f32>> = OnceLock::new();
    T.get_or_init(|| {
        // inverse CDF by bisection on erf: exact enough and deterministic
        (0..NOISE_TABLE_N)
            .map(|i| {
                let p = (i as f64 + 0.5) / NOISE_TABLE_N as f64;
                let (mut lo, mut hi) = (-6.0f64, 6.0f64);
                for _ in 0..60 {
                    let mid = 0.5 * (lo + hi);
                    if 0.5 * (1.0 + erf(mid / SQRT_2)) < p {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                (0.5 * (lo + hi)) as f32
            })
            .collect()
    })
}
