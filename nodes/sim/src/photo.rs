//! The authors' observer method, the **photo observer**: a nadir photograph of the plume taken by a
//! second drone hovering above it, thresholded with Otsu's method, and measured with the same
//! contour / mean-line / distance code as the column-density observer (`observer`).
//!
//! The paper (Pal et al., "Autonomous Drone for Dynamic Smoke Plume Tracking", §evaluation) flies
//! an observer drone above the plume with its camera pointing straight down, thresholds the photo,
//! keeps the largest external contour filled, takes per image row the mean x of the smoke pixels as
//! the plume's mean line and measures the tracking drone, projected into the photo, against both.
//! `observer` computes the same quantities from the puffs' column density; this module does it the
//! authors' way, from rendered pixels, so the two can be compared (which outline does a score
//! depend on?).
//!
//! # The camera
//!
//! - **Where**: `altitude_m` above the ground (z = 0), over the point `centre_downwind_m` along the
//!   plume's downwind axis from the source (crosswind 0), in the observer's `AxisFrame`.
//! - **Sensor**: the authors' camera, `width`×`height` = 640×480 px, fx = fy = 417 px (75° across the
//!   long side). Pixels must be square (`fx_px == fy_px`) because the observer grid's cells are.
//! - **Orientation**: looking straight down (pitch −90°), yawed to the downwind heading and held in
//!   **portrait** — the sensor rolled 90° so its long side lies along the wind, where the plume is
//!   long. The photo is therefore `height` px wide and `width` px tall (480 × 640 by default): its
//!   **image rows are stations** along the downwind axis and its columns are crosswind positions,
//!   so the paper's "per image row the mean x" is the mean crosswind position per station.
//!   **Image up is downwind** and **image right is +c** (to the right of an observer facing
//!   downwind): a map view, the same as `observer::render_topdown`'s plot (for wind along +y: north
//!   up, east right). Photo row 0 is the most downwind station; the row index grows **upwind**.
//!   (A camera cannot give "row index grows downwind" and "+c to the right" at once without a
//!   mirror; this module keeps the camera real and flips the row index in the grid instead.)
//!
//! # Pixels on the ground (`GridGeom` of the photo)
//!
//! With the camera at height `H` and focal length `f` (px), the ray through pixel coordinate
//! `(u, v)` (pixel centres at +0.5, principal point `(cx, cy)` at the photo's centre) meets the
//! ground at
//!
//! `station = centre_downwind_m + (cy − v)·H/f`, `cross = (u − cx)·H/f`.
//!
//! That is a square grid of `cell_m = H/f` (0.192 m by default), so the photo's mask is an
//! `observer::Mask` on a `GridGeom` with `rows` = photo rows, `cols` = photo columns,
//! `station0_m = centre − rows/2·cell_m`, `cross0_m = −cols/2·cell_m`: grid row `i` is photo row
//! `rows − 1 − i`, grid column `j` is photo column `j`, and `row_station_m(i)` / `col_cross_m(j)` are
//! the ground point under that pixel's centre (exact; tested against rays cast with
//! `CameraPose::ray`). `PlumeShape::from_mask` then does the contour, the mean line and the
//! distances, exactly as for the column observer.
//!
//! Anything above the ground is seen **displaced outward** from the image centre by parallax: a
//! point at height `z` over the ground point at horizontal offset `d` from the camera's foot appears
//! at the ground point `d·H/(H − z)` (a drone 4 m up, 50 m from the centre, seen from 80 m: 2.6 m
//! outward). Both the smoke (2–10 m up) and the tracking drone are seen this way, as in the
//! authors' photos; the drone is projected through the same camera (`PhotoObserver::project_drone`)
//! so that drone and smoke are displaced alike.
//!
//! # Defaults
//!
//! - `altitude_m` = 80 m: the footprint along the wind is `altitude·width/fx` = 80·640/417 =
//!   122.8 m, which centred at `centre_downwind_m` = 55 m covers stations −6.4 … 116.4 m — the
//!   source with a margin upwind (a drone that overshoots it stays in view) to beyond where the
//!   runs start (30–70 m downwind, `start.downwind_m`); across the wind it covers 80·480/417 = 92 m
//!   (±46 m, like the column observer's ±50 m). 80 m is also under the 120 m ceiling that drone
//!   rules (EU open category, FAA part 107) allow, so an observer drone could really fly there.
//!   Higher would cover the column observer's whole 150 m at the price of coarser pixels (0.24 m at
//!   100 m, still finer than its 0.5 m cells).
//! - The photo uses `Look::default()` (clear summer day, green field, white smoke) and sensor noise
//!   seeded with `PHOTO_NOISE_SEED`, so the same plume gives the same photo bytes.
//!
//! # Grey and threshold
//!
//! - **Grey** (`grey_of_rgb`): ITU-R BT.601 luma `0.299 R + 0.587 G + 0.114 B`, rounded, computed
//!   as OpenCV's `cvtColor(…, RGB2GRAY)` computes it for 8-bit images (14-bit fixed point:
//!   `(4899 R + 9617 G + 1868 B + 8192) >> 14`), so the grey values are the ones the authors' Python
//!   would get.
//! - **Threshold** (`otsu_threshold`): Otsu's method (Otsu 1979) on the 256-bin histogram of the
//!   whole photo: the `t` that maximises the between-class variance `q₁q₂(μ₁ − μ₂)²` of the classes
//!   `grey ≤ t` and `grey > t`; foreground (smoke) is `grey > t`, OpenCV's `THRESH_BINARY |
//!   THRESH_OTSU`. Ties go to the smallest `t`, as in OpenCV (for two separated grey levels that is
//!   the top of the darker one). A uniform photo has no split: its value is returned, so nothing is
//!   foreground (OpenCV would return 0 and call every non-black pixel smoke).
//! - **Smoke is the bright class.** In `Look::default()` seen from above the smoke is white
//!   (albedo 0.95) over a darker green field, so the foreground `grey > t` is the smoke. Measured on
//!   the default plume (seed 7, 60 s in a 4.5 m/s wind; the real-plume test): ground grey mostly
//!   50–100 (mean 83 outside the outline), the plume 150–200 (mean 171 inside it), Otsu's `t` = 126.
//!   This is a property of the look, not of the method, and only the default look was measured:
//!   darker smoke (`Look::random` draws albedo 0.12–0.45 for 10 % of its looks) or snow and concrete
//!   grounds may reverse or remove the contrast; the photo observer only uses the default look.
//! - **Where the outline falls.** On that plume the Otsu contour lies at an optical depth of about
//!   0.23 (quartiles 0.19–0.26 along its pixels' rays): thinner smoke than the column observer's
//!   τ = 1 default and its τ = 0.4 comparison, so the photo's plume is wider — 40 m downwind 12.3 m
//!   against 9.0 m (τ = 1) and 11.0 m (τ = 0.4); over stations 0–110 m its area is 1390 m² against
//!   995 m² and 1204 m². Where the contrast sits is set by the look's exposure and the ground, which
//!   is why `observer` defines smoke by column density instead.
//! - **Plume**: `Mask` → `PlumeShape::from_mask`: largest 8-connected bright region, holes filled
//!   (the paper's largest external contour, filled), contour, smoothed row means (see `observer`).
//!
//! # Limits
//!
//! - Otsu always splits the histogram: a photo without smoke still has a "plume" (the brighter
//!   patches of the ground), and a plume reaching beyond the footprint is cut at the photo's edge.
//! - The outline is where the photo is bright, which depends on lighting and ground, not on a
//!   column density (the real-plume test prints its widths beside the column observer's).
//! - Cost: one photo (render, grey, Otsu, mask) takes ≈ 25–40 ms on one core in release, after a
//!   one-time ≈ 0.7 s for the renderer's ground texture in the first frame of a process; the
//!   `PlumeShape` of its 307 200 cells adds ≈ 4 ms.
//! - The drone is a point projected into the photo; it is not drawn, and never hides smoke.

