//! Camera renderer: RGB frames of sky, ground and smoke, ground-truth smoke masks and column-density
//! images, for the gimbal camera, the observer and DRL training (the role Unreal Engine plays for
//! the paper).
//!
//! # API
//!
//! | call | output |
//! |---|---|
//! | `Renderer::new(intrinsics)` | a renderer with reusable buffers; RGB frames have `intrinsics`' size |
//! | `render_rgb(&mut self, plume, pose, look, seed_for_noise, &mut Vec<u8>)` | RGB8, row-major, 3 bytes/pixel, no padding |
//! | `render_mask(&mut self, plume, pose, intrinsics, threshold_kgpm2, &mut Vec<u8>)` | mono8 at `intrinsics`' size: 255 where the ray's column density ≥ threshold, else 0 |
//! | `column_image(&mut self, plume, pose, intrinsics) -> &[f32]` | column density per pixel, kg/m², row-major |
//! | `exact_column_kgpm2(plume, pose, intrinsics, u, v)` | the reference: `Plume::column_density` along one pixel's ray |
//! | `write_png(path, width, height, data, channels)` | PNG file, gray (1), RGB (3) or RGBA (4) |
//!
//! # Smoke: column density by multi-resolution splatting
//!
//! The smoke is the plume's Gaussian puffs, each with its ground image (z → −z), as in
//! `Plume::column_density`: a pixel's column density τ is the sum over puffs and images of the
//! analytic line integral of the Gaussian along the pixel's ray from the camera (s = 0; the lower
//! erf handles puffs around or behind the camera, so the camera can be inside the plume) to the
//! ground hit (s = `h / −ŵz`; infinity for sky rays). Instead of summing every puff at every pixel,
//! each puff is splatted:
//!
//! - **Cull.** A puff's largest column along any line is its full-line peak m / (2π σ²). Where that is
//!   below the cull threshold ε the puff is skipped; otherwise its footprint is the cone of rays that
//!   pass within R = σ·√(2 ln(peak/ε)) of its centre (outside it the contribution is below ε). The image
//!   is skipped when the puff is higher than R (its part above ground is then below ε) or when it is
//!   behind the camera.
//! - **Footprint.** The screen rectangle of the R-sphere, from the planes through the camera tangent to
//!   it (exact for a sphere in front); when the sphere reaches the camera's image plane (Z ≤ R: the
//!   camera is in or beside the puff) the same planes bound it conservatively by half-planes, and a
//!   camera inside the sphere gets the whole screen — such puffs are never dropped.
//! - **Level.** The puff is evaluated on a pyramid level 2^L times coarser than the output, the coarsest
//!   at which its projected σ (f·σ / max(distance, σ): the angular scale of its column, also for a
//!   camera inside it) still spans `samples_per_sigma` samples. The column of a near or inside puff is
//!   smooth, so the puffs that cover the whole screen cost a few hundred samples. Each sample is the
//!   exact analytic integral along that sample's ray (f64, a fast exp and a tabulated erf, both
//!   ≤ 2e-6 relative). The levels are then added from coarse to fine with bilinear upsampling (each
//!   level has a 2-sample border so that edges interpolate and never clamp).
//!
//! Cull thresholds: masks use ε = `MASK_CULL_FRACTION` × threshold (1e-3: even a pixel on the edge of
//! a hundred footprints at once loses less than 10 % of the threshold, and a pixel is only near a
//! handful of edges); RGB frames use ε = `RGB_CULL_OPTICAL_DEPTH` / k_ext (a transmittance change of
//! 0.2 %, under half an 8-bit level); `column_image` uses `COLUMN_CULL_KGPM2`. The splat against the
//! exact per-pixel `Plume::column_density` is a test (in the plume, from beside it, from 40 m up).
//!
//! - **Grazing ground cut.** A puff that reaches the ground, seen from low down, is cut by the ground
//!   along a line that sweeps through it h/d times faster than its own angular size (camera height h,
//!   distance d); `column_image` samples such puffs that much finer, masks and RGB frames do not (see
//!   `MASK_GRAZING_FLOOR`).
//!
//! RGB frames evaluate the smoke at half resolution (pyramid level 1; smoke is smooth) and upsample
//! transmittance and in-scattered radiance bilinearly; masks and column images use their own
//! resolution (level 0); samples per σ: 3 for `column_image`, 2 for masks and RGB.
//!
//! # Shading model (cheap, single-scattering-inspired; what it leaves out is listed below)
//!
//! - Transmittance T = exp(−k_ext·τ); colour = T·background + (1 − T)·L_smoke.
//! - L_smoke = ω·tint·[E_sun·P(θ)·S(τ) + E_amb·A(τ)] / π, with ω the single-scattering albedo,
//!   P = (1 − `HG_MIX`) + `HG_MIX`·4π·P_HG(g, θ) the Henyey–Greenstein phase function blended with an
//!   isotropic part (multiple scattering in dense smoke isotropises the light; pure HG would make
//!   smoke seen with the sun behind the camera far too dark), E_amb the sky light plus a share of the
//!   light reflected by the ground.
//! - Self-shadowing S(τ): the sun reaches a scattering point at optical depth t along the view
//!   through an optical depth assumed to be c·t (c = `Look::self_shadow`); averaging exp(−c·t) over
//!   the scattering points, weighted by what the camera sees of each (e^−t), gives
//!   (1 − T)·S = (1 − T^(1+c)) / (1 + c). Thin smoke (τ → 0) is fully lit,
//!   the dense core tends to 1/(1 + c) of it: the core greys, the edges stay white, and with the sun
//!   behind the plume the thin edges glow (HG forward peak) while the core darkens. The sky light is
//!   shadowed the same way with c/2. On top, the sun term is multiplied by (1 + τ)^(−0.4·c)
//!   (`COLUMN_SHADOW`): a body that is denser along the view is denser toward the sun too, so an
//!   opaque core keeps greying instead of saturating at one brightness (this is what shows the dense
//!   column ahead from inside the plume).
//! - Shape: dense smoke is also shaded like a soft surface, its normal tilted outward by the screen
//!   gradient of ln(1 + τ) (`NORMAL_TILT`), with a Lambert term (`LAMBERT_GAIN`, `LAMBERT_FLOOR`) that
//!   takes over from the phase function as the smoke becomes opaque: the side toward the sun is
//!   brighter. A screen-space proxy, not a shadow computation.
//! - Sky: a zenith-to-horizon gradient that whitens with haze, a sun disc and two glow lobes;
//!   distractor clouds on a layer at `CLOUD_BASE_M` from a tileable fbm texture, thresholded by
//!   `Look::cloud_cover`, greyer where thick (they look a bit like smoke on purpose).
//! - Ground: the z = 0 plane with a procedural, tileable texture (fbm detail, large patches, a
//!   patchwork of fields with crop rows or furrows, a larger-scale modulation that hides the tiling),
//!   mip-mapped and sampled bilinearly; a palette per `GroundKind`; Lambertian under sun + sky, a glare
//!   lobe for concrete and snow.
//! - Aerial perspective: ground and clouds fade to the horizon haze colour with exp(−β·distance).
//! - Sensor: exposure, a soft-shoulder tone curve and sRGB encoding (table), then an optional
//!   binomial blur and Gaussian noise from a counter-based hash of (seed, pixel), so a seed gives the
//!   same bytes on every run.
//!
//! Limits: no smoke shadow on the ground or on itself from the true sun direction (S is a proxy
//! from the view depth), no multiple scattering beyond the isotropic blend, no haze in front of the
//! smoke (the plume is within a few hundred metres, where haze is a few per cent), no terrain, no
//! objects, a flat-colour sun glow rather than a sky model, no motion blur of moving smoke, rays
//! from a camera below 1 cm are treated as from 1 cm.

use crate::appearance::{GroundKind, Look, MAX_BLUR_RADIUS_PX};
use crate::camera::{cross, dot, CameraPose, Intrinsics};
use crate::plume::{erf, Plume, Puff};
use std::f64::consts::{FRAC_1_SQRT_2, LOG2_E, SQRT_2, TAU};
use std::path::Path;
use std::sync::OnceLock;

