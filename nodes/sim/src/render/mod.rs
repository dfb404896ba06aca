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
//! - Smoke texture (`Look::smoke_texture`, off by default): Gaussian puffs alone make smooth smoke,
//!   in which optical flow has nothing to hold on to; real smoke shows eddies that the wind carries.
//!   With it on, the column density of the RGB frame's smoke is modulated by a fractal noise fixed
//!   in the smoke and carried by the plume's drift (`texture_smoke`); the shading's normals and
//!   self-shadowing turn it into visible structure. Masks and column images stay unmodulated.
//!
//! Limits: no smoke shadow on the ground or on itself from the true sun direction (S is a proxy
//! from the view depth), no multiple scattering beyond the isotropic blend, no haze in front of the
//! smoke (the plume is within a few hundred metres, where haze is a few per cent), no terrain, no
//! objects, a flat-colour sun glow rather than a sky model, no motion blur of moving smoke, rays
//! from a camera below 1 cm are treated as from 1 cm.
//!
//! # Files
//!
//! This file holds the constants and [`Renderer`]; `frame` the per-pixel rays, `pyramid` the
//! column pyramid (the splatting above), `shading` the per-frame light, sky and smoke constants,
//! `textures` the ground and sky, `maths` the shared functions, `image_file` errors and PNG output,
//! `tests` the tests (against `exact_column_kgpm2` and the look's invariants).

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
/// The smoke texture (`Look::smoke_texture`) is fixed in the horizontal plane at this height, m —
/// about where the plume's body is in its dispersing region; seen from tens of metres up, a metre
/// either way moves a feature by a few per cent of its image offset.
const SMOKE_TEXTURE_HEIGHT_M: f64 = 2.0;
/// Its largest feature, m, and the octaves below it (each half the size, half the weight): eddies
/// of 0.5–2 m, what the smoke from a grenade shows seen from 30–60 m.
const SMOKE_TEXTURE_CELL_M: f64 = 2.0;
const SMOKE_TEXTURE_OCTAVES: u32 = 3;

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

mod frame;
mod image_file;
mod maths;
mod pyramid;
mod shading;
mod textures;

pub use frame::*;
pub use image_file::*;
use maths::*;
pub use pyramid::*;
use shading::*;
use textures::*;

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
        if look.smoke_texture > 0.0 {
            self.texture_smoke(&fr, look.smoke_texture.min(1.0), plume.drift_m());
        }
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

    /// The smoke's own structure: each RGB smoke sample's column density × (1 + a·n), n in [−1, 1]
    /// a fractal value noise at the point where the sample's ray meets the plane
    /// `SMOKE_TEXTURE_HEIGHT_M` up, less the plume's drift, so the structure is carried with the
    /// smoke (frozen turbulence) and moves as the smoke does in the image. Rays that do not come
    /// down to that plane are left smooth.
    fn texture_smoke(&mut self, fr: &Frame, amplitude: f64, drift: [f64; 3]) {
        let lv = &mut self.rgb_pyr.levels[RGB_SMOKE_LEVEL];
        if !lv.used {
            return;
        }
        for j in 0..lv.sy {
            let y = lv.ys[j];
            for i in 0..lv.sx {
                let idx = j * lv.sx + i;
                let c = lv.col[idx];
                if c <= 0.0 {
                    continue;
                }
                let w = fr.dir(lv.xs[i], y);
                let s = (fr.o[2] - SMOKE_TEXTURE_HEIGHT_M) / -w[2];
                if !(w[2] < 0.0 && s > 0.0) {
                    continue;
                }
                let (px, py) = (fr.o[0] + s * w[0] - drift[0], fr.o[1] + s * w[1] - drift[1]);
                let (mut n, mut wsum, mut weight, mut cell) = (0.0, 0.0, 1.0, SMOKE_TEXTURE_CELL_M);
                for o in 0..SMOKE_TEXTURE_OCTAVES {
                    n += weight * value_noise(px / cell, py / cell, 1 << 30, 0x534d_4f4b + o as u64);
                    wsum += weight;
                    weight *= 0.5;
                    cell *= 0.5;
                }
                let n = 2.0 * n / wsum - 1.0;
                lv.col[idx] = (c as f64 * (1.0 + amplitude * n).max(0.0)) as f32;
            }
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
mod tests;