use crate::appearance::Look;
use crate::camera::{CameraPose, Intrinsics};
use crate::observer::{AxisFrame, GridGeom, Mask, PlumeShape, MAX_GRID_CELLS};
use crate::plume::Plume;
use crate::render::Renderer;
use serde::{Deserialize, Serialize};

/// Default camera height above the ground, m (module docs: "Defaults"): 80·640/417 = 122.8 m of
/// ground along the wind.
pub const DEFAULT_ALTITUDE_M: f64 = 80.0;

/// Default station the camera hovers over, m downwind of the source: the middle of the useful
/// range (source to ≈ 115 m), so the footprint starts 6 m upwind of the source.
pub const DEFAULT_CENTRE_DOWNWIND_M: f64 = 55.0;

/// The authors' observer camera (640×480 px, fx = fy = 417 px): sensor width, px.
pub const AUTHORS_WIDTH_PX: i64 = 640;
/// The authors' observer camera: sensor height, px.
pub const AUTHORS_HEIGHT_PX: i64 = 480;
/// The authors' observer camera: focal length, px (75° across the 640 px side).
pub const AUTHORS_FOCAL_PX: f64 = 417.0;

/// Lowest camera height accepted, m: the tracking drone flies at 2–6 m; below 10 m it would come
/// within a few metres of the observer and parallax (`H/(H − z)`) would dominate the measurement.
pub const MIN_ALTITUDE_M: f64 = 10.0;

/// Highest camera height accepted, m: at 1 km a pixel is 2.4 m on the ground, coarser than the
/// plume is wide near its source.
pub const MAX_ALTITUDE_M: f64 = 1000.0;

/// Relative tolerance of `fx_px == fy_px`: the observer grid's cells are square.
const SQUARE_PIXEL_TOLERANCE: f64 = 1e-9;

/// Seed of the photo's sensor noise: fixed, so a plume gives the same photo bytes every time.
pub const PHOTO_NOISE_SEED: u64 = 0x5048_4f54_4f00_0001;

/// BT.601 luma weights in OpenCV's 14-bit fixed point (`cvtColor` RGB2GRAY for 8-bit images);
/// 4899 + 9617 + 1868 = 2¹⁴.
const LUMA_R: u32 = 4899;
const LUMA_G: u32 = 9617;
const LUMA_B: u32 = 1868;
const LUMA_SHIFT: u32 = 14;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhotoParams {
    /// Score runs with the photo observer too (the caller's switch; `PhotoObserver` ignores it).
    pub enabled: bool,
    /// Height of the observer camera above the ground, m (module docs: "Defaults").
    pub altitude_m: f64,
    /// Sensor width (long side) in px; it lies along the wind, so it is the photo's row count.
    pub width: i64,
    /// Sensor height (short side) in px; the photo's column count (crosswind).
    pub height: i64,
    /// Focal length along the sensor's width, px.
    pub fx_px: f64,
    /// Focal length along the sensor's height, px (must equal `fx_px`: square pixels).
    pub fy_px: f64,
    /// Station the camera hovers over, m downwind of the source.
    pub centre_downwind_m: f64,
    /// Photos per second while the run is scored. A photo costs 25–40 ms to render on one core,
    /// six times a camera frame's share of a 5 Hz column sample, so the photo observer samples at 1 Hz:
    /// still 60 samples a minute, and the plume changes on the meander's 30 s scale.
    pub rate_hz: f64,
}