/// Suggested "dense smoke" threshold for masks, kg/m² of column density (optical depth 4 at the
/// default k_ext of 4000 m²/kg: under 2 % of the background shows through). Chosen from the example
/// views of the default plume: from inside it 40 m downwind at 4 m the mask is the plume body ahead
/// and below (37 % of the frame; the thinner smoke around the camera, toward the sky, stays out);
/// from 40 m above it is the plume's continuous body (8.5 %) without the fringe, which 2e-3 would
/// break into blobs.
pub const DEFAULT_MASK_THRESHOLD_KGPM2: f64 = 1e-3;

/// Cull threshold of masks as a fraction of the mask threshold (see the module docs).
pub const MASK_CULL_FRACTION: f64 = 1e-3;

/// Cull threshold of RGB frames, optical depth: exp(−0.002) changes a pixel by 0.2 %, under half an
/// 8-bit level even summed over a few footprint edges.
pub const RGB_CULL_OPTICAL_DEPTH: f64 = 2e-3;

/// Cull threshold of `column_image`, kg/m²: 1/20000 of the suggested mask threshold.
pub const COLUMN_CULL_KGPM2: f64 = 1e-7;

/// Pyramid samples per projected σ for masks and column images: bilinear interpolation of a
/// Gaussian sampled every σ/3 is within 1.4 % of its peak (h²/8 · |f''|), and most pixels are far from
/// a single puff's peak.
pub const COLUMN_SAMPLES_PER_SIGMA: f64 = 3.0;

/// Pyramid samples per projected σ for masks (the training hot path): bilinear interpolation of a
/// Gaussian sampled every σ/2 is within about 3 % of its peak, so only pixels within a few per cent of
/// the threshold can flip (tested: under 1 % of the mask's pixels).
pub const MASK_SAMPLES_PER_SIGMA: f64 = 2.0;

/// Pyramid samples per projected σ for RGB frames: within about 3 % of one puff's own contribution,
/// invisible once turned into transmittance.
pub const RGB_SAMPLES_PER_SIGMA: f64 = 2.0;

/// How much finer (at most) RGB frames sample puffs cut by the ground at grazing angles (1: not at
/// all — the plume's contact line with the ground, seen from low down, is softened by a few pixels,
/// which a 640x480 frame does not show, and refining would cost a third of the frame time).
const RGB_GRAZING_FLOOR: f64 = 1.0;

/// The same for masks: not at all, for the training hot path (refining by two levels cost a third of
/// the training step rate). What it costs is bounded by the mask test: pixels flip only within 2 % of
/// the threshold, except along the plume's contact line with the ground seen at a grazing angle
/// (within 12 %; measured 10 % from beside the plume). `column_image` refines fully.
const MASK_GRAZING_FLOOR: f64 = 1.0;

/// Pyramid level of the RGB frames' smoke (1: half resolution, upsampled bilinearly).
pub const RGB_SMOKE_LEVEL: usize = 1;

/// Coarsest pyramid level (2^7 = 128 output pixels per sample): enough for a puff around the camera
/// in a 4096-pixel-wide frame.
const MAX_LEVEL: usize = 7;

/// Samples of border around each coarse level: the upsampling of the next finer level (with its own
/// border) reads up to two samples outside the image.
const LEVEL_BORDER: usize = 2;

/// Rays are cast from at least this height, m (a camera on or under the ground would see nothing).
const MIN_CAMERA_HEIGHT_M: f64 = 0.01;

/// "Infinite" ray length for sky rays, m.
const SKY_RAY_M: f64 = 1e9;

/// erf table: range (erf(±4) = ±(1 − 1.5e-8)) and resolution (linear interpolation error
/// (1/256)²/8 · max|erf''| < 2e-6).
const ERF_TABLE_MAX: f64 = 4.0;
const ERF_TABLE_STEPS_PER_UNIT: f64 = 256.0;

// --- radiometry (scene-linear units: 1.0 is a white Lambertian surface under the full default
// light, just below the tone curve's shoulder) ---

/// Sun irradiance at normal incidence, scene units.
const E_SUN: f32 = 3.0;
/// Sky irradiance on a horizontal surface, scene units (a clear sky gives 15–20 % of the global).
const E_SKY: f32 = 0.55;
/// Blend of Henyey–Greenstein into an isotropic phase function (see module docs).
const HG_MIX: f32 = 0.5;
/// Dense smoke is shaded like a soft surface whose normal tilts outward with the gradient of
/// ln(1 + optical depth): tilt per unit change per smoke sample; gain and floor of its Lambert term
/// (the floor is light that multiple scattering carries round to the side away from the sun).
const NORMAL_TILT: f32 = 3.0;
/// Column self-shadowing: the sun term is further multiplied by (1 + τ)^(−COLUMN_SHADOW·c), τ the
/// whole optical depth along the view: a body that is denser along the view is denser toward the
/// sun too, so an opaque core greys progressively instead of saturating at one brightness.
const COLUMN_SHADOW: f32 = 0.4;
const LAMBERT_GAIN: f32 = 1.2;
const LAMBERT_FLOOR: f32 = 0.15;
/// Share of the ground-reflected light that reaches the smoke from below.
const GROUND_BOUNCE: f32 = 0.5;
/// Clear-sky radiance at the zenith and at the horizon, scene units.
const SKY_ZENITH: [f32; 3] = [0.17, 0.32, 0.72];
const SKY_HORIZON: [f32; 3] = [0.66, 0.74, 0.86];
/// Haze (1/km) at which the zenith has paled halfway to the horizon colour.
const HAZE_PALE_PER_KM: f32 = 1.0;
/// Angular radius of the sun disc, rad (0.27° real, drawn a little larger so it spans pixels).
const SUN_DISC_RAD: f64 = 0.006;
/// Radiance of the sun disc, scene units (saturates the tone curve).
const SUN_DISC_RADIANCE: f32 = 40.0;

/// Distractor cloud layer: altitude, m; texel size, m; albedo.
const CLOUD_BASE_M: f64 = 1500.0;
const CLOUD_TEXEL_M: f64 = 12.0;
const CLOUD_ALBEDO: f32 = 0.85;
/// Clouds are hazed with this multiple of the ground haze (they are seen through the whole boundary
/// layer); it also fades them out toward the horizon.
const CLOUD_HAZE_FACTOR: f64 = 0.6;

/// Ground texture: texel size, m; texels per side (a 256 m tile, hidden by the large-scale modulation
/// from the same texture at 1/16 scale).
const GROUND_TEXEL_M: f64 = 0.25;
const GROUND_TEX_SIZE: usize = 1024;
const CLOUD_TEX_SIZE: usize = 512;
/// Micro-detail texture: texels per side (an 8 m tile at 3 cm texels; grain does not show tiling).
const MICRO_TEX_SIZE: usize = 256;
/// Scale of the large-scale ground modulation relative to the texture.
const GROUND_LARGE_SCALE: f64 = 16.0;
/// The large-scale ground modulation is sampled every this many pixels along a row and interpolated.
const LARGE_STEP_PX: usize = 8;
/// Micro-detail (grass blades, grit) where the ground texture is magnified: the detail channel again
/// at this many times the frequency, faded in below `MICRO_LOD`, with this weight.
const MICRO_SCALE: f64 = 8.0;
const MICRO_LOD: f32 = -0.5;
const MICRO_WEIGHT: f32 = 0.8;
/// log2 of `MICRO_SCALE` and of `GROUND_LARGE_SCALE`: the mip offsets of those samples.
const MICRO_LOD_SHIFT: f32 = 3.0;
const GROUND_LARGE_LOD_SHIFT: f32 = 4.0;
/// Clouds are drawn above this elevation (sine): lower, the layer is beyond the haze anyway.
const CLOUD_MIN_ELEVATION: f64 = 0.004;
/// Where the ground texture is magnified this much (log2: two pixels per texel) it is sampled at
/// every other pixel and interpolated.
const HALF_RATE_LOD: f32 = -1.0;
/// Exponent of the ground glare lobe (mirror direction of the sun).
const GLARE_EXPONENT: i32 = 64;

