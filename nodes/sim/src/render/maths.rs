//! Small maths: the functions the shading and the column integrals share.

use super::*;

#[inline]
pub(super) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline]
pub(super) fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}
pub(super) fn normalize(a: [f64; 3]) -> [f64; 3] {
    let n = norm(a);
    [a[0] / n, a[1] / n, a[2] / n]
}

/// floor as an integer without a libm call (baseline x86-64 has no SSE4.1 `roundsd`).
#[inline]
pub(super) fn floor_i(x: f64) -> i64 {
    let i = x as i64;
    if (i as f64) > x {
        i - 1
    } else {
        i
    }
}

/// exp(x) for x ≤ 0 (clamped at −700), relative error < 2e-7: 2^x split into integer and fraction,
/// the fraction centred on 0 and a degree-6 Taylor polynomial.
#[inline]
pub(super) fn fast_exp(x: f64) -> f64 {
    let x = if x < -700.0 { -700.0 } else { x };
    let t = x * LOG2_E;
    let ti = t as i64; // toward zero: t − ti in (−1, 0] for t ≤ 0
    let f = t - ti as f64 + 0.5;
    let g = f * std::f64::consts::LN_2;
    let p = 1.0 + g * (1.0 + g * (0.5 + g * (1.0 / 6.0 + g * (1.0 / 24.0 + g * (1.0 / 120.0 + g * (1.0 / 720.0))))));
    p * f64::from_bits(((ti + 1023) as u64) << 52) * FRAC_1_SQRT_2
}

/// exp(x) for x ≤ 0 in f32 (clamped at −87), relative error < 1e-5, for shading, haze and the
/// splat loop. Rounding by the 1.5·2^23 trick and exponent bits by integer arithmetic: no float to
/// int conversion, so loops using it vectorise.
#[inline(always)]
pub(super) fn fast_exp_f32(x: f32) -> f32 {
    const ROUND: f32 = 12_582_912.0; // 1.5 · 2^23
    let t = x.max(-87.0) * std::f32::consts::LOG2_E;
    let r = t + ROUND;
    let n = r - ROUND;
    let g = (t - n) * std::f32::consts::LN_2; // in [−ln2/2, ln2/2]
    let p = 1.0 + g * (1.0 + g * (0.5 + g * (1.0 / 6.0 + g * (1.0 / 24.0 + g * (1.0 / 120.0)))));
    let e = r.to_bits().wrapping_sub(0x4B40_0000).wrapping_add(127) << 23;
    p * f32::from_bits(e)
}

pub(super) fn erf_table() -> &'static [f64] {
    static T: OnceLock<Vec<f64>> = OnceLock::new();
    T.get_or_init(|| {
        let n = (2.0 * ERF_TABLE_MAX * ERF_TABLE_STEPS_PER_UNIT) as usize + 1;
        (0..n).map(|i| erf(i as f64 / ERF_TABLE_STEPS_PER_UNIT - ERF_TABLE_MAX)).collect()
    })
}

#[inline]
pub(super) fn erf_fast(t: f64, tab: &[f64]) -> f64 {
    let u = (t + ERF_TABLE_MAX) * ERF_TABLE_STEPS_PER_UNIT;
    if u <= 0.0 {
        return -1.0;
    }
    let i = u as usize;
    if i + 1 >= tab.len() {
        return 1.0;
    }
    let f = u - i as f64;
    tab[i] + f * (tab[i + 1] - tab[i])
}

#[inline]
pub(super) fn smoothstep(a: f32, b: f32, x: f32) -> f32 {
    let t = ((x - a) / (b - a)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

#[inline]
pub(super) fn lerp3(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t]
}

/// log2 from the float's exponent and a linear mantissa (error < 0.09): enough to pick a mip level.
#[inline]
pub(super) fn rough_log2(x: f32) -> f32 {
    let b = x.max(1e-30).to_bits();
    let e = ((b >> 23) & 0xff) as i32 - 127;
    let m = f32::from_bits((b & 0x007f_ffff) | 0x3f80_0000);
    e as f32 + (m - 1.0)
}