impl Default for PhotoParams {
    fn default() -> Self {
        PhotoParams {
            enabled: true,
            altitude_m: DEFAULT_ALTITUDE_M,
            width: AUTHORS_WIDTH_PX,
            height: AUTHORS_HEIGHT_PX,
            fx_px: AUTHORS_FOCAL_PX,
            fy_px: AUTHORS_FOCAL_PX,
            centre_downwind_m: DEFAULT_CENTRE_DOWNWIND_M,
            rate_hz: 1.0,
        }
    }
}

impl PhotoParams {
    pub fn validate(&self) -> Result<(), String> {
        let bad = |key: &str, expect: &str, value: String| Err(format!("observer.photo.{key} must be {expect}, got {value}"));
        if !(self.altitude_m.is_finite() && (MIN_ALTITUDE_M..=MAX_ALTITUDE_M).contains(&self.altitude_m)) {
            return bad("altitude_m", "in [10, 1000]", self.altitude_m.to_string());
        }
        if !(16..=4096).contains(&self.width) {
            return bad("width", "within 16..4096", self.width.to_string());
        }
        if !(16..=4096).contains(&self.height) {
            return bad("height", "within 16..4096", self.height.to_string());
        }
        if self.width * self.height > MAX_GRID_CELLS as i64 {
            return bad("width", "such that width·height <= 4e6 (the observer grid's limit)", format!("{}x{}", self.width, self.height));
        }
        if !(self.fx_px.is_finite() && self.fx_px > 1.0) {
            return bad("fx_px", "finite and > 1", self.fx_px.to_string());
        }
        if !(self.fy_px.is_finite() && (self.fy_px - self.fx_px).abs() <= SQUARE_PIXEL_TOLERANCE * self.fx_px) {
            return bad("fy_px", "equal to fx_px (square pixels)", self.fy_px.to_string());
        }
        if !self.centre_downwind_m.is_finite() {
            return bad("centre_downwind_m", "finite", self.centre_downwind_m.to_string());
        }
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= 30.0) {
            return bad("rate_hz", "in (0, 30]", self.rate_hz.to_string());
        }
        Ok(())
    }

    /// Intrinsics of the photo as stored: the sensor in portrait, `height` px wide and `width` px
    /// tall, principal point at the centre.
    pub fn intrinsics(&self) -> Intrinsics {
        let (w, h) = (self.height.clamp(1, 4096) as u32, self.width.clamp(1, 4096) as u32);
        Intrinsics { width: w, height: h, fx: self.fy_px, fy: self.fx_px, cx: w as f64 / 2.0, cy: h as f64 / 2.0 }
    }

    /// Ground covered along the wind, m (`altitude·width/fx`).
    pub fn footprint_downwind_m(&self) -> f64 {
        self.altitude_m * self.width as f64 / self.fx_px
    }

    /// Ground covered across the wind, m (`altitude·height/fy`).
    pub fn footprint_crosswind_m(&self) -> f64 {
        self.altitude_m * self.height as f64 / self.fy_px
    }
}

/// ITU-R BT.601 luma of an RGB8 image (3 bytes a pixel; a trailing partial pixel is ignored),
/// rounded as OpenCV's `cvtColor(RGB2GRAY)` rounds it (module docs: "Grey and threshold").
pub fn grey_of_rgb(rgb: &[u8]) -> Vec<u8> {
    rgb.chunks_exact(3).map(|p| ((LUMA_R * p[0] as u32 + LUMA_G * p[1] as u32 + LUMA_B * p[2] as u32 + (1 << (LUMA_SHIFT - 1))) >> LUMA_SHIFT) as u8).collect()
}

/// Otsu's threshold of an 8-bit image: foreground is `grey > t` (OpenCV's `THRESH_BINARY |
/// THRESH_OTSU`); ties go to the smallest `t`. A uniform image returns its value (nothing is
/// foreground); an empty one 255.
pub fn otsu_threshold(grey: &[u8]) -> u8 {
    let mut hist = [0_u64; 256];
    for &g in grey {
        hist[g as usize] += 1;
    }
    let n = grey.len() as u64;
    if n == 0 {
        return u8::MAX;
    }
    let total = n as f64;
    let mu: f64 = hist.iter().enumerate().map(|(i, &h)| i as f64 * h as f64).sum::<f64>() / total;
    let (mut n1, mut sum1) = (0_u64, 0.0_f64);
    let (mut best, mut best_t) = (f64::NEG_INFINITY, None);
    for (t, &h) in hist.iter().enumerate() {
        n1 += h;
        sum1 += t as f64 * h as f64;
        if n1 == 0 || n1 == n {
            continue;
        }
        let q1 = n1 as f64 / total;
        let q2 = 1.0 - q1;
        let mu1 = sum1 / n1 as f64;
        let mu2 = (mu * total - sum1) / (n - n1) as f64;
        let between = q1 * q2 * (mu1 - mu2) * (mu1 - mu2);
        if between > best {
            best = between;
            best_t = Some(t as u8);
        }
    }
    // no split: every pixel has the same value
    best_t.unwrap_or(grey[0])
}