/// Tone curve table: linear range and entries (step 2.4e-4: under one 8-bit level in the darks).
const TONE_MAX: f32 = 4.0;
const TONE_LUT_N: usize = 16384;
/// Linear value where the tone curve's shoulder starts (below it: plain sRGB).
const TONE_KNEE: f32 = 0.8;

/// Sensor noise table: standard-normal quantiles indexed by 10 hash bits (the tails are cut at
/// ±3.3 σ, which an 8-bit sensor's noise does not miss).
const NOISE_TABLE_N: usize = 1024;

// ---------------------------------------------------------------------------------------------
// errors, PNG

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("image data has {got} bytes, {width}x{height}x{channels} needs {want}")]
    Size { width: u32, height: u32, channels: u8, got: usize, want: usize },
    #[error("channels must be 1 (gray), 3 (RGB) or 4 (RGBA), got {0}")]
    Channels(u8),
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path}: {source}")]
    Png { path: String, source: png::EncodingError },
}

/// Writes 8-bit gray (`channels` = 1), RGB (3) or RGBA (4) pixels, row-major without padding.
pub fn write_png(path: &Path, width: u32, height: u32, data: &[u8], channels: u8) -> Result<(), RenderError> {
    let color = match channels {
        1 => png::ColorType::Grayscale,
        3 => png::ColorType::Rgb,
        4 => png::ColorType::Rgba,
        c => return Err(RenderError::Channels(c)),
    };
    let want = width as usize * height as usize * channels as usize;
    if data.len() != want {
        return Err(RenderError::Size { width, height, channels, got: data.len(), want });
    }
    let p = path.display().to_string();
    let file = std::fs::File::create(path).map_err(|source| RenderError::Io { path: p.clone(), source })?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), width, height);
    enc.set_color(color);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::High);
    let mut w = enc.write_header().map_err(|source| RenderError::Png { path: p.clone(), source })?;
    w.write_image_data(data).map_err(|source| RenderError::Png { path: p.clone(), source })?;
    w.finish().map_err(|source| RenderError::Png { path: p, source })
}

// ---------------------------------------------------------------------------------------------
// small maths

#[inline]
fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline]
fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}
fn normalize(a: [f64; 3]) -> [f64; 3] {
    let n = norm(a);
    [a[0] / n, a[1] / n, a[2] / n]
}