/// Otsu-threshold a grey photo and lay it on `geom` (the photo's grid): returns the threshold and
/// the mask `grey > t`. `grey` is in the photo's layout — `geom.cols` px wide, `geom.rows` px tall,
/// row 0 the most downwind station — so grid row `i` reads photo row `geom.rows − 1 − i`. Pixels
/// missing from a short `grey` are background.
pub fn mask_of_grey(grey: &[u8], geom: GridGeom) -> (u8, Mask) {
    let t = otsu_threshold(grey);
    let mut cells = Vec::with_capacity(geom.len());
    for i in 0..geom.rows {
        let r = geom.rows - 1 - i;
        for j in 0..geom.cols {
            cells.push(grey.get(r * geom.cols + j).is_some_and(|&g| g > t));
        }
    }
    (t, Mask { geom, cells })
}

/// One nadir photo and what the method makes of it.
#[derive(Debug, Clone, PartialEq)]
pub struct Photo {
    /// RGB8, row-major, `geom.cols` px wide, `geom.rows` px tall, row 0 the most downwind station.
    pub rgb: Vec<u8>,
    /// BT.601 grey of `rgb`, same layout.
    pub grey: Vec<u8>,
    /// Otsu's threshold: smoke is `grey > threshold`.
    pub threshold: u8,
    /// The smoke pixels on the photo's ground grid (grid row `i` = photo row `rows − 1 − i`).
    pub mask: Mask,
    /// The photo's pixels on the ground (module docs: "Pixels on the ground").
    pub geom: GridGeom,
}

impl Photo {
    /// The plume in the photo (largest region, holes filled, contour, mean line), `None` when no
    /// pixel is above the threshold.
    pub fn shape(&self, mean_line_smoothing_m: f64) -> Option<PlumeShape> {
        PlumeShape::from_mask(&self.mask, mean_line_smoothing_m)
    }
}

/// The observer drone with its camera (module docs).
#[derive(Debug, Clone)]
pub struct PhotoObserver {
    params: PhotoParams,
    frame: AxisFrame,
    k: Intrinsics,
    pose: CameraPose,
    geom: GridGeom,
    look: Look,
    renderer: Renderer,
}

impl PhotoObserver {
    /// An observer camera over the plume axis of `frame` (see `PhotoParams`); `params` are
    /// validated.
    pub fn new(params: &PhotoParams, frame: AxisFrame) -> Result<PhotoObserver, String> {
        params.validate()?;
        let k = params.intrinsics();
        let foot = frame.to_enu([params.centre_downwind_m, 0.0]);
        // image up = heading: yaw to the downwind direction; image right is then the crosswind axis
        let yaw = frame.downwind[1].atan2(frame.downwind[0]);
        let pose = CameraPose::looking([foot[0], foot[1], params.altitude_m], yaw, -90.0);
        let cell_m = params.altitude_m / k.fx;
        let (rows, cols) = (k.height as usize, k.width as usize);
        let geom = GridGeom { frame, cell_m, station0_m: params.centre_downwind_m - k.cy * cell_m, cross0_m: -k.cx * cell_m, rows, cols };
        Ok(PhotoObserver { params: params.clone(), frame, k, pose, geom, look: Look::default(), renderer: Renderer::new(k) })
    }

    pub fn params(&self) -> &PhotoParams {
        &self.params
    }
    pub fn frame(&self) -> AxisFrame {
        self.frame
    }
    /// Intrinsics of the stored (portrait) photo.
    pub fn intrinsics(&self) -> &Intrinsics {
        &self.k
    }
    pub fn pose(&self) -> &CameraPose {
        &self.pose
    }
    /// The photo's pixels on the ground.
    pub fn geom(&self) -> GridGeom {
        self.geom
    }

    /// `[station_m, cross_m]` of the ground point seen at pixel coordinate `(u, v)` of the photo
    /// (pixel centres at +0.5).
    pub fn pixel_ground_m(&self, u: f64, v: f64) -> [f64; 2] {
        let cell = self.geom.cell_m;
        [self.params.centre_downwind_m + (self.k.cy - v) * cell, (u - self.k.cx) * cell]
    }

    /// Take the photo of `plume` (`Look::default()`, `PHOTO_NOISE_SEED`), grey it, threshold it.
    pub fn photograph(&mut self, plume: &Plume) -> Photo {
        let mut rgb = Vec::with_capacity(self.geom.len() * 3);
        self.renderer.render_rgb(plume, &self.pose, &self.look, PHOTO_NOISE_SEED, &mut rgb);
        let grey = grey_of_rgb(&rgb);
        let (threshold, mask) = mask_of_grey(&grey, self.geom);
        Photo { rgb, grey, threshold, mask, geom: self.geom }
    }

    /// The tracking drone at `drone_enu` projected through the camera into the photo, as the
    /// `[station_m, cross_m]` of the ground point that pixel shows (what `PlumeShape::measure`
    /// takes); parallax included. `None` when it is outside the photo or not below the camera.
    pub fn project_drone(&self, drone_enu: [f64; 3]) -> Option<[f64; 2]> {
        if !drone_enu.iter().all(|v| v.is_finite()) {
            return None;
        }
        let (u, v, _) = self.pose.project(&self.k, drone_enu)?;
        let inside = (0.0..self.k.width as f64).contains(&u) && (0.0..self.k.height as f64).contains(&v);
        inside.then(|| self.pixel_ground_m(u, v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observer::{ObserverParams, TopDown, DEFAULT_THRESHOLD_KGPM2};
    use crate::plume::PlumeParams;
    use crate::rng::Rng;

    /// The paper's frame: source at the origin, wind along +y (station = y, cross = x).
    fn frame() -> AxisFrame {
        AxisFrame::from_wind([0.0, 0.0, 2.0], [0.0, 4.5, 0.0])
    }

    fn observer() -> PhotoObserver {
        PhotoObserver::new(&PhotoParams::default(), frame()).expect("default params are valid")
    }

    /// A grey photo drawn by casting each pixel's ray with `CameraPose::ray` (independent of
    /// `GridGeom`'s mapping) to the ground: `bright` where `smoke(station, cross)` of the hit
    /// point, `dark` elsewhere, both with ±3 levels of noise.
    fn ray_cast_grey(obs: &PhotoObserver, smoke: impl Fn(f64, f64) -> bool, bright: u8, dark: u8) -> Vec<u8> {
        let k = *obs.intrinsics();
        let pose = *obs.pose();
        let mut rng = Rng::new(11);
        let mut grey = Vec::with_capacity((k.width * k.height) as usize);
        for r in 0..k.height {
            for c in 0..k.width {
                let d = pose.ray(&k, c as f64 + 0.5, r as f64 + 0.5);
                let t = -pose.pos[2] / d[2];
                let sc = obs.frame().to_frame([pose.pos[0] + t * d[0], pose.pos[1] + t * d[1], 0.0]);
                let base = if smoke(sc[0], sc[1]) { bright } else { dark };
                grey.push((base as f64 + rng.range(-3.0, 3.0)).round().clamp(0.0, 255.0) as u8);
            }
        }
        grey
    }

    fn on_ground(obs: &PhotoObserver, sc: [f64; 2], z: f64) -> [f64; 3] {
        let e = obs.frame().to_enu(sc);
        [e[0], e[1], z]
    }

    #[test]
    fn params_defaults_footprint_and_errors() {
        let p = PhotoParams::default();
        p.validate().unwrap();
        assert!((p.footprint_downwind_m() - 122.78).abs() < 0.01, "{}", p.footprint_downwind_m());
        assert!((p.footprint_crosswind_m() - 92.09).abs() < 0.01, "{}", p.footprint_crosswind_m());
        let g = observer().geom();
        assert_eq!((g.rows, g.cols), (640, 480));
        assert!((g.cell_m - 80.0 / 417.0).abs() < 1e-12);
        // the footprint holds the source (with margin) and the runs' start range
        assert!(g.station0_m < -5.0 && g.station0_m + g.rows as f64 * g.cell_m > 115.0);
        assert!((g.cross0_m + 46.04).abs() < 0.01);
        let bad = PhotoParams { altitude_m: 5.0, ..PhotoParams::default() };
        assert_eq!(bad.validate().unwrap_err(), "observer.photo.altitude_m must be in [10, 1000], got 5");
        let bad = PhotoParams { fy_px: 400.0, ..PhotoParams::default() };
        assert!(bad.validate().unwrap_err().starts_with("observer.photo.fy_px"));
        let bad = PhotoParams { width: -640, ..PhotoParams::default() };
        assert!(bad.validate().unwrap_err().starts_with("observer.photo.width"));
        let bad = PhotoParams { centre_downwind_m: f64::NAN, ..PhotoParams::default() };
        assert!(bad.validate().unwrap_err().starts_with("observer.photo.centre_downwind_m"));
        assert!(PhotoObserver::new(&bad, frame()).is_err());
        let e = serde_json::from_str::<PhotoParams>(r#"{"altitude": 90.0}"#).unwrap_err();
        assert!(e.to_string().contains("altitude"), "{e}");
        let p: PhotoParams = serde_json::from_str(r#"{"altitude_m": 90.0}"#).unwrap();
        assert_eq!(p, PhotoParams { altitude_m: 90.0, ..PhotoParams::default() });
    }

    #[test]
    fn grey_is_opencv_bt601() {
        let rgb = [255, 255, 255, 255, 0, 0, 0, 255, 0, 0, 0, 255, 10, 200, 30, 0, 0, 0, 7];
        // cv2.cvtColor(np.array([[[255,255,255],[255,0,0],[0,255,0],[0,0,255],[10,200,30],[0,0,0]]], np.uint8), cv2.COLOR_RGB2GRAY)
        assert_eq!(grey_of_rgb(&rgb), vec![255, 76, 150, 29, 124, 0]);
    }

    #[test]
    fn otsu_splits_two_levels_in_the_gap() {
        let mut rng = Rng::new(3);
        let grey: Vec<u8> =
            (0..10_000).map(|i| if i % 10 < 7 { 60.0 + rng.range(-4.0, 4.0) } else { 200.0 + rng.range(-4.0, 4.0) }).map(|v: f64| v.round() as u8).collect();
        let low_max = grey.iter().copied().filter(|&g| g < 128).max().unwrap();
        let high_min = grey.iter().copied().filter(|&g| g >= 128).min().unwrap();
        let t = otsu_threshold(&grey);
        assert!(t >= low_max && t < high_min, "threshold {t}, gap {low_max}..{high_min}");
        let fg = grey.iter().filter(|&&g| g > t).count();
        assert_eq!(fg, 3000);
        // skewed classes (5 % bright) still split in the gap, not inside the big class
        let grey: Vec<u8> = (0..10_000).map(|i| if i % 20 == 0 { 180 } else { 90 + (i % 7) as u8 }).collect();
        let t = otsu_threshold(&grey);
        assert!((96..180).contains(&t), "{t}");
        // three levels: the split is between the dark one and the two brighter ones
        let grey: Vec<u8> = (0..9000).map(|i| [20, 150, 170][i % 3]).collect();
        let t = otsu_threshold(&grey);
        assert!((20..150).contains(&t), "{t}");
    }

    #[test]
    fn otsu_on_a_uniform_image_has_no_foreground() {
        for v in [0_u8, 93, 255] {
            let grey = vec![v; 500];
            assert_eq!(otsu_threshold(&grey), v);
            let obs = observer();
            let g = GridGeom { rows: 20, cols: 25, ..obs.geom() };
            let (t, mask) = mask_of_grey(&grey, g);
            assert_eq!((t, mask.count()), (v, 0));
        }
        assert_eq!(otsu_threshold(&[]), 255);
    }

    #[test]
    fn grid_cells_are_the_ground_under_the_pixel_centres() {
        let obs = observer();
        let (g, k, pose) = (obs.geom(), *obs.intrinsics(), *obs.pose());
        for (i, j) in [(0, 0), (0, 479), (639, 0), (320, 240), (17, 401), (600, 3)] {
            // grid row i is photo row rows-1-i
            let (u, v) = (j as f64 + 0.5, (g.rows - 1 - i) as f64 + 0.5);
            let d = pose.ray(&k, u, v);
            let t = -pose.pos[2] / d[2];
            let sc = obs.frame().to_frame([pose.pos[0] + t * d[0], pose.pos[1] + t * d[1], 0.0]);
            assert!((sc[0] - g.row_station_m(i)).abs() < 1e-9 && (sc[1] - g.col_cross_m(j)).abs() < 1e-9, "({i}, {j}): {sc:?}");
            assert_eq!(g.cell_of(sc), Some((i, j)));
            let p = obs.pixel_ground_m(u, v);
            assert!((p[0] - sc[0]).abs() < 1e-9 && (p[1] - sc[1]).abs() < 1e-9);
        }
        // a map view: photo row 0 is downwind, column 0 is at -c
        assert!(g.row_station_m(g.rows - 1) > 110.0 && g.col_cross_m(0) < -45.0);
    }

    #[test]
    fn projection_centre_and_parallax() {
        let obs = observer();
        let h = obs.params().altitude_m;
        let centre = obs.params().centre_downwind_m;
        let p = obs.project_drone(on_ground(&obs, [centre, 0.0], 0.0)).unwrap();
        assert!((p[0] - centre).abs() < 1e-9 && p[1].abs() < 1e-9, "{p:?}");
        let (u, v, _) = obs.pose().project(obs.intrinsics(), on_ground(&obs, [centre, 0.0], 0.0)).unwrap();
        assert!((u - 240.0).abs() < 1e-9 && (v - 320.0).abs() < 1e-9);
        // a drone z up over the ground point (centre + ds, dc) is seen at (ds, dc)·H/(H − z)
        for (ds, dc, z) in [(30.0, -20.0, 4.0), (-40.0, 10.0, 6.0), (0.0, 25.0, 20.0)] {
            let p = obs.project_drone(on_ground(&obs, [centre + ds, dc], z)).unwrap();
            let f = h / (h - z);
            assert!((p[0] - (centre + ds * f)).abs() < 1e-9 && (p[1] - dc * f).abs() < 1e-9, "{p:?} vs {f}");
        }
        // the 4 m drone 50 m from the centre is 2.6 m outward
        let p = obs.project_drone(on_ground(&obs, [centre + 50.0, 0.0], 4.0)).unwrap();
        assert!((p[0] - centre - 50.0 - 50.0 * 4.0 / 76.0).abs() < 1e-9);
        // outside the footprint, above the camera or not finite: not in the photo
        assert_eq!(obs.project_drone(on_ground(&obs, [130.0, 0.0], 0.0)), None);
        assert_eq!(obs.project_drone(on_ground(&obs, [centre, 50.0], 0.0)), None);
        assert_eq!(obs.project_drone(on_ground(&obs, [centre, 0.0], 90.0)), None);
        assert_eq!(obs.project_drone([f64::NAN, 0.0, 0.0]), None);
        // at 46 m across, the edge: 45 m on the ground is in, seen 4 m up it is pushed out
        assert!(obs.project_drone(on_ground(&obs, [centre, 45.0], 0.0)).is_some());
        assert_eq!(obs.project_drone(on_ground(&obs, [centre, 45.0], 4.0)), None);
    }

    #[test]
    fn synthetic_photo_gives_known_distances_in_metres() {
        // a tilted band c = 3 + 0.2 s, |c − line| <= 4 across the rows, stations 5..100, drawn by rays
        let obs = observer();
        let line = |s: f64| 3.0 + 0.2 * s;
        let grey = ray_cast_grey(&obs, |s, c| (c - line(s)).abs() <= 4.0 && (5.0..=100.0).contains(&s), 205, 85);
        let (t, mask) = mask_of_grey(&grey, obs.geom());
        assert!((88..202).contains(&t), "threshold {t}");
        let shape = PlumeShape::from_mask(&mask, ObserverParams::default().mean_line_smoothing_m).expect("a plume");
        let cell = obs.geom().cell_m;
        let cos = 1.0 / (1.0_f64 + 0.04).sqrt();
        let measure = |s: f64, c: f64| shape.measure(obs.project_drone(on_ground(&obs, [s, c], 0.0)).expect("in the photo"));
        // on the line
        for s in [10.0, 55.0, 95.0] {
            let m = measure(s, line(s));
            assert!(m.inside && m.d_m_m.unwrap() <= cell && m.d_c_m == Some(0.0), "{s}: {m:?}");
            assert!((m.mean_line_cross_m.unwrap() - line(s)).abs() <= cell, "{s}: {m:?}");
        }
        // 12 m to the right of the line at station 60: d_m 12·cos, d_c (12 − 4)·cos
        let m = measure(60.0, line(60.0) + 12.0);
        assert!(!m.inside);
        assert!((m.d_m_m.unwrap() - 12.0 * cos).abs() <= cell, "{m:?}");
        assert!((m.d_c_m.unwrap() - 8.0 * cos).abs() <= cell, "{m:?}");
        // 10 m to the left at station 30
        let m = measure(30.0, line(30.0) - 10.0);
        assert!(!m.inside);
        assert!((m.d_m_m.unwrap() - 10.0 * cos).abs() <= cell, "{m:?}");
        assert!((m.d_c_m.unwrap() - 6.0 * cos).abs() <= cell, "{m:?}");
        // beyond the band's upwind end, on its line: distance to the end point
        let m = measure(-2.0, line(-2.0));
        assert!(!m.inside);
        assert!((m.d_m_m.unwrap() - 7.0 / cos).abs() <= 1.5 * cell, "{m:?}");
        // the contour's extreme cells are where the band's edges are
        let left = shape.contour_m.iter().filter(|q| (q[0] - 50.0).abs() < 0.5 * cell).map(|q| q[1]).fold(f64::INFINITY, f64::min);
        assert!((left - (line(50.0) - 4.0)).abs() <= cell, "{left}");
    }

    #[test]
    fn photo_and_column_methods_agree_on_a_hard_edge() {
        // a meandering, widening plume with a hard edge, stations 0..110
        let centre = |s: f64| 4.0 * (s / 25.0).sin();
        let half = |s: f64| 1.5 + 0.08 * s;
        let smoke = move |s: f64, c: f64| (0.0..=110.0).contains(&s) && (c - centre(s)).abs() <= half(s);
        let obs = observer();
        let (_, mask) = mask_of_grey(&ray_cast_grey(&obs, smoke, 190, 95), obs.geom());
        let p = ObserverParams::default();
        let photo = PlumeShape::from_mask(&mask, p.mean_line_smoothing_m).expect("a photo plume");
        let column = PlumeShape::from_mask(&Mask::from_fn(GridGeom::new(frame(), &p), smoke), p.mean_line_smoothing_m).expect("a column plume");
        let tol = 2.0 * p.cell_m;
        let points = [
            [3.0, centre(3.0)],
            [40.0, centre(40.0)],
            [40.0, centre(40.0) + half(40.0) - 1.0],
            [90.0, centre(90.0) - half(90.0) + 1.5],
            [20.0, centre(20.0) + half(20.0) + 3.0],
            [60.0, centre(60.0) - half(60.0) - 6.0],
            [75.0, 30.0],
            [-4.0, 0.5],
            [100.0, -35.0],
        ];
        for sc in points {
            let a = photo.measure(obs.project_drone(on_ground(&obs, sc, 0.0)).expect("in the photo"));
            let b = column.measure(sc);
            assert_eq!(a.inside, b.inside, "{sc:?}: photo {a:?} column {b:?}");
            assert!((a.d_m_m.unwrap() - b.d_m_m.unwrap()).abs() <= tol, "{sc:?}: photo {a:?} column {b:?}");
            assert!((a.d_c_m.unwrap() - b.d_c_m.unwrap()).abs() <= tol, "{sc:?}: photo {a:?} column {b:?}");
        }
        for s in [5.0, 30.0, 60.0, 100.0] {
            let (a, b) = (photo.mean_line_cross_at(s).unwrap(), column.mean_line_cross_at(s).unwrap());
            assert!((a - b).abs() <= p.cell_m && (a - centre(s)).abs() <= p.cell_m, "{s}: {a} vs {b}");
        }
        // the same area, in m²
        let (area_p, area_c) = (photo.area_cells as f64 * obs.geom().cell_m.powi(2), column.area_cells as f64 * p.cell_m.powi(2));
        assert!((area_p / area_c - 1.0).abs() < 0.03, "{area_p} vs {area_c}");
    }

    /// Width of the plume region in the grid row holding `station_m`, m.
    fn width_at(s: &PlumeShape, station_m: f64) -> f64 {
        let g = s.geom;
        let i = ((station_m - g.station0_m) / g.cell_m) as usize;
        (0..g.cols).filter(|&j| s.region[i * g.cols + j]).count() as f64 * g.cell_m
    }

    #[test]
    fn real_plume_photo_outline() {
        let wind = [0.0, 4.5, 0.0];
        let mut plume = Plume::new(&PlumeParams::default(), 7).unwrap();
        for _ in 0..600 {
            plume.step(0.1, wind);
        }
        let src = plume.source();
        let mut obs = PhotoObserver::new(&PhotoParams::default(), AxisFrame::from_wind(src, wind)).unwrap();
        let t0 = std::time::Instant::now();
        let photo = obs.photograph(&plume);
        let render_s = t0.elapsed().as_secs_f64();
        let p = ObserverParams::default();
        let shape = photo.shape(p.mean_line_smoothing_m).expect("a plume in the photo");
        // smoke is the bright class
        let g = photo.geom;
        let grey_at = |i: usize, j: usize| photo.grey[(g.rows - 1 - i) * g.cols + j] as f64;
        let (mut sin, mut nin, mut sout, mut nout) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..g.rows {
            for j in 0..g.cols {
                if shape.region[i * g.cols + j] {
                    (sin, nin) = (sin + grey_at(i, j), nin + 1.0);
                } else {
                    (sout, nout) = (sout + grey_at(i, j), nout + 1.0);
                }
            }
        }
        let (mean_in, mean_out) = (sin / nin, sout / nout);
        assert!(mean_in > mean_out + 40.0, "plume grey {mean_in}, ground {mean_out}");
        // the source region and the axis 40 m downwind are inside, a drone 30 m across is not
        let frame = obs.frame();
        let at = |s: f64, c: f64, z: f64| {
            let e = frame.to_enu([s, c]);
            shape.measure(obs.project_drone([e[0], e[1], z]).expect("in the photo"))
        };
        assert!([0.5, 1.0, 1.5, 2.0, 2.5, 3.0].into_iter().any(|s| at(s, 0.0, 0.0).inside), "source region outside the photo plume");
        assert!(at(40.0, 0.0, 4.0).inside, "axis 40 m downwind: {:?}", at(40.0, 0.0, 4.0));
        let off = at(40.0, 30.0, 4.0);
        assert!(!off.inside && off.d_c_m.unwrap() > 15.0, "{off:?}");
        // against the column observer at optical depths 1 and 0.4
        let image = TopDown::from_plume(&plume, wind, &p);
        let col1 = PlumeShape::from_mask(&image.threshold(DEFAULT_THRESHOLD_KGPM2), p.mean_line_smoothing_m).unwrap();
        let col04 = PlumeShape::from_mask(&image.threshold(1.0e-4), p.mean_line_smoothing_m).unwrap();
        let (wp, w1, w04) = (width_at(&shape, 40.0), width_at(&col1, 40.0), width_at(&col04, 40.0));
        // plume area over stations 0..110 m (the photo ends at 116 m, the column image at 150 m)
        let area = |s: &PlumeShape| {
            let g = s.geom;
            let rows = (0..g.rows).filter(|&i| (0.0..110.0).contains(&g.row_station_m(i)));
            rows.map(|i| (0..g.cols).filter(|&j| s.region[i * g.cols + j]).count()).sum::<usize>() as f64 * g.cell_m * g.cell_m
        };
        eprintln!(
            "photo: {:.1} ms, Otsu threshold {} (plume grey {mean_in:.0}, ground {mean_out:.0}); width at 40 m: photo {wp:.1} m, column tau=1 {w1:.1} m, tau=0.4 {w04:.1} m; area over 0-110 m photo {:.0} m², tau=1 {:.0} m², tau=0.4 {:.0} m²",
            render_s * 1e3,
            photo.threshold,
            area(&shape),
            area(&col1),
            area(&col04)
        );
        for st in [2.0, 20.0, 60.0, 100.0] {
            eprintln!("width at {st} m: photo {:.1} m, tau=1 {:.1} m, tau=0.4 {:.1} m", width_at(&shape, st), width_at(&col1, st), width_at(&col04, st));
        }
        // where the Otsu outline lies: the optical depth along the rays of its contour pixels
        let k_ext = Look::default().extinction_m2pkg;
        let column = Renderer::new(*obs.intrinsics()).column_image(&plume, obs.pose(), obs.intrinsics()).to_vec();
        let mut tau: Vec<f64> = shape
            .contour_m
            .iter()
            .filter(|q| (5.0..110.0).contains(&q[0]))
            .filter_map(|q| g.cell_of(*q))
            .map(|(i, j)| k_ext * column[(g.rows - 1 - i) * g.cols + j] as f64)
            .collect();
        tau.sort_by(f64::total_cmp);
        let quartile = |q: usize| tau[q * (tau.len() - 1) / 4];
        eprintln!("optical depth on the photo's contour: quartiles {:.2} {:.2} {:.2}", quartile(1), quartile(2), quartile(3));
        assert!(quartile(2) > 0.05 && quartile(2) < 1.0, "median contour optical depth {}", quartile(2));
        assert!(wp > 0.5 * w1 && wp < 2.5 * w04, "photo width {wp} vs column {w1} / {w04}");
        // the mean lines agree where the plume is in view
        for s in [20.0, 40.0, 80.0] {
            let (a, b) = (shape.mean_line_cross_at(s).unwrap(), col1.mean_line_cross_at(s).unwrap());
            assert!((a - b).abs() < 1.5, "mean line at {s}: photo {a}, column {b}");
        }
        // deterministic
        assert_eq!(obs.photograph(&plume).rgb, photo.rgb);
    }

    #[test]
    fn real_plume_is_not_mirrored() {
        // the frame's origin 10 m west of the source: the plume runs along c = +10 in the photo
        let wind = [0.0, 4.5, 0.0];
        let mut plume =
            Plume::new(&PlumeParams { meander: crate::plume::Turbulence { sigma_mps: vec![0.0; 3], tau_s: 10.0 }, ..PlumeParams::default() }, 7).unwrap();
        for _ in 0..400 {
            plume.step(0.1, wind);
        }
        let src = plume.source();
        let frame = AxisFrame { origin_m: [src[0] - 10.0, src[1]], downwind: [0.0, 1.0] };
        let mut obs = PhotoObserver::new(&PhotoParams::default(), frame).unwrap();
        let shape = obs.photograph(&plume).shape(4.0).expect("a plume");
        for s in [10.0, 40.0, 70.0] {
            let c = shape.mean_line_cross_at(s).unwrap();
            assert!((c - 10.0).abs() < 2.0, "mean line at {s}: {c}");
        }
        assert!(shape.contains([40.0, 10.0]) && !shape.contains([40.0, -10.0]));
    }
}