/// floor as an integer without a libm call (baseline x86-64 has no SSE4.1 `roundsd`).
#[inline]
fn floor_i(x: f64) -> i64 {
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
fn fast_exp(x: f64) -> f64 {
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
fn fast_exp_f32(x: f32) -> f32 {
    const ROUND: f32 = 12_582_912.0; // 1.5 · 2^23
    let t = x.max(-87.0) * std::f32::consts::LOG2_E;
    let r = t + ROUND;
    let n = r - ROUND;
    let g = (t - n) * std::f32::consts::LN_2; // in [−ln2/2, ln2/2]
    let p = 1.0 + g * (1.0 + g * (0.5 + g * (1.0 / 6.0 + g * (1.0 / 24.0 + g * (1.0 / 120.0)))));
    let e = r.to_bits().wrapping_sub(0x4B40_0000).wrapping_add(127) << 23;
    p * f32::from_bits(e)
}

fn erf_table() -> &'static [f64] {
    static T: OnceLock<Vec<f64>> = OnceLock::new();
    T.get_or_init(|| {
        let n = (2.0 * ERF_TABLE_MAX * ERF_TABLE_STEPS_PER_UNIT) as usize + 1;
        (0..n).map(|i| erf(i as f64 / ERF_TABLE_STEPS_PER_UNIT - ERF_TABLE_MAX)).collect()
    })
}

#[inline]
fn erf_fast(t: f64, tab: &[f64]) -> f64 {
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
fn smoothstep(a: f32, b: f32, x: f32) -> f32 {
    let t = ((x - a) / (b - a)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

#[inline]
fn lerp3(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t]
}

/// log2 from the float's exponent and a linear mantissa (error < 0.09): enough to pick a mip level.
#[inline]
fn rough_log2(x: f32) -> f32 {
    let b = x.max(1e-30).to_bits();
    let e = ((b >> 23) & 0xff) as i32 - 127;
    let m = f32::from_bits((b & 0x007f_ffff) | 0x3f80_0000);
    e as f32 + (m - 1.0)
}

// ---------------------------------------------------------------------------------------------
// camera frame

/// The camera pose, re-orthonormalised (the pyramid tables assume |w|² = 1 + x² + y²).
#[derive(Debug, Clone, Copy)]
struct Frame {
    o: [f64; 3],
    r: [f64; 3],
    d: [f64; 3],
    f: [f64; 3],
    /// Camera height above the ground, m (at least `MIN_CAMERA_HEIGHT_M`).
    h: f64,
}

impl Frame {
    fn new(pose: &CameraPose) -> Frame {
        let f = normalize(pose.forward);
        let rr = pose.right;
        let r = normalize(sub(rr, [f[0] * dot(rr, f), f[1] * dot(rr, f), f[2] * dot(rr, f)]));
        let mut d = cross(f, r);
        if dot(d, pose.down) < 0.0 {
            d = [-d[0], -d[1], -d[2]];
        }
        let ok = f.iter().chain(r.iter()).chain(d.iter()).all(|v| v.is_finite());
        let (f, r, d) = if ok {
            (f, r, d)
        } else {
            let p = CameraPose::looking(pose.pos, 0.0, 0.0);
            (p.forward, p.right, p.down)
        };
        Frame { o: pose.pos, r, d, f, h: pose.pos[2].max(MIN_CAMERA_HEIGHT_M) }
    }

    /// Camera coordinates (right, down, forward) of a world point.
    #[inline]
    fn cam(&self, p: [f64; 3]) -> [f64; 3] {
        let q = sub(p, self.o);
        [dot(q, self.r), dot(q, self.d), dot(q, self.f)]
    }

    /// Unnormalised world direction of normalised image coordinates (x, y).
    #[inline]
    fn dir(&self, x: f64, y: f64) -> [f64; 3] {
        [0, 1, 2].map(|i| self.f[i] + x * self.r[i] + y * self.d[i])
    }

    /// Length of the ray to the ground along the unit direction `wn`, m (`SKY_RAY_M` for sky rays).
    #[inline]
    fn ground_s(&self, wn_z: f64) -> f64 {
        if wn_z < 0.0 {
            (self.h / -wn_z).min(SKY_RAY_M)
        } else {
            SKY_RAY_M
        }
    }
}

/// The reference column density along one pixel's ray (pixel coordinates `u`, `v`, centres at +0.5),
/// kg/m²: `Plume::column_density` from the camera to the ground hit, or to infinity for a sky ray.
pub fn exact_column_kgpm2(plume: &Plume, pose: &CameraPose, k: &Intrinsics, u: f64, v: f64) -> f64 {
    let fr = Frame::new(pose);
    let w = fr.dir((u - k.cx) / k.fx, (v - k.cy) / k.fy);
    let wn = normalize(w);
    let o = [fr.o[0], fr.o[1], fr.h];
    plume.column_density(o, wn, fr.ground_s(wn[2]))
}

// ---------------------------------------------------------------------------------------------
// column pyramid

#[derive(Debug, Clone, Default)]
struct Level {
    /// Output pixels per sample, as a power of two.
    shift: u32,
    border: usize,
    /// Storage size (interior + 2·border).
    sx: usize,
    sy: usize,
    /// Normalised image coordinates of the storage columns / rows.
    xs: Vec<f64>,
    ys: Vec<f64>,
    /// 1 / |w| per sample.
    invn: Vec<f64>,
    col: Vec<f32>,
    used: bool,
    /// Ray length to the ground per sample for the current frame (`SKY_RAY_M` for sky), filled on
    /// first use in a frame.
    sg: Vec<f64>,
    sg_valid: bool,
    /// f32 copies of `xs`, `invn` and `sg` for the vectorised loop.
    xs32: Vec<f32>,
    invn32: Vec<f32>,
    sg32: Vec<f32>,
}

impl Level {
    fn fill_ground_s(&mut self, fr: &Frame) {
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

    fn new(k: &Intrinsics, shift: u32, border: usize) -> Level {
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
struct Pyramid {
    k: Option<Intrinsics>,
    l_min: usize,
    levels: Vec<Level>,
}

/// Interpolation table from a coarse level (border `bc`, `nc` storage samples) to the next finer one
/// (`nf` storage samples, border `bf`): per fine sample, the two coarse samples and their weights.
fn interp_table(nf: usize, bf: usize, bc: usize, nc: usize) -> Vec<(usize, usize, f32, f32)> {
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
    fn ensure(&mut self, k: &Intrinsics, l_min: usize) {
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

    fn clear(&mut self) {
        for lv in &mut self.levels {
            lv.sg_valid = false;
            if lv.used {
                lv.col.iter_mut().for_each(|c| *c = 0.0);
                lv.used = false;
            }
        }
    }

    /// Adds every coarse level into the next finer one, down to `l_min`.
    fn cascade(&mut self, tmp: &mut Vec<f32>) {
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

struct SplatCfg {
    eps_kgpm2: f64,
    samples_per_sigma: f64,
    /// Refine the level of puffs cut by the ground at grazing angles (see `splat_plume`) by at most
    /// 1 / `grazing_floor` (1: not at all).
    grazing_floor: f64,
}

/// One puff or image in camera coordinates, ready to splat.
struct Blob {
    c: [f64; 3],
    amp: f64,
    inv2s2: f64,
    kerf: f64,
    rad: f64,
    lo: bool,
    hi: bool,
}

fn splat_plume(pyr: &mut Pyramid, puffs: &[Puff], fr: &Frame, cfg: &SplatCfg) -> SplatStats {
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
fn axis_range(a: f64, z: f64, rad: f64, lo: f64, hi: f64) -> Option<(f64, f64)> {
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
fn index_range(lo: f64, hi: f64, f: f64, c: f64, shift: u32, border: usize, n: usize) -> (usize, usize) {
    let step = (1u64 << shift) as f64;
    let a = floor_i((lo * f + c) / step - 0.5) + border as i64;
    let b = floor_i((hi * f + c) / step - 0.5) + 1 + border as i64;
    (a.clamp(0, n as i64) as usize, (b + 1).clamp(0, n as i64) as usize)
}

fn splat_blob(lv: &mut Level, k: &Intrinsics, fr: &Frame, b: &Blob, tab: &[f64]) -> u64 {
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
fn erf_f32(x: f32) -> f32 {
    let ax = x.abs().min(8.0);
    let t = 1.0 / (1.0 + 0.327_591_1 * ax);
    let y = 1.0 - (((((1.061_405_4 * t - 1.453_152) * t) + 1.421_413_8) * t - 0.284_496_74) * t + 0.254_829_6) * t * fast_exp_f32(-ax * ax);
    y.copysign(x)
}

/// The common inner loop, in f32 and branch-free so that it vectorises: a puff in front of the
/// camera (no lower erf), with (`HI`) or without the upper erf at the ground hit. The perpendicular
/// distance comes from the cross product r × w (no cancellation for far puffs).
#[inline(always)]
fn splat_rows_f32<const HI: bool>(lv: &mut Level, fr: &Frame, b: &Blob, rect: (usize, usize, usize, usize)) {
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
fn splat_rows<const LO: bool, const HI: bool>(lv: &mut Level, fr: &Frame, b: &Blob, r2: f64, rad2: f64, rect: (usize, usize, usize, usize), tab: &[f64]) {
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

// ---------------------------------------------------------------------------------------------
// procedural textures

/// A tileable four-channel 8-bit texture with its mip chain (level m is `size >> m` on a side); each
/// texel's channels are spread into the 16-bit lanes of a u64 for `sample`.
struct Texture {
    size: usize,
    mips: Vec<Vec<u64>>,
}

fn spread(p: [u8; 4]) -> u64 {
    p[0] as u64 | (p[1] as u64) << 16 | (p[2] as u64) << 32 | (p[3] as u64) << 48
}

fn hash64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

fn hash2(ix: i64, iy: i64, seed: u64) -> f64 {
    let h = hash64((ix as u64).wrapping_mul(0x8CB9_2BA7_2F3D_8DD7) ^ (iy as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ seed);
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Value noise in [0, 1] at (x, y) in cells, periodic with `period` cells.
fn value_noise(x: f64, y: f64, period: i64, seed: u64) -> f64 {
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
fn fbm(tx: f64, ty: f64, size: usize, cells_texels: &[usize], seed: u64, contrast: f64) -> f64 {
    let (mut s, mut wsum, mut w) = (0.0, 0.0, 1.0);
    for (o, &c) in cells_texels.iter().enumerate() {
        s += w * value_noise(tx / c as f64, ty / c as f64, (size / c) as i64, seed.wrapping_add(o as u64 * 7919));
        wsum += w;
        w *= 0.5;
    }
    (0.5 + (s / wsum - 0.5) * contrast).clamp(0.0, 1.0)
}

fn to_u8(v: f64) -> u8 {
    (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8
}

fn build_mips(size: usize, level0: Vec<[u8; 4]>) -> Texture {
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
fn ground_texture() -> &'static Texture {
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
struct Texture1 {
    size: usize,
    mips: Vec<Vec<u8>>,
}

impl Texture1 {
    /// Nearest-texel sample at (u, v) in level-0 texels, on mip `m`, in [−0.5, 0.5] (grain needs no
    /// filtering beyond the mip: a texel is at most two pixels where it is used).
    #[inline(always)]
    fn nearest(&self, u: f64, v: f64, m: usize) -> f32 {
        let m = m.min(self.mips.len() - 1);
        let s = self.size >> m;
        let mask = s as i64 - 1;
        let inv = 1.0 / (1u64 << m) as f64;
        let (x, y) = ((floor_i(u * inv) & mask) as usize, (floor_i(v * inv) & mask) as usize);
        self.mips[m][y * s + x] as i32 as f32 * (1.0 / 255.0) - 0.5
    }
}

/// Micro-detail texture (grass blades, grit): fbm over 8 .. 1 texels plus grain.
fn micro_texture() -> &'static Texture1 {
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
fn cloud_texture() -> &'static Texture {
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
    fn sample(&self, u: f64, v: f64, m: usize) -> [f32; 4] {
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

// ---------------------------------------------------------------------------------------------
// per-frame shading constants

/// Ground palette: reflectance = base + Σ coef_i · (channel_i − 0.5) (+ large-scale term), and glare.
fn palette(kind: GroundKind) -> ([f32; 3], [[f32; 3]; 5], f32) {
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

struct Shade {
    sun: [f64; 3],
    e_sun: [f32; 3],
    zenith: [f32; 3],
    horizon: [f32; 3],
    /// Ground radiance coefficients: base, then one per texture channel, then large-scale.
    ground: [[f32; 3]; 6],
    glare: [f32; 3],
    haze_per_m: f64,
    tex_per_m: f64,
    cloud_lo: f32,
    cloud_hi: f32,
    cloud_lit: [f32; 3],
    k_ext: f64,
    g: f32,
    shadow_c: f32,
    sun_term: [f32; 3],
    amb_term: [f32; 3],
    exposure: f32,
    sun_disc_cos: f32,
    clouds_on: bool,
}

impl Shade {
    fn new(l: &Look) -> Shade {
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
    fn background_row(&self, fr: &Frame, y: f64, xs: &[f64], nrm: &[f32], fpx: f64, gtex: &Texture, ctex: &Texture, sc: &mut RowScratch, out: &mut [[f32; 3]]) {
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
    fn ground_run(&self, fr: &Frame, b: [f64; 3], xs: &[f64], nrm: &[f32], fpx: f64, gtex: &Texture, sc: &mut RowScratch, out: &mut [[f32; 3]]) {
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
    fn sky_run(&self, fr: &Frame, b: [f64; 3], xs: &[f64], nrm: &[f32], fpx: f64, ctex: &Texture, sc: &mut RowScratch, out: &mut [[f32; 3]]) {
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
struct RowScratch {
    u: Vec<f64>,
    v: Vec<f64>,
    dist: Vec<f64>,
    lod: Vec<f32>,
    cs: Vec<f32>,
    s: Vec<[f32; 4]>,
    raw: Vec<[f32; 4]>,
    large: Vec<f32>,
    sub_xs: Vec<f64>,
    sub_nrm: Vec<f32>,
    sub_out: Vec<[f32; 3]>,
}

impl RowScratch {
    fn resize(&mut self, n: usize) {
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
fn mip_of(lod: f32, n: usize) -> usize {
    if lod <= 0.5 {
        0
    } else {
        ((lod.min(64.0) + 0.5) as i32 as usize).min(n - 1)
    }
}

/// The tone curve: scene-linear (after exposure) to sRGB 8-bit, with a soft shoulder above
/// `TONE_KNEE` that reaches white asymptotically.
fn tone_table() -> &'static [u8] {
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
fn noise_table() -> &'static [f32] {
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

// ---------------------------------------------------------------------------------------------
// the renderer

/// Reusable buffers of the renderer; one per thread.
#[derive(Debug, Clone)]
pub struct Renderer {
    k: Intrinsics,
    rgb_pyr: Pyramid,
    col_pyr: Pyramid,
    /// Smoke at the RGB smoke level: transmittance and in-scattered radiance (pre-multiplied).
    smoke: Vec<[f32; 4]>,
    tmp: Vec<f32>,
    tmp4: Vec<[f32; 4]>,
    blur_tmp: Vec<u8>,
    row: RowScratch,
    stats: SplatStats,
}

impl Renderer {
    /// A renderer whose RGB frames have the size and focal lengths of `intrinsics`.
    pub fn new(intrinsics: Intrinsics) -> Renderer {
        Renderer {
            k: intrinsics,
            rgb_pyr: Pyramid::default(),
            col_pyr: Pyramid::default(),
            smoke: vec![],
            tmp: vec![],
            tmp4: vec![],
            blur_tmp: vec![],
            row: RowScratch::default(),
            stats: SplatStats::default(),
        }
    }

    pub fn intrinsics(&self) -> &Intrinsics {
        &self.k
    }

    /// What the last splat pass did.
    pub fn last_stats(&self) -> SplatStats {
        self.stats
    }

    /// Column density (kg/m²) per pixel of `k`, row-major, by splatting with `COLUMN_CULL_KGPM2`.
    pub fn column_image(&mut self, plume: &Plume, pose: &CameraPose, k: &Intrinsics) -> &[f32] {
        self.columns(plume, pose, k, COLUMN_CULL_KGPM2, COLUMN_SAMPLES_PER_SIGMA, 0.0);
        &self.col_pyr.levels[0].col
    }

    fn columns(&mut self, plume: &Plume, pose: &CameraPose, k: &Intrinsics, eps_kgpm2: f64, samples_per_sigma: f64, grazing_floor: f64) {
        let fr = Frame::new(pose);
        self.col_pyr.ensure(k, 0);
        self.col_pyr.clear();
        self.stats = splat_plume(&mut self.col_pyr, plume.puffs(), &fr, &SplatCfg { eps_kgpm2, samples_per_sigma, grazing_floor });
        self.col_pyr.cascade(&mut self.tmp);
        self.col_pyr.levels[0].used = true;
    }

    /// Ground-truth mask at the size of `k`: 255 where the column density along the pixel's ray (to
    /// the ground) is at least `threshold_kgpm2`, else 0. See `DEFAULT_MASK_THRESHOLD_KGPM2`.
    pub fn render_mask(&mut self, plume: &Plume, pose: &CameraPose, k: &Intrinsics, threshold_kgpm2: f64, out: &mut Vec<u8>) {
        self.columns(plume, pose, k, threshold_kgpm2 * MASK_CULL_FRACTION, MASK_SAMPLES_PER_SIGMA, MASK_GRAZING_FLOOR);
        let thr = threshold_kgpm2 as f32;
        out.clear();
        out.extend(self.col_pyr.levels[0].col.iter().map(|&c| if c >= thr { 255u8 } else { 0 }));
    }

    /// An RGB8 frame (row-major, 3 bytes per pixel, no padding) at the renderer's intrinsics.
    /// `seed_for_noise` seeds the sensor noise: the same inputs and seed give the same bytes.
    pub fn render_rgb(&mut self, plume: &Plume, pose: &CameraPose, look: &Look, seed_for_noise: u64, out: &mut Vec<u8>) {
        let fr = Frame::new(pose);
        let sh = Shade::new(look);
        let k = self.k;
        self.rgb_pyr.ensure(&k, RGB_SMOKE_LEVEL);
        self.rgb_pyr.clear();
        let eps = RGB_CULL_OPTICAL_DEPTH / sh.k_ext;
        self.stats = splat_plume(
            &mut self.rgb_pyr,
            plume.puffs(),
            &fr,
            &SplatCfg { eps_kgpm2: eps, samples_per_sigma: RGB_SAMPLES_PER_SIGMA, grazing_floor: RGB_GRAZING_FLOOR },
        );
        self.rgb_pyr.cascade(&mut self.tmp);
        self.shade_smoke(&fr, &sh);
        self.composite(&fr, &sh, out);
        let blur = look.blur_radius_px.min(MAX_BLUR_RADIUS_PX);
        if blur > 0 {
            blur_rgb(out, k.width as usize, k.height as usize, blur, &mut self.blur_tmp);
        }
        let sigma = if look.noise_sigma.is_finite() { look.noise_sigma.clamp(0.0, 64.0) } else { 0.0 };
        if sigma > 0.0 {
            add_noise(out, sigma as f32, seed_for_noise);
        }
    }

    /// Transmittance and in-scattered radiance at each sample of the RGB smoke level.
    fn shade_smoke(&mut self, fr: &Frame, sh: &Shade) {
        let lv = &self.rgb_pyr.levels[RGB_SMOKE_LEVEL];
        let (sx, sy) = (lv.sx, lv.sy);
        self.smoke.clear();
        self.smoke.resize(sx * sy, [1.0, 0.0, 0.0, 0.0]);
        if !lv.used {
            return;
        }
        // pass 1: transmittance and ln(1 + optical depth)
        let k_ext = sh.k_ext as f32;
        self.tmp.clear();
        for (s, &c) in self.smoke.iter_mut().zip(&lv.col) {
            s[0] = fast_exp_f32(-k_ext * c);
            self.tmp.push((1.0 + k_ext * c).ln());
        }
        let ld = &self.tmp;
        let kappa = COLUMN_SHADOW * sh.shadow_c;
        let (g, c) = (sh.g, sh.shadow_c);
        let ca = 0.5 * c;
        let hg_k = 1.0 - g * g;
        let (g2, g_2) = (1.0 + g * g, 2.0 * g);
        let sun = sh.sun;
        // pass 2: in-scattered radiance
        for j in 0..sy {
            let y = lv.ys[j];
            let (ju, jd) = (j.saturating_sub(1), (j + 1).min(sy - 1));
            for i in 0..sx {
                let idx = j * sx + i;
                let t = self.smoke[idx][0];
                if t > 1.0 - 1e-5 {
                    continue;
                }
                let q = 1.0 - t;
                let tau = -k_ext * lv.col[idx];
                let w = fr.dir(lv.xs[i], y);
                let inv = lv.invn[idx];
                let cs = (dot(w, sun) * inv) as f32;
                let den = (g2 - g_2 * cs).max(1e-6);
                let phase = (1.0 - HG_MIX) + HG_MIX * hg_k / (den * den.sqrt());
                // pseudo-normal from the gradient of ln(1 + optical depth), which keeps varying inside
                // opaque smoke (outward = toward thinner smoke)
                let (il, ir) = (i.saturating_sub(1), (i + 1).min(sx - 1));
                let gx = ld[j * sx + ir] - ld[j * sx + il];
                let gy = ld[jd * sx + i] - ld[ju * sx + i];
                let (gx, gy) = ((0.5 * NORMAL_TILT * gx) as f64, (0.5 * NORMAL_TILT * gy) as f64);
                let nv = [0, 1, 2].map(|a| -w[a] * inv - gx * fr.r[a] - gy * fr.d[a]);
                let lambert = (dot(nv, sun) / norm(nv)).max(0.0) as f32;
                let geom = phase * t + (LAMBERT_GAIN * lambert + LAMBERT_FLOOR) * q;
                let sun_w = (1.0 - fast_exp_f32((1.0 + c) * tau)) / (1.0 + c) * fast_exp_f32(-kappa * ld[idx]);
                let amb_w = (1.0 - fast_exp_f32((1.0 + ca) * tau)) / (1.0 + ca);
                let s = [0, 1, 2].map(|ch| sh.sun_term[ch] * geom * sun_w + sh.amb_term[ch] * amb_w);
                self.smoke[idx] = [t, s[0], s[1], s[2]];
            }
        }
    }

    fn composite(&mut self, fr: &Frame, sh: &Shade, out: &mut Vec<u8>) {
        let k = self.k;
        let (w, h) = (k.width as usize, k.height as usize);
        out.clear();
        out.resize(w * h * 3, 0);
        let lv = &self.rgb_pyr.levels[RGB_SMOKE_LEVEL];
        let tx = interp_table(w, 0, lv.border, lv.sx);
        let ty = interp_table(h, 0, lv.border, lv.sy);
        let gtex = ground_texture();
        let ctex = cloud_texture();
        let tone = tone_table();
        let scale = sh.exposure * TONE_LUT_N as f32 / TONE_MAX;
        let lut_max = (TONE_LUT_N - 1) as f32;
        let fpx = k.fx.min(k.fy);
        let xs: Vec<f64> = (0..w).map(|i| (i as f64 + 0.5 - k.cx) / k.fx).collect();
        let xs2: Vec<f32> = xs.iter().map(|x| (1.0 + x * x) as f32).collect();
        let mut nrm = vec![0.0f32; w];
        let mut bg = vec![[0.0f32; 3]; w];
        let mut sc = std::mem::take(&mut self.row);
        let smoke_any = lv.used;
        self.tmp4.resize(lv.sx, [0.0; 4]);
        for (yy, &(r0, r1, w0, w1)) in ty.iter().enumerate() {
            let y = (yy as f64 + 0.5 - k.cy) / k.fy;
            let y2 = (y * y) as f32;
            for (n, x2) in nrm.iter_mut().zip(&xs2) {
                *n = (x2 + y2).sqrt();
            }
            sh.background_row(fr, y, &xs, &nrm, fpx, gtex, ctex, &mut sc, &mut bg);
            let row_smoke = smoke_any && {
                let (a, b) = (&self.smoke[r0 * lv.sx..(r0 + 1) * lv.sx], &self.smoke[r1 * lv.sx..(r1 + 1) * lv.sx]);
                let mut any = false;
                for ((t, p), q) in self.tmp4.iter_mut().zip(a).zip(b) {
                    for c in 0..4 {
                        t[c] = w0 * p[c] + w1 * q[c];
                    }
                    any |= t[0] < 1.0;
                }
                any
            };
            if row_smoke {
                for (c, &(c0, c1, u0, u1)) in bg.iter_mut().zip(&tx) {
                    let (p, q) = (self.tmp4[c0], self.tmp4[c1]);
                    let t = u0 * p[0] + u1 * q[0];
                    for ch in 0..3 {
                        c[ch] = t * c[ch] + u0 * p[ch + 1] + u1 * q[ch + 1];
                    }
                }
            }
            let row = &mut out[yy * w * 3..(yy + 1) * w * 3];
            for (px, c) in row.chunks_exact_mut(3).zip(&bg) {
                for ch in 0..3 {
                    let i = (c[ch] * scale).clamp(0.0, lut_max) as i32 as usize;
                    px[ch] = tone[i.min(TONE_LUT_N - 1)];
                }
            }
        }
        self.row = sc;
    }
}

/// Binomial blur of radius 1 ([1 2 1]/4) or 2 ([1 4 6 4 1]/16), separable, edges clamped.
fn blur_rgb(img: &mut [u8], w: usize, h: usize, radius: u32, tmp: &mut Vec<u8>) {
    let kern: &[u32] = if radius >= 2 { &[1, 4, 6, 4, 1] } else { &[1, 2, 1] };
    let r = kern.len() / 2;
    let shift = if radius >= 2 { 4 } else { 2 };
    tmp.clear();
    tmp.resize(img.len(), 0);
    for y in 0..h {
        for x in 0..w {
            for c in 0..3 {
                let mut s = 1u32 << (shift - 1);
                for (k, &kv) in kern.iter().enumerate() {
                    let xi = (x + k).saturating_sub(r).min(w - 1);
                    s += kv * img[(y * w + xi) * 3 + c] as u32;
                }
                tmp[(y * w + x) * 3 + c] = (s >> shift) as u8;
            }
        }
    }
    // vertical pass with a u32 row accumulator
    let mut acc = vec![0u32; w * 3];
    for y in 0..h {
        acc.iter_mut().for_each(|a| *a = 1 << (shift - 1));
        for (k, &kv) in kern.iter().enumerate() {
            let yi = (y + k).saturating_sub(r).min(h - 1);
            for (a, s) in acc.iter_mut().zip(&tmp[yi * w * 3..(yi + 1) * w * 3]) {
                *a += kv * *s as u32;
            }
        }
        for (d, a) in img[y * w * 3..(y + 1) * w * 3].iter_mut().zip(&acc) {
            *d = (*a >> shift) as u8;
        }
    }
}

/// Gaussian sensor noise of `sigma` 8-bit levels, from a hash of (seed, pixel pair): 10 bits per
/// channel index a table of normal quantiles.
fn add_noise(img: &mut [u8], sigma: f32, seed: u64) {
    let tab = noise_table();
    let scaled: Vec<i16> = tab.iter().map(|n| (n * sigma).round().clamp(-255.0, 255.0) as i16).collect();
    let key = hash64(seed ^ 0x4e4f_4953_4500_0000);
    // one 64-bit hash per pair of pixels: six 10-bit indices
    for (p, px) in img.chunks_mut(6).enumerate() {
        let hsh = hash64(key ^ (p as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        for (c, v) in px.iter_mut().enumerate() {
            let idx = ((hsh >> (10 * c)) & 0x3ff) as usize;
            *v = (*v as i16 + scaled[idx]).clamp(0, 255) as u8;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::CameraParams;
    use crate::plume::PlumeParams;
    use crate::rng::Rng;
    use std::f64::consts::FRAC_PI_2;

    fn steady() -> Plume {
        static P: OnceLock<Plume> = OnceLock::new();
        P.get_or_init(|| {
            let mut p = Plume::new(&PlumeParams::default(), 7).unwrap();
            for _ in 0..600 {
                p.step(0.1, [0.0, 4.5, 0.0]);
            }
            p
        })
        .clone()
    }

    fn empty() -> Plume {
        Plume::new(&PlumeParams::default(), 7).unwrap()
    }

    fn k640() -> Intrinsics {
        CameraParams::default().intrinsics()
    }

    fn in_plume() -> CameraPose {
        CameraPose::looking([0.0, 40.0, 4.0], -FRAC_PI_2, 0.0)
    }
    fn top_down() -> CameraPose {
        CameraPose::looking([0.0, 40.0, 40.0], -FRAC_PI_2, -90.0)
    }
    fn beside() -> CameraPose {
        CameraPose::looking([-55.0, 55.0, 9.0], 0.0, -8.0)
    }

    fn quiet_look() -> Look {
        Look { noise_sigma: 0.0, ..Look::default() }
    }

    #[test]
    fn fast_exp_and_erf_are_accurate() {
        for i in 0..2000 {
            let x = -(i as f64) * 0.02;
            let e = x.exp();
            assert!((fast_exp(x) - e).abs() <= 2e-7 * e + 1e-300, "{x}");
            assert!((fast_exp_f32(x as f32) as f64 - e).abs() <= 1e-5 * e + 1e-37, "{x}");
        }
        let tab = erf_table();
        for i in -600..600 {
            let x = i as f64 * 0.01;
            assert!((erf_fast(x, tab) - erf(x)).abs() < 3e-6, "{x}");
            assert!((erf_f32(x as f32) as f64 - erf(x)).abs() < 2e-6, "{x}");
        }
    }

    #[test]
    fn rgb_frames_have_the_right_size_and_encode_as_png() {
        let plume = steady();
        let mut out = Vec::new();
        for (w, h) in [(640, 480), (100, 70), (33, 17)] {
            let k = k640().scaled(w, h);
            let mut r = Renderer::new(k);
            r.render_rgb(&plume, &in_plume(), &Look::default(), 3, &mut out);
            assert_eq!(out.len(), (w * h * 3) as usize);
            let mut m = Vec::new();
            r.render_mask(&plume, &in_plume(), &k, DEFAULT_MASK_THRESHOLD_KGPM2, &mut m);
            assert_eq!(m.len(), (w * h) as usize);
            assert!(m.iter().all(|&v| v == 0 || v == 255));
            assert_eq!(r.column_image(&plume, &in_plume(), &k).len(), (w * h) as usize);
        }
        let dir = std::env::temp_dir().join(format!("plume_render_test_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let k = k640().scaled(100, 70);
        let mut r = Renderer::new(k);
        r.render_rgb(&plume, &beside(), &Look::default(), 3, &mut out);
        for (name, data, ch) in [("rgb.png", out.clone(), 3u8), ("gray.png", out[..100 * 70].to_vec(), 1u8)] {
            let path = dir.join(name);
            write_png(&path, 100, 70, &data, ch).unwrap();
            let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&path).unwrap()));
            let mut reader = dec.read_info().unwrap();
            let mut buf = vec![0; reader.output_buffer_size().unwrap()];
            let info = reader.next_frame(&mut buf).unwrap();
            assert_eq!((info.width, info.height), (100, 70));
            assert_eq!(&buf[..info.buffer_size()], &data[..]);
        }
        assert!(matches!(write_png(&dir.join("bad.png"), 100, 70, &out[..10], 3), Err(RenderError::Size { .. })));
        assert!(matches!(write_png(&dir.join("bad.png"), 100, 70, &out, 2), Err(RenderError::Channels(2))));
        assert!(matches!(write_png(Path::new("/nonexistent-dir/x.png"), 100, 70, &out, 3), Err(RenderError::Io { .. })));
        std::fs::remove_dir_all(&dir).ok();
    }

    /// Worst error of the splat against `Plume::column_density` on a grid of pixels, as a fraction of
    /// `REL`·exact + `ABS`·(largest column in view) (≤ 1 passes), and the largest column.
    fn splat_errors(plume: &Plume, pose: &CameraPose, k: &Intrinsics, step: usize) -> (f64, f64) {
        const REL: f64 = 0.025;
        const ABS: f64 = 0.005;
        let mut r = Renderer::new(*k);
        let col = r.column_image(plume, pose, k).to_vec();
        let (w, h) = (k.width as usize, k.height as usize);
        let mut pairs = vec![];
        for v in (0..h).step_by(step) {
            for u in (0..w).step_by(step) {
                pairs.push((u, v, exact_column_kgpm2(plume, pose, k, u as f64 + 0.5, v as f64 + 0.5), col[v * w + u] as f64));
            }
        }
        let max = pairs.iter().map(|p| p.2).fold(0.0, f64::max);
        let mut worst = 0.0f64;
        for (u, v, e, a) in pairs {
            let q = (a - e).abs() / (REL * e + ABS * max);
            if q > worst {
                worst = q;
                if std::env::var_os("SPLAT_DEBUG").is_some() {
                    eprintln!("worst so far: ({u}, {v}) exact {e:.3e} splat {a:.3e} (max {max:.3e})");
                }
            }
        }
        (worst, max)
    }

    #[test]
    fn splat_agrees_with_the_exact_column_density() {
        let plume = steady();
        for (name, pose) in [("in plume", in_plume()), ("top-down 40 m", top_down()), ("beside", beside())] {
            for (w, h, step) in [(64, 64, 1), (160, 120, 3), (640, 480, 23)] {
                let k = k640().scaled(w, h);
                let (worst, max) = splat_errors(&plume, &pose, &k, step);
                assert!(max > 1e-3, "{name}: the plume is in view");
                assert!(worst <= 1.0, "{name} {w}x{h}: error {worst:.2} of the tolerance (2.5 % + 0.5 % of the maximum {max:.2e})");
            }
        }
    }

    #[test]
    fn camera_inside_fresh_puffs() {
        // the camera sits at the source: the puffs around it are young and dense
        let p = PlumeParams { source_m: vec![0.0, 0.0, 3.0], ..PlumeParams::default() };
        let mut plume = Plume::new(&p, 2).unwrap();
        for _ in 0..30 {
            plume.step(0.1, [0.0, 1.0, 0.0]);
        }
        for pose in [
            CameraPose::looking([0.0, 0.5, 3.0], FRAC_PI_2, 0.0),
            CameraPose::looking([0.0, 0.5, 3.0], -FRAC_PI_2, -30.0),
            CameraPose::looking([0.2, 1.0, 3.2], 0.3, 20.0),
        ] {
            let k = k640().scaled(96, 72);
            let (worst, max) = splat_errors(&plume, &pose, &k, 1);
            assert!(max > 1e-3);
            assert!(worst <= 1.0, "error {worst:.2} of the tolerance (2.5 % + 0.5 % of the maximum {max:.2e})");
        }
    }

    #[test]
    fn masks_match_the_exact_threshold_and_the_cull_does_not_change_them() {
        let plume = steady();
        let thr = DEFAULT_MASK_THRESHOLD_KGPM2;
        for pose in [in_plume(), top_down(), beside()] {
            for (w, h) in [(64, 64), (160, 120)] {
                let k = k640().scaled(w, h);
                let mut r = Renderer::new(k);
                let mut mask = Vec::new();
                r.render_mask(&plume, &pose, &k, thr, &mut mask);
                // the same without (almost) any cull
                r.columns(&plume, &pose, &k, thr * 1e-7, MASK_SAMPLES_PER_SIGMA, MASK_GRAZING_FLOOR);
                let uncut: Vec<u8> = r.col_pyr.levels[0].col.iter().map(|&c| if c as f64 >= thr { 255 } else { 0 }).collect();
                // the cull only flips pixels within 2 % of the threshold, and few of them
                let mut cull_diff = 0;
                for ((a, b), &c) in mask.iter().zip(&uncut).zip(&r.col_pyr.levels[0].col) {
                    if a != b {
                        cull_diff += 1;
                        assert!((c as f64 - thr).abs() < 0.02 * thr, "cull flipped a pixel at {c:.4e}");
                    }
                }
                assert!(cull_diff <= mask.len() / 500, "cull changed {cull_diff} pixels");
                let (mut diff, mut on, mut worst_flip) = (0, 0, 0.0f64);
                for v in 0..h as usize {
                    for u in 0..w as usize {
                        let e = exact_column_kgpm2(&plume, &pose, &k, u as f64 + 0.5, v as f64 + 0.5);
                        let m = mask[v * w as usize + u];
                        on += (e >= thr) as usize;
                        if (m == 255) != (e >= thr) {
                            diff += 1;
                            worst_flip = worst_flip.max((e - thr).abs() / thr);
                        }
                    }
                }
                // within 2 % of the threshold, up to 15 % along the plume's contact line with the ground
                // seen at a grazing angle (`MASK_GRAZING_FLOOR`; the class-D vertical spread puts more
                // smoke on the ground than the earlier plume, whose worst was 12 %)
                assert!(worst_flip < 0.15, "a pixel {worst_flip:.3} off the threshold flipped");
                assert!(on > 0);
                // flips are boundary pixels near the threshold (above), and few
                assert!(diff * 100 <= (5 * on).max(mask.len() / 2), "{diff} of {on} mask pixels differ from the exact mask");
            }
        }
    }

    #[test]
    fn mask_is_monotone_in_the_threshold_and_empty_without_smoke_in_view() {
        let plume = steady();
        let k = k640().scaled(160, 120);
        let mut r = Renderer::new(k);
        for pose in [in_plume(), top_down()] {
            let mut prev: Option<Vec<u8>> = None;
            let mut counts = vec![];
            for thr in [1e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2, 3e-2] {
                let mut m = Vec::new();
                r.render_mask(&plume, &pose, &k, thr, &mut m);
                if let Some(p) = &prev {
                    assert!(m.iter().zip(p).all(|(a, b)| *a <= *b), "a pixel on at {thr} is off at a lower threshold");
                }
                counts.push(m.iter().filter(|&&v| v > 0).count());
                prev = Some(m);
            }
            assert!(counts[0] > counts[counts.len() - 1], "{counts:?}");
        }
        let mut m = Vec::new();
        // looking at the sky with no plume
        r.render_mask(&empty(), &CameraPose::looking([0.0, 0.0, 5.0], 0.0, 30.0), &k, 1e-6, &mut m);
        assert!(m.iter().all(|&v| v == 0));
        // the plume behind the camera (it goes north; the camera looks south from south of the source)
        r.render_mask(&plume, &CameraPose::looking([0.0, -30.0, 5.0], -FRAC_PI_2, 0.0), &k, DEFAULT_MASK_THRESHOLD_KGPM2, &mut m);
        assert!(m.iter().all(|&v| v == 0));
    }

    fn luma(p: &[u8]) -> f64 {
        0.299 * p[0] as f64 + 0.587 * p[1] as f64 + 0.114 * p[2] as f64
    }

    #[test]
    fn smoke_appears_where_the_ground_truth_says() {
        let plume = steady();
        let look = quiet_look();
        for pose in [top_down(), beside()] {
            let k = k640().scaled(160, 120);
            let mut r = Renderer::new(k);
            let (mut with, mut without) = (Vec::new(), Vec::new());
            r.render_rgb(&plume, &pose, &look, 1, &mut with);
            r.render_rgb(&empty(), &pose, &look, 1, &mut without);
            let mut mask = Vec::new();
            r.render_mask(&plume, &pose, &k, DEFAULT_MASK_THRESHOLD_KGPM2, &mut mask);
            let (mut dense, mut clear, mut dense_luma) = (0, 0, 0.0);
            // "far from the plume": no column in a 5-pixel neighbourhood (the half-resolution smoke
            // of RGB frames and the plume's sharp contact line with the ground spread a pixel or two)
            let near: Vec<f64> = (0..120 * 160).map(|i| exact_column_kgpm2(&plume, &pose, &k, (i % 160) as f64 + 0.5, (i / 160) as f64 + 0.5)).collect();
            let far_from_smoke =
                |u: usize, v: usize| (v.saturating_sub(2)..(v + 3).min(120)).all(|y| (u.saturating_sub(2)..(u + 3).min(160)).all(|x| near[y * 160 + x] < 1e-7));
            for v in 0..120 {
                for u in 0..160 {
                    let e = exact_column_kgpm2(&plume, &pose, &k, u as f64 + 0.5, v as f64 + 0.5);
                    let i = v * 160 + u;
                    let (a, b) = (&with[3 * i..3 * i + 3], &without[3 * i..3 * i + 3]);
                    if e >= 1.5 * DEFAULT_MASK_THRESHOLD_KGPM2 {
                        dense += 1;
                        assert_eq!(mask[i], 255);
                        // white/grey smoke: bright, nearly colourless, unlike the green field under it
                        let chroma = a.iter().max().unwrap() - a.iter().min().unwrap();
                        assert!(chroma < 40, "pixel ({u}, {v}) {a:?}");
                        dense_luma += luma(a);
                        let d: i32 = a.iter().zip(b).map(|(x, y)| (*x as i32 - *y as i32).abs()).sum();
                        assert!(d > 40, "pixel ({u}, {v}): {a:?} vs background {b:?}");
                    } else if e < 1e-7 && far_from_smoke(u, v) {
                        clear += 1;
                        assert_eq!(mask[i], 0);
                        assert!(a.iter().zip(b).all(|(x, y)| (*x as i32 - *y as i32).abs() <= 1), "pixel ({u}, {v}): {a:?} vs {b:?}");
                    }
                }
            }
            assert!(dense > 50 && clear > 500, "dense {dense}, clear {clear}");
            // white/grey on average (the shaded underside may be darker)
            assert!(dense_luma / dense as f64 > 140.0, "mean smoke luma {}", dense_luma / dense as f64);
        }
    }

    #[test]
    fn same_inputs_and_seed_give_the_same_bytes() {
        let plume = steady();
        let k = k640().scaled(200, 150);
        let mut r1 = Renderer::new(k);
        let mut r2 = Renderer::new(k);
        let mut rng = Rng::new(4);
        let mut looks = vec![Look::default()];
        looks.extend((0..4).map(|_| Look::random(&mut rng)));
        for look in &looks {
            let (mut a, mut b, mut c) = (Vec::new(), Vec::new(), Vec::new());
            r1.render_rgb(&plume, &in_plume(), look, 11, &mut a);
            r2.render_rgb(&plume, &in_plume(), look, 11, &mut b);
            assert_eq!(a, b);
            r1.render_rgb(&plume, &beside(), look, 11, &mut c); // buffers reused for another view
            r1.render_rgb(&plume, &in_plume(), look, 11, &mut c);
            assert_eq!(a, c);
            if look.noise_sigma > 0.5 {
                r1.render_rgb(&plume, &in_plume(), look, 12, &mut c);
                assert_ne!(a, c, "another seed gives other noise");
            }
        }
        let (mut a, mut b) = (Vec::new(), Vec::new());
        r1.render_mask(&plume, &top_down(), &k, 1e-3, &mut a);
        r2.render_mask(&plume, &top_down(), &k, 1e-3, &mut b);
        assert_eq!(a, b);
    }

    #[test]
    fn random_looks_change_the_picture_but_not_the_mask() {
        let plume = steady();
        let k = k640().scaled(160, 120);
        let mut r = Renderer::new(k);
        let mut rng = Rng::new(8);
        let mut frames = vec![];
        for _ in 0..3 {
            let mut f = Vec::new();
            r.render_rgb(&plume, &beside(), &Look::random(&mut rng), 1, &mut f);
            frames.push(f);
        }
        assert_ne!(frames[0], frames[1]);
        assert_ne!(frames[1], frames[2]);
        // sensor noise statistics: the default look's sigma of 1 level
        let mut a = Vec::new();
        let mut b = Vec::new();
        r.render_rgb(&empty(), &beside(), &quiet_look(), 1, &mut a);
        r.render_rgb(&empty(), &beside(), &Look { noise_sigma: 3.0, ..Look::default() }, 1, &mut b);
        let d: Vec<f64> = a.iter().zip(&b).filter(|(x, _)| **x > 10 && **x < 245).map(|(x, y)| *y as f64 - *x as f64).collect();
        let mean = d.iter().sum::<f64>() / d.len() as f64;
        let sd = (d.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / d.len() as f64).sqrt();
        assert!(mean.abs() < 0.1 && (sd - 3.0).abs() < 0.2, "noise mean {mean}, sd {sd}");
    }
}
