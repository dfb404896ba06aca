//! The paper's top-down observer (its §"evaluation", Figure 6, Table 1): an image of the plume seen
//! from above, aligned with the mean wind, the plume's outline in it, the plume's mean line, and the
//! tracking drone's distances to both. `metrics` accumulates these over a run into Table 1's five
//! numbers.
//!
//! # The observer image
//!
//! The paper flies a second drone at a fixed altitude above the plume with its camera pointing down,
//! thresholds that image and maps the tracking drone's GPS position into it. Here the image is
//! computed from the puffs directly, in a frame aligned with the plume's mean axis:
//!
//! - origin: the source's horizontal position; **station** `s` (m) along the unit vector of the mean
//!   wind's horizontal part (downwind), **crosswind** `c` (m) along that vector turned 90° clockwise
//!   (to the right of an observer facing downwind). For the paper's wind (+y) `s = y − y_src` and
//!   `c = x − x_src`, so "per image row the mean x" is literally the paper's mean x.
//! - a grid of square cells of `cell_m`; **rows** are stations (stacked along the downwind axis,
//!   `downwind_min_m..downwind_max_m`), **columns** are crosswind positions (`±crosswind_half_m`).
//! - each cell holds the vertical column density `N = ∫ c dz` over `z ≥ 0` (kg/m²) at the cell's
//!   centre. For a Gaussian puff of mass `m` and variance `σ²` with its ground image (plume.rs
//!   reflects at z = 0 and adds the image, so the mass above ground is `m`), the vertical integral of
//!   puff plus image over `z ≥ 0` equals the full-line integral of the puff:
//!   `N = m/(2πσ²)·exp(−r_h²/(2σ²))`, `r_h` the horizontal distance to the puff centre
//!   (the same value `Plume::column_density` gives along a vertical ray from the ground; tested).
//!   Each puff is splatted over its `±SPLAT_SIGMAS·σ` footprint as the outer product of two 1-D
//!   Gaussians, so the cost is the footprint's cells per puff, not cells × puffs.
//!
//! # Plume, contour, mean line (what `PlumeShape` holds)
//!
//! - **smoke**: cells with `N ≥ threshold_kgpm2`.
//! - **plume**: the largest 8-connected region of smoke cells (by cell count; ties go to the one
//!   found first in row-major order), with its holes filled: the paper takes OpenCV's largest
//!   *external* contour, and a point inside that contour is inside the plume even where the smoke
//!   inside it thins below the threshold. (Holes = non-plume cells not 4-connected to the grid's
//!   border through non-plume cells, the dual connectivity of the 8-connected foreground.)
//! - **contour**: the plume's boundary cells — plume cells with a 4-neighbour outside the plume or on
//!   the grid's edge — taken at their centres, as `cv2.findContours` returns pixel centres.
//! - **mean line**: for every row that holds plume cells, the mean crosswind position of that row's
//!   plume cells (the paper's "per image row the mean x of the smoke pixels"). Rows without plume
//!   cells carry no observation: the line spans the first to the last row with plume cells and is not
//!   extrapolated (for one connected region every row in that span has cells; the smoother still
//!   weights empty rows 0 should a gap occur). The row means are smoothed with a Whittaker–Henderson
//!   smoother of second differences — the discrete cubic smoothing spline (Whittaker 1923, Eilers
//!   2003 "A perfect smoother"): minimise `Σ w_i (y_i − z_i)² + λ Σ (Δ² z_i)²`, `w_i` = 1 for rows
//!   with cells and 0 without. It reproduces straight lines exactly (they are not penalised), damps
//!   the half-cell quantisation noise of the row means, and fills gaps with a discrete cubic.
//!   `λ = (mean_line_smoothing_m / (2π·cell_m))⁴` puts the filter's half-power wavelength at
//!   `mean_line_smoothing_m`; 0 turns smoothing off (a polyline through the row means). The line is
//!   kept as a polyline with one vertex per row (vertices `cell_m` apart along the axis, so it is
//!   the spline sampled finer than the image resolves).
//!
//! # Per-sample distances (what `Measure` holds)
//!
//! With the drone's horizontal position `p` in the frame (its altitude plays no part: the observer
//! looks straight down):
//! - **inside**: the cell containing `p` belongs to the plume (holes filled). Outside the grid is
//!   outside the plume.
//! - **d_m**: the minimum Euclidean distance from `p` to the mean-line polyline — the distance to the
//!   curve, not the crosswind offset in `p`'s row, so a drone beyond either end of the line measures
//!   to the end point.
//! - **d_c**: 0 inside; outside, the minimum distance from `p` to the contour's cell centres.
//! - both are `None` when the image holds no smoke at all.
//! - **mean_line_cross_m**: the mean line's crosswind position at `p`'s station (linear between
//!   vertices), `None` beyond the line's ends.
//!
//! Distances are exact to within one cell: the contour and the row means are quantised to cell
//! centres.
//!
//! # Default threshold
//!
//! `DEFAULT_THRESHOLD_KGPM2` = 2.5e-4 kg/m²: optical depth τ = 1 with the mass extinction
//! coefficient of white obscurant smoke (`SMOKE_MASS_EXTINCTION_M2PKG`, 4 m²/g) — the ground seen
//! through it keeps 37 % of its brightness. It is the definition of smoke the perception labels use
//! from outside the plume, so the drone is scored against the smoke it is trained to see. The
//! authors kept the bright smoke of a top-down photo (grey > 210 in their Unreal renders); a fixed
//! grey level depends on their exposure and does not transfer to another renderer. With the default
//! plume (0.05 kg/s at 4.5 m/s: a line density of 11 g/m) centre-line column densities stay 10–100
//! times above it over the observer's 150 m, so the outline does not hang on how the threshold is
//! rounded; its width does: `compare_thresholds_kgpm2` scores every run at τ = 0.4, 1 and 2 beside
//! the default so a reader sees how much the metrics depend on the definition (`MetricsRun`).

use crate::plume::Plume;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Mass extinction coefficient of white obscurant smoke in the visible, m²/kg (fog oil and
/// hexachloroethane smokes measure 3–5 m²/g). Converts column density to optical depth for the
/// threshold's justification and for the plot's Beer–Lambert shading.
pub const SMOKE_MASS_EXTINCTION_M2PKG: f64 = 4000.0;

/// Default smoke threshold, kg/m²: optical depth 1 at `SMOKE_MASS_EXTINCTION_M2PKG` (see the
/// module docs for why).
pub const DEFAULT_THRESHOLD_KGPM2: f64 = 2.5e-4;

/// Thresholds every run is also scored at, kg/m²: optical depths 0.4 (the observer before τ = 1
/// became the default), 1 and 2.
pub const COMPARE_THRESHOLDS_KGPM2: [f64; 3] = [1.0e-4, 2.5e-4, 5.0e-4];

/// Half-width of a puff's splat footprint, in standard deviations. Near the source the summed
/// plume peaks ≈ 100× above the threshold, so the threshold is met ≈ 3σ from a puff's centre: the
/// footprint must reach past that. At 4σ the neglected tail is e⁻⁸ ≈ 3·10⁻⁴ of the peak, well under
/// the threshold everywhere.
pub const SPLAT_SIGMAS: f64 = 4.0;

/// Largest grid the parameters may ask for, cells: a 2000 × 2000 image (32 MB of f64) is far more than
/// the metrics need and stops a mistyped cell size from allocating gigabytes.
pub const MAX_GRID_CELLS: usize = 4_000_000;

/// Below this horizontal mean-wind speed (m/s) there is no downwind direction; the frame falls back
/// to the paper's streamwise axis, +y.
pub const MIN_WIND_FOR_AXIS_MPS: f64 = 1e-6;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObserverParams {
    /// Cell (pixel) size of the observer image, m. 0.5 m resolves the 3–4 m-wide plume at the source
    /// and keeps the image at 320 × 200 cells for the default extent.
    pub cell_m: f64,
    /// Nearest station of the image, m along the downwind axis from the source (negative: upwind),
    /// so a drone that overshoots the source stays in view.
    pub downwind_min_m: f64,
    /// Farthest station, m. The paper's runs start tens of metres downwind; 150 m holds the whole
    /// run with margin.
    pub downwind_max_m: f64,
    /// Half-width of the image across the axis, m. ±50 m holds the meandering plume (its centre
    /// strays up to ≈ 15 m in UH) and a drone that loses it.
    pub crosswind_half_m: f64,
    /// Column density that counts as smoke, kg/m² (module docs: "Default threshold").
    pub threshold_kgpm2: f64,
    /// Observer samples per second. 5 Hz gives hundreds of samples in a run of a minute, far
    /// faster than the plume changes (meander time scale 10 s).
    pub rate_hz: f64,
    /// Half-power wavelength of the mean-line smoother, m (0: no smoothing).
    pub mean_line_smoothing_m: f64,
    /// Further thresholds each run is scored at beside `threshold_kgpm2`, kg/m² (report.json's
    /// `observer_comparison`); empty: none.
    pub compare_thresholds_kgpm2: Vec<f64>,
    /// The authors' method, scored beside the column observers (`photo`).
    pub photo: crate::photo::PhotoParams,
}

impl ObserverParams {
    /// The observer's threshold as an optical depth.
    pub fn optical_depth(&self) -> f64 {
        self.threshold_kgpm2 * SMOKE_MASS_EXTINCTION_M2PKG
    }
}

impl Default for ObserverParams {
    fn default() -> Self {
        ObserverParams {
            cell_m: 0.5,
            downwind_min_m: -10.0,
            downwind_max_m: 150.0,
            crosswind_half_m: 50.0,
            threshold_kgpm2: DEFAULT_THRESHOLD_KGPM2,
            rate_hz: 5.0,
            mean_line_smoothing_m: 4.0,
            compare_thresholds_kgpm2: COMPARE_THRESHOLDS_KGPM2.to_vec(),
            photo: crate::photo::PhotoParams::default(),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ObserverError {
    #[error("observer.{name} must be {expect}, got {value}")]
    Invalid { name: &'static str, expect: &'static str, value: f64 },
    #[error("{0}")]
    Photo(String),
    #[error(transparent)]
    Render(#[from] crate::render::RenderError),
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: PNG encoding failed: {source}")]
    Png {
        path: String,
        #[source]
        source: png::EncodingError,
    },
}

fn check(name: &'static str, expect: &'static str, ok: bool, value: f64) -> Result<(), ObserverError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(ObserverError::Invalid { name, expect, value })
    }
}

impl ObserverParams {
    pub fn validate(&self) -> Result<(), ObserverError> {
        check("cell_m", "in (0, 10]", self.cell_m > 0.0 && self.cell_m <= 10.0, self.cell_m)?;
        check("downwind_min_m", "finite", true, self.downwind_min_m)?;
        check("downwind_max_m", "greater than downwind_min_m", self.downwind_max_m > self.downwind_min_m, self.downwind_max_m)?;
        check("crosswind_half_m", "> 0", self.crosswind_half_m > 0.0, self.crosswind_half_m)?;
        let cells = ((self.downwind_max_m - self.downwind_min_m) / self.cell_m).ceil() * (2.0 * self.crosswind_half_m / self.cell_m).ceil();
        check("cell_m", "large enough for at most 4e6 cells over the extent", cells <= MAX_GRID_CELLS as f64, self.cell_m)?;
        check("threshold_kgpm2", "> 0", self.threshold_kgpm2 > 0.0, self.threshold_kgpm2)?;
        check("rate_hz", "in (0, 100]", self.rate_hz > 0.0 && self.rate_hz <= 100.0, self.rate_hz)?;
        check("mean_line_smoothing_m", ">= 0", self.mean_line_smoothing_m >= 0.0, self.mean_line_smoothing_m)?;
        for &t in &self.compare_thresholds_kgpm2 {
            check("compare_thresholds_kgpm2", "> 0 each", t > 0.0, t)?;
        }
        self.photo.validate().map_err(ObserverError::Photo)?;
        Ok(())
    }
}

/// The observer's horizontal frame: origin at the source, `s` downwind, `c` to the right of downwind.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisFrame {
    /// Origin, ENU metres (x, y).
    pub origin_m: [f64; 2],
    /// Unit vector of the downwind axis, ENU (x, y).
    pub downwind: [f64; 2],
}

impl AxisFrame {
    /// The frame for a plume from `source_enu` under the mean wind `mean_wind_mps` (its vertical part
    /// is ignored; below `MIN_WIND_FOR_AXIS_MPS` horizontally the axis is +y).
    pub fn from_wind(source_enu: [f64; 3], mean_wind_mps: [f64; 3]) -> AxisFrame {
        let speed = mean_wind_mps[0].hypot(mean_wind_mps[1]);
        let downwind = if speed > MIN_WIND_FOR_AXIS_MPS && speed.is_finite() { [mean_wind_mps[0] / speed, mean_wind_mps[1] / speed] } else { [0.0, 1.0] };
        AxisFrame { origin_m: [source_enu[0], source_enu[1]], downwind }
    }

    /// Unit vector of the crosswind axis (downwind turned 90° clockwise), ENU (x, y).
    pub fn crosswind(&self) -> [f64; 2] {
        [self.downwind[1], -self.downwind[0]]
    }

    /// `[station_m, cross_m]` of an ENU point (its z is ignored).
    pub fn to_frame(&self, enu: [f64; 3]) -> [f64; 2] {
        let d = [enu[0] - self.origin_m[0], enu[1] - self.origin_m[1]];
        let x = self.crosswind();
        [d[0] * self.downwind[0] + d[1] * self.downwind[1], d[0] * x[0] + d[1] * x[1]]
    }

    /// ENU `[x, y]` of a frame point.
    pub fn to_enu(&self, sc: [f64; 2]) -> [f64; 2] {
        let x = self.crosswind();
        [self.origin_m[0] + sc[0] * self.downwind[0] + sc[1] * x[0], self.origin_m[1] + sc[0] * self.downwind[1] + sc[1] * x[1]]
    }
}

/// Where the grid lies in the frame. Row `i` covers stations `station0_m + [i, i+1)·cell_m`, column
/// `j` crosswind positions `cross0_m + [j, j+1)·cell_m`; cells are stored row-major.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridGeom {
    pub frame: AxisFrame,
    pub cell_m: f64,
    pub station0_m: f64,
    pub cross0_m: f64,
    pub rows: usize,
    pub cols: usize,
}

impl GridGeom {
    /// The grid `p` describes (call `p.validate()` first; an invalid extent gives an empty grid).
    pub fn new(frame: AxisFrame, p: &ObserverParams) -> GridGeom {
        let rows = ((p.downwind_max_m - p.downwind_min_m) / p.cell_m).ceil();
        let cols = (2.0 * p.crosswind_half_m / p.cell_m).ceil();
        let ok = |n: f64| if n.is_finite() && n > 0.0 && n <= MAX_GRID_CELLS as f64 { n as usize } else { 0 };
        GridGeom { frame, cell_m: p.cell_m, station0_m: p.downwind_min_m, cross0_m: -p.crosswind_half_m, rows: ok(rows), cols: ok(cols) }
    }
    pub fn len(&self) -> usize {
        self.rows * self.cols
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Station of row `i`'s centre, m.
    pub fn row_station_m(&self, i: usize) -> f64 {
        self.station0_m + (i as f64 + 0.5) * self.cell_m
    }
    /// Crosswind position of column `j`'s centre, m.
    pub fn col_cross_m(&self, j: usize) -> f64 {
        self.cross0_m + (j as f64 + 0.5) * self.cell_m
    }
    /// `(row, col)` of the cell holding the frame point `sc`, if it is on the grid.
    pub fn cell_of(&self, sc: [f64; 2]) -> Option<(usize, usize)> {
        let i = ((sc[0] - self.station0_m) / self.cell_m).floor();
        let j = ((sc[1] - self.cross0_m) / self.cell_m).floor();
        if i >= 0.0 && j >= 0.0 && (i as usize) < self.rows && (j as usize) < self.cols {
            Some((i as usize, j as usize))
        } else {
            None
        }
    }
}

/// The observer image: vertical column density per cell, kg/m².
#[derive(Debug, Clone, PartialEq)]
pub struct TopDown {
    pub geom: GridGeom,
    /// Row-major, `geom.rows × geom.cols`.
    pub column_kgpm2: Vec<f64>,
}

impl TopDown {
    /// An empty (smoke-free) image.
    pub fn new(geom: GridGeom) -> TopDown {
        TopDown { geom, column_kgpm2: vec![0.0; geom.len()] }
    }

    /// The image of `plume` in the frame of its source and `mean_wind_mps`.
    pub fn from_plume(plume: &Plume, mean_wind_mps: [f64; 3], p: &ObserverParams) -> TopDown {
        let geom = GridGeom::new(AxisFrame::from_wind(plume.source(), mean_wind_mps), p);
        let mut image = TopDown::new(geom);
        for puff in plume.puffs() {
            image.add_puff(puff.pos, puff.sigma2, puff.mass_kg);
        }
        image
    }

    /// Add one Gaussian puff (centre ENU m, variance m², mass kg; ground image included, so the
    /// column holds its whole mass) over its `±SPLAT_SIGMAS·σ` footprint.
    pub fn add_puff(&mut self, pos_enu: [f64; 3], sigma2_m2: f64, mass_kg: f64) {
        let g = self.geom;
        if !(sigma2_m2 > 0.0 && mass_kg.is_finite() && pos_enu.iter().all(|v| v.is_finite())) || g.is_empty() {
            return;
        }
        let sc = g.frame.to_frame(pos_enu);
        let sigma = sigma2_m2.sqrt();
        let reach = SPLAT_SIGMAS * sigma;
        let range = |centre: f64, origin: f64, n: usize| -> Option<(usize, usize)> {
            let lo = ((centre - reach - origin) / g.cell_m).floor().max(0.0);
            let hi = ((centre + reach - origin) / g.cell_m).ceil().min(n as f64);
            if lo < hi {
                Some((lo as usize, hi as usize))
            } else {
                None
            }
        };
        let (Some((i0, i1)), Some((j0, j1))) = (range(sc[0], g.station0_m, g.rows), range(sc[1], g.cross0_m, g.cols)) else {
            return;
        };
        let inv = -0.5 / sigma2_m2;
        let peak = mass_kg / (std::f64::consts::TAU * sigma2_m2);
        let col_w: Vec<f64> = (j0..j1)
            .map(|j| {
                let d = g.col_cross_m(j) - sc[1];
                (d * d * inv).exp()
            })
            .collect();
        for i in i0..i1 {
            let d = g.row_station_m(i) - sc[0];
            let row_w = peak * (d * d * inv).exp();
            let row = &mut self.column_kgpm2[i * g.cols + j0..i * g.cols + j1];
            for (cell, w) in row.iter_mut().zip(&col_w) {
                *cell += row_w * w;
            }
        }
    }

    /// Column density at the cell holding the frame point `sc`, kg/m² (0 off the grid).
    pub fn at(&self, sc: [f64; 2]) -> f64 {
        self.geom.cell_of(sc).map_or(0.0, |(i, j)| self.column_kgpm2[i * self.geom.cols + j])
    }

    /// Cells at or above `threshold_kgpm2`.
    pub fn threshold(&self, threshold_kgpm2: f64) -> Mask {
        Mask { geom: self.geom, cells: self.column_kgpm2.iter().map(|&v| v >= threshold_kgpm2).collect() }
    }
}

/// A thresholded observer image (true = smoke).
#[derive(Debug, Clone, PartialEq)]
pub struct Mask {
    pub geom: GridGeom,
    /// Row-major, `geom.rows × geom.cols`.
    pub cells: Vec<bool>,
}

impl Mask {
    /// A mask whose cell is smoke where `smoke(station_m, cross_m)` of its centre is true (synthetic
    /// images for tests and tools).
    pub fn from_fn(geom: GridGeom, smoke: impl Fn(f64, f64) -> bool) -> Mask {
        let mut cells = Vec::with_capacity(geom.len());
        for i in 0..geom.rows {
            for j in 0..geom.cols {
                cells.push(smoke(geom.row_station_m(i), geom.col_cross_m(j)));
            }
        }
        Mask { geom, cells }
    }
    pub fn count(&self) -> usize {
        self.cells.iter().filter(|&&c| c).count()
    }
}

/// What one sample measures (module docs: "Per-sample distances").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measure {
    /// The drone's `[station_m, cross_m]`.
    pub sc_m: [f64; 2],
    pub inside: bool,
    /// Distance to the mean line, m.
    pub d_m_m: Option<f64>,
    /// Distance to the contour, m (0 inside).
    pub d_c_m: Option<f64>,
    /// The mean line's crosswind position at the drone's station, m.
    pub mean_line_cross_m: Option<f64>,
}

/// The plume in one observer image: its region, contour and mean line (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct PlumeShape {
    pub geom: GridGeom,
    /// Row-major membership of the plume (largest 8-connected smoke region, holes filled).
    pub region: Vec<bool>,
    /// Cells in the plume.
    pub area_cells: usize,
    /// Contour: centres of the boundary cells, `[station_m, cross_m]`, in row-major order.
    pub contour_m: Vec<[f64; 2]>,
    /// Raw row means, `[station_m, mean cross_m]`, for rows holding plume cells.
    pub row_means_m: Vec<[f64; 2]>,
    /// Smoothed mean line, one vertex per row from the first to the last row with plume cells,
    /// `[station_m, cross_m]`, stations increasing.
    pub mean_line_m: Vec<[f64; 2]>,
}

impl PlumeShape {
    /// The plume in `mask`, `None` when the mask holds no smoke.
    pub fn from_mask(mask: &Mask, mean_line_smoothing_m: f64) -> Option<PlumeShape> {
        let g = mask.geom;
        let (rows, cols) = (g.rows, g.cols);
        if g.is_empty() || mask.cells.len() != g.len() {
            return None;
        }
        let region = fill_holes(&largest_region(&mask.cells, rows, cols)?, rows, cols);
        let at = |i: isize, j: isize| i >= 0 && j >= 0 && (i as usize) < rows && (j as usize) < cols && region[i as usize * cols + j as usize];
        let mut contour_m = Vec::new();
        let mut area_cells = 0;
        let mut row_sum = vec![(0.0_f64, 0_usize); rows];
        for i in 0..rows {
            for j in 0..cols {
                if !region[i * cols + j] {
                    continue;
                }
                area_cells += 1;
                row_sum[i].0 += g.col_cross_m(j);
                row_sum[i].1 += 1;
                let (ii, jj) = (i as isize, j as isize);
                if !(at(ii - 1, jj) && at(ii + 1, jj) && at(ii, jj - 1) && at(ii, jj + 1)) {
                    contour_m.push([g.row_station_m(i), g.col_cross_m(j)]);
                }
            }
        }
        let first = row_sum.iter().position(|r| r.1 > 0)?;
        let last = row_sum.iter().rposition(|r| r.1 > 0)?;
        let row_means_m: Vec<[f64; 2]> =
            (first..=last).filter(|&i| row_sum[i].1 > 0).map(|i| [g.row_station_m(i), row_sum[i].0 / row_sum[i].1 as f64]).collect();
        let y: Vec<f64> = (first..=last).map(|i| if row_sum[i].1 > 0 { row_sum[i].0 / row_sum[i].1 as f64 } else { 0.0 }).collect();
        let w: Vec<f64> = (first..=last).map(|i| if row_sum[i].1 > 0 { 1.0 } else { 0.0 }).collect();
        let lambda = (mean_line_smoothing_m / (std::f64::consts::TAU * g.cell_m)).powi(4);
        let z = whittaker(&y, &w, lambda);
        let mean_line_m = (first..=last).zip(z).map(|(i, c)| [g.row_station_m(i), c]).collect();
        Some(PlumeShape { geom: g, region, area_cells, contour_m, row_means_m, mean_line_m })
    }

    /// The plume of `image` at `p.threshold_kgpm2`, smoothed per `p`.
    pub fn from_image(image: &TopDown, p: &ObserverParams) -> Option<PlumeShape> {
        PlumeShape::from_mask(&image.threshold(p.threshold_kgpm2), p.mean_line_smoothing_m)
    }

    /// Whether the frame point `sc` lies in the plume.
    pub fn contains(&self, sc: [f64; 2]) -> bool {
        self.geom.cell_of(sc).is_some_and(|(i, j)| self.region[i * self.geom.cols + j])
    }

    /// Minimum distance from `sc` to the mean-line polyline, m.
    pub fn distance_to_mean_line_m(&self, sc: [f64; 2]) -> f64 {
        polyline_distance(&self.mean_line_m, sc)
    }

    /// Minimum distance from `sc` to the contour's cell centres, m.
    pub fn distance_to_contour_m(&self, sc: [f64; 2]) -> f64 {
        self.contour_m.iter().map(|q| (q[0] - sc[0]).hypot(q[1] - sc[1])).fold(f64::INFINITY, f64::min)
    }

    /// The mean line's crosswind position at `station_m`, `None` beyond its ends.
    pub fn mean_line_cross_at(&self, station_m: f64) -> Option<f64> {
        let line = &self.mean_line_m;
        let (first, last) = (line.first()?, line.last()?);
        if !(station_m >= first[0] && station_m <= last[0]) {
            return None;
        }
        if line.len() == 1 {
            return Some(first[1]);
        }
        let k = line.partition_point(|v| v[0] <= station_m).clamp(1, line.len() - 1);
        let (a, b) = (line[k - 1], line[k]);
        let f = if b[0] > a[0] { (station_m - a[0]) / (b[0] - a[0]) } else { 0.0 };
        Some(a[1] + f * (b[1] - a[1]))
    }

    /// The per-sample distances of a drone at the frame point `sc`.
    pub fn measure(&self, sc: [f64; 2]) -> Measure {
        let inside = self.contains(sc);
        Measure {
            sc_m: sc,
            inside,
            d_m_m: Some(self.distance_to_mean_line_m(sc)),
            d_c_m: Some(if inside { 0.0 } else { self.distance_to_contour_m(sc) }),
            mean_line_cross_m: self.mean_line_cross_at(sc[0]),
        }
    }
}

/// What a drone at the frame point `sc` measures against `shape` (no plume: outside, no distances).
pub fn measure(shape: Option<&PlumeShape>, sc: [f64; 2]) -> Measure {
    match shape {
        Some(s) => s.measure(sc),
        None => Measure { sc_m: sc, inside: false, d_m_m: None, d_c_m: None, mean_line_cross_m: None },
    }
}

/// Minimum distance from `p` to the polyline through `line` (a point for one vertex; infinite for none).
pub fn polyline_distance(line: &[[f64; 2]], p: [f64; 2]) -> f64 {
    match line {
        [] => f64::INFINITY,
        [a] => (p[0] - a[0]).hypot(p[1] - a[1]),
        _ => line.windows(2).map(|w| segment_distance(w[0], w[1], p)).fold(f64::INFINITY, f64::min),
    }
}

fn segment_distance(a: [f64; 2], b: [f64; 2], p: [f64; 2]) -> f64 {
    let ab = [b[0] - a[0], b[1] - a[1]];
    let ap = [p[0] - a[0], p[1] - a[1]];
    let len2 = ab[0] * ab[0] + ab[1] * ab[1];
    let t = if len2 > 0.0 { ((ap[0] * ab[0] + ap[1] * ab[1]) / len2).clamp(0.0, 1.0) } else { 0.0 };
    (ap[0] - t * ab[0]).hypot(ap[1] - t * ab[1])
}

/// Membership of the largest 8-connected region of `cells` (ties: the first in row-major order);
/// `None` when there is no true cell.
fn largest_region(cells: &[bool], rows: usize, cols: usize) -> Option<Vec<bool>> {
    let mut label = vec![0_u32; cells.len()];
    let mut stack = Vec::new();
    let (mut best, mut best_size, mut next) = (0_u32, 0_usize, 0_u32);
    for start in 0..cells.len() {
        if !cells[start] || label[start] != 0 {
            continue;
        }
        next += 1;
        label[start] = next;
        stack.push(start);
        let mut size = 0;
        while let Some(k) = stack.pop() {
            size += 1;
            let (i, j) = (k / cols, k % cols);
            for di in [-1_isize, 0, 1] {
                for dj in [-1_isize, 0, 1] {
                    let (ni, nj) = (i as isize + di, j as isize + dj);
                    if ni < 0 || nj < 0 || ni as usize >= rows || nj as usize >= cols {
                        continue;
                    }
                    let n = ni as usize * cols + nj as usize;
                    if cells[n] && label[n] == 0 {
                        label[n] = next;
                        stack.push(n);
                    }
                }
            }
        }
        if size > best_size {
            best = next;
            best_size = size;
        }
    }
    (best_size > 0).then(|| label.iter().map(|&l| l == best).collect())
}

/// `region` with its holes filled: every cell not 4-connected to the border through non-region cells
/// joins the region.
fn fill_holes(region: &[bool], rows: usize, cols: usize) -> Vec<bool> {
    let mut outside = vec![false; region.len()];
    let mut stack = Vec::new();
    for i in 0..rows {
        for j in 0..cols {
            let k = i * cols + j;
            if (i == 0 || j == 0 || i + 1 == rows || j + 1 == cols) && !region[k] {
                outside[k] = true;
                stack.push(k);
            }
        }
    }
    while let Some(k) = stack.pop() {
        let (i, j) = (k / cols, k % cols);
        let mut visit = |n: usize| {
            if !region[n] && !outside[n] {
                outside[n] = true;
                stack.push(n);
            }
        };
        if i > 0 {
            visit(k - cols);
        }
        if i + 1 < rows {
            visit(k + cols);
        }
        if j > 0 {
            visit(k - 1);
        }
        if j + 1 < cols {
            visit(k + 1);
        }
    }
    outside.iter().map(|&o| !o).collect()
}

/// Whittaker–Henderson smoother with second differences: minimises
/// `Σ w_i (y_i − z_i)² + λ Σ (z_i − 2 z_{i+1} + z_{i+2})²` by a banded Cholesky solve.
/// With `λ = 0` (or fewer than 3 points) weighted points are kept and zero-weight points are
/// interpolated linearly. The first and last weights should be positive (the caller's range).
pub fn whittaker(y: &[f64], w: &[f64], lambda: f64) -> Vec<f64> {
    let n = y.len().min(w.len());
    if n < 3 || lambda <= 0.0 || !lambda.is_finite() {
        return interpolate_gaps(&y[..n], &w[..n]);
    }
    let mut d0: Vec<f64> = w[..n].to_vec();
    let mut d1 = vec![0.0; n - 1];
    let mut d2 = vec![0.0; n - 2];
    for k in 0..n - 2 {
        d0[k] += lambda;
        d0[k + 1] += 4.0 * lambda;
        d0[k + 2] += lambda;
        d1[k] -= 2.0 * lambda;
        d1[k + 1] -= 2.0 * lambda;
        d2[k] += lambda;
    }
    // L with diagonal l0, first sub-diagonal l1[i] = L[i][i-1], second l2[i] = L[i][i-2].
    let (mut l0, mut l1, mut l2) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    for i in 0..n {
        if i >= 2 {
            l2[i] = d2[i - 2] / l0[i - 2];
        }
        if i >= 1 {
            l1[i] = (d1[i - 1] - if i >= 2 { l2[i] * l1[i - 1] } else { 0.0 }) / l0[i - 1];
        }
        let p = d0[i] - l1[i] * l1[i] - l2[i] * l2[i];
        if p <= 0.0 || p.is_nan() {
            return interpolate_gaps(&y[..n], &w[..n]);
        }
        l0[i] = p.sqrt();
    }
    let mut z = vec![0.0; n];
    for i in 0..n {
        let mut r = w[i] * y[i];
        if i >= 1 {
            r -= l1[i] * z[i - 1];
        }
        if i >= 2 {
            r -= l2[i] * z[i - 2];
        }
        z[i] = r / l0[i];
    }
    let mut x = vec![0.0; n];
    for i in (0..n).rev() {
        let mut r = z[i];
        if i + 1 < n {
            r -= l1[i + 1] * x[i + 1];
        }
        if i + 2 < n {
            r -= l2[i + 2] * x[i + 2];
        }
        x[i] = r / l0[i];
    }
    x
}

/// Weighted points kept, zero-weight points linear between their weighted neighbours (held flat
/// beyond the first/last weighted point; all zeros when no point has weight).
fn interpolate_gaps(y: &[f64], w: &[f64]) -> Vec<f64> {
    let known: Vec<usize> = (0..y.len()).filter(|&i| w[i] > 0.0).collect();
    let (Some(&first), Some(&last)) = (known.first(), known.last()) else {
        return vec![0.0; y.len()];
    };
    let mut out = y.to_vec();
    for i in 0..y.len() {
        if w[i] > 0.0 {
            continue;
        }
        out[i] = if i < first {
            y[first]
        } else if i > last {
            y[last]
        } else {
            let k = known.partition_point(|&q| q < i);
            let (a, b) = (known[k - 1], known[k]);
            y[a] + (y[b] - y[a]) * (i - a) as f64 / (b - a) as f64
        };
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Top-down plot

/// Image pixels per observer cell in the plot: 0.5 m cells → 6 px/m, a 600 × 960 image by default.
pub const PLOT_PX_PER_CELL: usize = 3;

/// Plot colours (RGB): dark ground so white smoke, the green mean line (the paper's Figure 6b colour)
/// and the red drone track all read.
const GROUND_RGB: [f64; 3] = [52.0, 58.0, 66.0];
const SMOKE_RGB: [f64; 3] = [235.0, 235.0, 230.0];
pub const CONTOUR_RGB: [u8; 3] = [40, 140, 255];
pub const MEAN_LINE_RGB: [u8; 3] = [0, 210, 60];
pub const TRACK_RGB: [u8; 3] = [230, 40, 40];
pub const START_RGB: [u8; 3] = [255, 210, 0];
pub const END_RGB: [u8; 3] = [255, 0, 200];
pub const SOURCE_RGB: [u8; 3] = [255, 140, 0];
/// Length of the scale bar drawn in the lower left, m.
pub const SCALE_BAR_M: f64 = 10.0;

/// An 8-bit RGB raster.
#[derive(Debug, Clone, PartialEq)]
pub struct RgbImage {
    pub width: usize,
    pub height: usize,
    /// Row-major, 3 bytes a pixel, top row first.
    pub data: Vec<u8>,
}

impl RgbImage {
    pub fn pixel(&self, x: usize, y: usize) -> Option<[u8; 3]> {
        (x < self.width && y < self.height).then(|| {
            let k = 3 * (y * self.width + x);
            [self.data[k], self.data[k + 1], self.data[k + 2]]
        })
    }
    fn put(&mut self, x: isize, y: isize, rgb: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            let k = 3 * (y as usize * self.width + x as usize);
            self.data[k..k + 3].copy_from_slice(&rgb);
        }
    }
    fn disc(&mut self, cx: f64, cy: f64, r: f64, rgb: [u8; 3]) {
        let ri = r.ceil() as isize;
        let (x0, y0) = (cx.round() as isize, cy.round() as isize);
        for dy in -ri..=ri {
            for dx in -ri..=ri {
                if ((dx * dx + dy * dy) as f64) <= r * r {
                    self.put(x0 + dx, y0 + dy, rgb);
                }
            }
        }
    }
    fn ring(&mut self, cx: f64, cy: f64, r: f64, width: f64, rgb: [u8; 3]) {
        let ri = (r + width).ceil() as isize;
        let (x0, y0) = (cx.round() as isize, cy.round() as isize);
        for dy in -ri..=ri {
            for dx in -ri..=ri {
                let d = ((dx * dx + dy * dy) as f64).sqrt();
                if d >= r - width * 0.5 && d <= r + width * 0.5 {
                    self.put(x0 + dx, y0 + dy, rgb);
                }
            }
        }
    }
    fn line(&mut self, a: [f64; 2], b: [f64; 2], r: f64, rgb: [u8; 3]) {
        let len = (b[0] - a[0]).hypot(b[1] - a[1]);
        if !len.is_finite() || len > 1e5 {
            return;
        }
        let steps = len.ceil().max(1.0) as usize;
        for k in 0..=steps {
            let f = k as f64 / steps as f64;
            self.disc(a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), r, rgb);
        }
    }

    /// Encode as an 8-bit RGB PNG.
    pub fn write_png(&self, path: &Path) -> Result<(), ObserverError> {
        let name = path.display().to_string();
        let file = std::fs::File::create(path).map_err(|source| ObserverError::Io { path: name.clone(), source })?;
        let mut enc = png::Encoder::new(std::io::BufWriter::new(file), self.width as u32, self.height as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let png_err = |source| ObserverError::Png { path: name.clone(), source };
        let mut writer = enc.write_header().map_err(png_err)?;
        writer.write_image_data(&self.data).map_err(png_err)?;
        writer.finish().map_err(png_err)
    }
}

/// Render the observer image: smoke shaded by Beer–Lambert transmittance
/// `exp(−SMOKE_MASS_EXTINCTION_M2PKG·N)` over a dark ground (how the observer camera would see it),
/// the contour (blue), the mean line (green), the trajectory (red, ENU points; altitude ignored) with a
/// yellow disc at its start and a magenta ring at its end (the drone's last position), the source
/// (orange square) and a `SCALE_BAR_M` bar in the lower left. Downwind points up, crosswind `+c` right
/// (for wind along +y: north up, east right).
pub fn render_topdown(image: &TopDown, shape: Option<&PlumeShape>, trajectory: &[[f64; 3]]) -> RgbImage {
    let g = image.geom;
    let k = PLOT_PX_PER_CELL;
    let (width, height) = (g.cols * k, g.rows * k);
    let mut out = RgbImage { width, height, data: vec![0; width * height * 3] };
    for i in 0..g.rows {
        for j in 0..g.cols {
            let t = (-SMOKE_MASS_EXTINCTION_M2PKG * image.column_kgpm2[i * g.cols + j]).exp();
            let rgb = [0, 1, 2].map(|c| (t * GROUND_RGB[c] + (1.0 - t) * SMOKE_RGB[c]).round().clamp(0.0, 255.0) as u8);
            let y0 = (g.rows - 1 - i) * k;
            for y in y0..y0 + k {
                for x in j * k..(j + 1) * k {
                    let q = 3 * (y * width + x);
                    out.data[q..q + 3].copy_from_slice(&rgb);
                }
            }
        }
    }
    let px =
        |sc: [f64; 2]| -> [f64; 2] { [(sc[1] - g.cross0_m) / g.cell_m * k as f64, (g.station0_m + g.rows as f64 * g.cell_m - sc[0]) / g.cell_m * k as f64] };
    let r = k as f64 * 0.5;
    if let Some(shape) = shape {
        for c in &shape.contour_m {
            let p = px(*c);
            for y in 0..k as isize {
                for x in 0..k as isize {
                    out.put((p[0] - r) as isize + x, (p[1] - r) as isize + y, CONTOUR_RGB);
                }
            }
        }
        for w in shape.mean_line_m.windows(2) {
            out.line(px(w[0]), px(w[1]), 1.0, MEAN_LINE_RGB);
        }
    }
    let track: Vec<[f64; 2]> = trajectory.iter().filter(|p| p.iter().all(|v| v.is_finite())).map(|p| px(g.frame.to_frame(*p))).collect();
    for w in track.windows(2) {
        out.line(w[0], w[1], 1.0, TRACK_RGB);
    }
    if let (Some(first), Some(last)) = (track.first(), track.last()) {
        out.disc(first[0], first[1], 4.0 * r, START_RGB);
        out.ring(last[0], last[1], 6.0 * r, 2.0, END_RGB);
    }
    let s = px([0.0, 0.0]);
    for y in -(2 * k as isize)..=(2 * k as isize) {
        for x in -(2 * k as isize)..=(2 * k as isize) {
            out.put(s[0].round() as isize + x, s[1].round() as isize + y, SOURCE_RGB);
        }
    }
    let bar_px = SCALE_BAR_M / g.cell_m * k as f64;
    let (bx, by) = (10.0, height as f64 - 12.0);
    out.line([bx, by], [bx + bar_px, by], 1.0, [255, 255, 255]);
    out
}

/// Write the top-down plot of `plume` under `mean_wind_mps` with the drone's `trajectory` (ENU m) to
/// `path` as a PNG (see `render_topdown`).
pub fn plot_png(path: &Path, plume: &Plume, mean_wind_mps: [f64; 3], trajectory: &[[f64; 3]], p: &ObserverParams) -> Result<(), ObserverError> {
    p.validate()?;
    let image = TopDown::from_plume(plume, mean_wind_mps, p);
    let shape = PlumeShape::from_image(&image, p);
    render_topdown(&image, shape.as_ref(), trajectory).write_png(path)
}

/// Write the observer's view for plotting (`scripts/plot_eval.py`): `observer.png`, the column
/// density shaded by Beer–Lambert (grey 255·(1 − e^(−τ)), τ = k_ext·N; row 0 = the upwind end, the
/// first station; column 0 = the leftmost crosswind position), and `observer.json`: the method and
/// threshold, the frame (`origin_enu_m`, unit `downwind`; crosswind is downwind turned 90°
/// clockwise), the grid (`station0_m`, `cross0_m`, `cell_m`, `rows`, `cols`), the contour and the
/// mean line as `[station_m, cross_m]` points (empty when no smoke is in view). With a `photo`
/// (the photo observer's last), also `photo.png` (RGB, row 0 the most downwind station) and its
/// grid, Otsu threshold, contour and mean line under `photo` in the JSON.
pub fn write_snapshot(dir: &Path, image: &TopDown, photo: Option<&crate::photo::Photo>, p: &ObserverParams) -> Result<(), ObserverError> {
    let g = image.geom;
    let shape = PlumeShape::from_image(image, p);
    let grey: Vec<u8> =
        image.column_kgpm2.iter().map(|&n| (255.0 * (1.0 - (-SMOKE_MASS_EXTINCTION_M2PKG * n).exp())).round().clamp(0.0, 255.0) as u8).collect();
    crate::render::write_png(&dir.join("observer.png"), g.cols as u32, g.rows as u32, &grey, 1)?;
    let photo_json = match photo {
        Some(ph) => {
            crate::render::write_png(&dir.join("photo.png"), ph.geom.cols as u32, ph.geom.rows as u32, &ph.rgb, 3)?;
            let shape = ph.shape(p.mean_line_smoothing_m);
            let pg = ph.geom;
            serde_json::json!({
                "image": "photo.png",
                "otsu_threshold_grey": ph.threshold,
                "grid": { "station0_m": pg.station0_m, "cross0_m": pg.cross0_m, "cell_m": pg.cell_m, "rows": pg.rows, "cols": pg.cols },
                "contour_m": shape.as_ref().map_or(Vec::new(), |s| s.contour_m.clone()),
                "mean_line_m": shape.as_ref().map_or(Vec::new(), |s| s.mean_line_m.clone()),
            })
        }
        None => serde_json::Value::Null,
    };
    let json = serde_json::json!({
        "method": "column",
        "photo": photo_json,
        "threshold_kgpm2": p.threshold_kgpm2,
        "optical_depth": p.optical_depth(),
        "image": "observer.png",
        "frame": { "origin_enu_m": g.frame.origin_m, "downwind": g.frame.downwind },
        "grid": { "station0_m": g.station0_m, "cross0_m": g.cross0_m, "cell_m": g.cell_m, "rows": g.rows, "cols": g.cols },
        "contour_m": shape.as_ref().map_or(Vec::new(), |s| s.contour_m.clone()),
        "mean_line_m": shape.as_ref().map_or(Vec::new(), |s| s.mean_line_m.clone()),
    });
    let path = dir.join("observer.json");
    std::fs::write(&path, serde_json::to_string(&json).unwrap_or_default() + "\n")
        .map_err(|source| ObserverError::Io { path: path.display().to_string(), source })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plume::PlumeParams;

    /// The default grid in the paper's frame: source at the origin, wind +y (s = y, c = x).
    fn geom() -> GridGeom {
        GridGeom::new(AxisFrame::from_wind([0.0, 0.0, 2.0], [0.0, 4.5, 0.0]), &ObserverParams::default())
    }

    fn shape(mask: &Mask) -> PlumeShape {
        PlumeShape::from_mask(mask, ObserverParams::default().mean_line_smoothing_m).expect("smoke in the mask")
    }

    /// A band along the axis, |c − offset| ≤ half_width, for stations in [s0, s1].
    fn band(offset: f64, half_width: f64, s0: f64, s1: f64) -> Mask {
        Mask::from_fn(geom(), move |s, c| (c - offset).abs() <= half_width && (s0..=s1).contains(&s))
    }

    const CELL: f64 = 0.5;

    #[test]
    fn frame_follows_the_wind() {
        let f = AxisFrame::from_wind([10.0, 20.0, 2.0], [0.0, 4.5, 0.3]);
        assert_eq!(f.to_frame([13.0, 27.0, 9.0]), [7.0, 3.0]);
        let e = AxisFrame::from_wind([0.0, 0.0, 0.0], [3.0, 0.0, 0.0]);
        // facing east, right is south
        assert_eq!(e.to_frame([5.0, -2.0, 0.0]), [5.0, 2.0]);
        let d = AxisFrame::from_wind([1.0, 2.0, 0.0], [3.0, 4.0, 0.0]);
        let back = d.to_enu(d.to_frame([7.5, -3.25, 0.0]));
        assert!((back[0] - 7.5).abs() < 1e-12 && (back[1] + 3.25).abs() < 1e-12);
        assert_eq!(AxisFrame::from_wind([0.0; 3], [0.0, 0.0, 1.0]).downwind, [0.0, 1.0]);
        assert_eq!(AxisFrame::from_wind([0.0; 3], [f64::NAN, 0.0, 0.0]).downwind, [0.0, 1.0]);
    }

    #[test]
    fn params_validate_and_name_bad_values() {
        ObserverParams::default().validate().unwrap();
        let g = geom();
        assert_eq!((g.rows, g.cols), (320, 200));
        let bad = ObserverParams { cell_m: 0.0, ..ObserverParams::default() };
        assert_eq!(bad.validate().unwrap_err().to_string(), "observer.cell_m must be in (0, 10], got 0");
        let bad = ObserverParams { cell_m: 0.01, ..ObserverParams::default() };
        assert!(bad.validate().is_err());
        let bad = ObserverParams { downwind_max_m: -20.0, ..ObserverParams::default() };
        assert!(bad.validate().is_err());
        let bad = ObserverParams { threshold_kgpm2: f64::NAN, ..ObserverParams::default() };
        assert!(bad.validate().is_err());
        let e = serde_json::from_str::<ObserverParams>(r#"{"cell_size": 1.0}"#).unwrap_err();
        assert!(e.to_string().contains("cell_size"), "{e}");
        let p: ObserverParams = serde_json::from_str(r#"{"rate_hz": 2.0}"#).unwrap();
        assert_eq!(p, ObserverParams { rate_hz: 2.0, ..ObserverParams::default() });
    }

    #[test]
    fn one_puff_column_is_analytic_and_holds_its_mass() {
        let mut image = TopDown::new(geom());
        let (m, s2) = (0.01, 2.0);
        image.add_puff([3.1, 40.2, 5.0], s2, m);
        let sum: f64 = image.column_kgpm2.iter().sum::<f64>() * CELL * CELL;
        assert!((sum - m).abs() < 1e-3 * m, "mass {sum}");
        for sc in [[40.25, 3.25], [42.25, 1.75], [37.75, 5.25]] {
            let r2 = (sc[0] - 40.2_f64).powi(2) + (sc[1] - 3.1_f64).powi(2);
            let want = m / (std::f64::consts::TAU * s2) * (-r2 / (2.0 * s2)).exp();
            assert!((image.at(sc) - want).abs() < 1e-12, "{sc:?}: {} vs {want}", image.at(sc));
        }
        // puffs off the grid or degenerate change nothing
        let before = image.clone();
        image.add_puff([500.0, 40.0, 1.0], 1.0, 1.0);
        image.add_puff([0.0, 40.0, 1.0], 0.0, 1.0);
        image.add_puff([0.0, f64::NAN, 1.0], 1.0, 1.0);
        assert_eq!(image, before);
    }

    fn steady_plume(seconds: f64, meander: bool) -> Plume {
        let mut p = PlumeParams { source_m: vec![0.0, 0.0, 2.0], ..PlumeParams::default() };
        if !meander {
            p.meander.sigma_mps = vec![0.0; 3];
        }
        let mut plume = Plume::new(&p, 7).unwrap();
        for _ in 0..(seconds / 0.1).round() as usize {
            plume.step(0.1, [0.0, 4.5, 0.0]);
        }
        plume
    }

    #[test]
    fn column_matches_plume_column_density_from_the_ground() {
        let plume = steady_plume(40.0, true);
        let image = TopDown::from_plume(&plume, [0.0, 4.5, 0.0], &ObserverParams::default());
        for (x, y) in [(0.25, 20.25), (1.75, 60.25), (-3.25, 100.75), (0.25, 5.25)] {
            let want = plume.column_density([x, y, 0.0], [0.0, 0.0, 1.0], 1000.0);
            let got = image.at([y, x]);
            // to 0.1 % of the column, or of the lowest threshold scored (optical depth 0.4) in the
            // fringe, where the splat's 4σ cut-off (SPLAT_SIGMAS) leaves out the far puffs' tails
            let scale = want.max(COMPARE_THRESHOLDS_KGPM2[0]);
            assert!((got - want).abs() <= 1e-3 * scale, "({x}, {y}): {got} vs {want}");
        }
    }

    #[test]
    fn image_is_fast_enough_for_the_sampling_rate() {
        let plume = steady_plume(60.0, true);
        assert!(plume.puffs().len() >= 490, "{} puffs", plume.puffs().len());
        let p = ObserverParams::default();
        let t0 = std::time::Instant::now();
        let n = 10;
        for _ in 0..n {
            let image = TopDown::from_plume(&plume, [0.0, 4.5, 0.0], &p);
            assert!(PlumeShape::from_image(&image, &p).is_some());
        }
        let per = t0.elapsed().as_secs_f64() / n as f64;
        eprintln!("observer image + shape with {} puffs: {:.1} ms", plume.puffs().len(), per * 1e3);
        if !cfg!(debug_assertions) {
            // a 10 Hz sampler may spend at most its whole period; this leaves a 5x margin on a busy core
            assert!(per < 0.02, "{per} s per image");
        }
    }

    #[test]
    fn drone_on_the_mean_line_of_a_straight_band() {
        let s = shape(&band(0.0, 5.0, -100.0, 200.0));
        for p in [[40.0, 0.0], [0.3, 0.1], [120.0, -0.2]] {
            let m = s.measure(p);
            assert!(m.inside);
            assert!(m.d_m_m.unwrap() <= CELL, "{p:?}: d_m {:?}", m.d_m_m);
            assert_eq!(m.d_c_m, Some(0.0));
            assert!(m.mean_line_cross_m.unwrap().abs() <= CELL);
        }
        // the band reaches the grid's ends: the line spans every row
        assert_eq!(s.mean_line_m.len(), 320);
        assert!(s.mean_line_m.iter().all(|v| v[1].abs() < 1e-9));
    }

    #[test]
    fn offset_band_and_known_outside_distance() {
        // band centred at c = 12, half-width 4 (edges at 8 and 16)
        let s = shape(&band(12.0, 4.0, -100.0, 200.0));
        let on = s.measure([60.0, 12.0]);
        assert!(on.inside && on.d_m_m.unwrap() <= CELL);
        // drone at c = 0: 12 m from the mean line, 8 m from the contour
        let m = s.measure([60.0, 0.0]);
        assert!(!m.inside);
        assert!((m.d_m_m.unwrap() - 12.0).abs() <= CELL, "d_m {:?}", m.d_m_m);
        assert!((m.d_c_m.unwrap() - 8.0).abs() <= CELL, "d_c {:?}", m.d_c_m);
        assert!((m.mean_line_cross_m.unwrap() - 12.0).abs() <= CELL);
        // on the far side at c = 30: 14 m beyond the edge at 16
        let m = s.measure([60.0, 30.0]);
        assert!((m.d_c_m.unwrap() - 14.0).abs() <= CELL, "d_c {:?}", m.d_c_m);
        // d_c is distance to the curve, not along the row: from beyond the grid end too
        let m = s.measure([-30.0, 0.0]);
        assert!(!m.inside);
        assert!((m.d_c_m.unwrap() - (20.0_f64.powi(2) + 8.0_f64.powi(2)).sqrt()).abs() <= CELL, "{:?}", m.d_c_m);
    }

    #[test]
    fn largest_region_wins_over_a_smaller_blob() {
        // a long band at c = -20 and a disc of radius 6 at (60, 20): the disc is smaller
        let mask = Mask::from_fn(geom(), |s, c| ((c + 20.0).abs() <= 3.0 && s > 10.0 && s < 110.0) || (s - 60.0).hypot(c - 20.0) <= 6.0);
        let s = shape(&mask);
        let m = s.measure([60.0, 20.0]);
        assert!(!m.inside, "the drone is in the small blob, not the plume");
        assert!((m.d_c_m.unwrap() - 37.0).abs() <= CELL, "d_c {:?}", m.d_c_m);
        assert!((m.d_m_m.unwrap() - 40.0).abs() <= CELL, "d_m {:?}", m.d_m_m);
        assert!(s.measure([60.0, -20.0]).inside);
        // the same, blob made bigger than the band: now the blob is the plume
        let mask = Mask::from_fn(geom(), |s, c| ((c + 20.0).abs() <= 3.0 && s > 10.0 && s < 30.0) || (s - 60.0).hypot(c - 20.0) <= 10.0);
        assert!(shape(&mask).measure([60.0, 20.0]).inside);
    }

    #[test]
    fn diagonal_neighbours_connect() {
        // a staircase of cells touching only at corners is one 8-connected region
        let g = geom();
        let mut mask = Mask { geom: g, cells: vec![false; g.len()] };
        for k in 0..40 {
            mask.cells[(100 + k) * g.cols + 50 + k] = true;
        }
        mask.cells[10 * g.cols + 10] = true;
        let s = shape(&mask);
        assert_eq!(s.area_cells, 40);
        assert_eq!(s.contour_m.len(), 40);
    }

    #[test]
    fn rows_without_smoke_end_the_mean_line() {
        // smoke only between stations 20 and 60; the rest of the image is empty
        let s = shape(&band(2.0, 3.0, 20.0, 60.0));
        let first = s.mean_line_m.first().unwrap();
        let last = s.mean_line_m.last().unwrap();
        assert!((first[0] - 20.0).abs() <= CELL && (last[0] - 60.0).abs() <= CELL, "{first:?} {last:?}");
        assert_eq!(s.mean_line_cross_at(10.0), None);
        assert_eq!(s.mean_line_cross_at(100.0), None);
        // beyond the tip the distance is to the line's end point
        let m = s.measure([100.0, 2.0]);
        assert!((m.d_m_m.unwrap() - 40.0).abs() <= CELL, "{:?}", m.d_m_m);
        assert!((m.d_c_m.unwrap() - 40.0).abs() <= CELL, "{:?}", m.d_c_m);
        // no smoke at all: no plume, the drone is outside with no distances
        let none = Mask::from_fn(geom(), |_, _| false);
        assert!(PlumeShape::from_mask(&none, 4.0).is_none());
        let m = measure(None, [50.0, 0.0]);
        assert!(!m.inside && m.d_m_m.is_none() && m.d_c_m.is_none());
    }

    #[test]
    fn tilted_band_mean_line() {
        // a band along c = 5 + 0.3 s, 6 m wide across: row means lie on that line
        let mask = Mask::from_fn(geom(), |s, c| (c - 5.0 - 0.3 * s).abs() <= 3.0 && (0.0..=120.0).contains(&s));
        let s = shape(&mask);
        for st in [5.0, 30.25, 77.0, 115.0] {
            let c = s.mean_line_cross_at(st).unwrap();
            assert!((c - (5.0 + 0.3 * st)).abs() <= CELL, "station {st}: {c}");
        }
        // d_m is the distance to the line, not the row offset: 10 m across the rows is 10·cos(atan 0.3)
        let m = s.measure([60.0, 5.0 + 18.0 + 10.0]);
        let want = 10.0 / (1.0_f64 + 0.09).sqrt();
        assert!((m.d_m_m.unwrap() - want).abs() <= CELL, "{:?} vs {want}", m.d_m_m);
        // and outside the band: 10 − 3 across the rows
        assert!((m.d_c_m.unwrap() - 7.0 / (1.0_f64 + 0.09).sqrt()).abs() <= CELL, "{:?}", m.d_c_m);
    }

    #[test]
    fn l_shape_contour_is_the_shape_not_its_hull() {
        // a stem along the axis (|c| <= 2, s in [0, 80]) and a foot across it (s in [80, 86], c in [0, 40])
        let mask = Mask::from_fn(geom(), |s, c| (c.abs() <= 2.0 && (0.0..=86.0).contains(&s)) || ((80.0..=86.0).contains(&s) && (-2.0..=40.0).contains(&c)));
        let s = shape(&mask);
        // in the inner corner: 18 m from the stem's edge, 20 m from the foot's
        let m = s.measure([60.0, 20.0]);
        assert!(!m.inside);
        assert!((m.d_c_m.unwrap() - 18.0).abs() <= CELL, "d_c {:?}", m.d_c_m);
        // the foot's rows average over the whole foot: raw means near (40 − 2)/2 = 19
        let foot: Vec<_> = s.row_means_m.iter().filter(|v| v[0] > 81.0 && v[0] < 85.0).collect();
        assert!(!foot.is_empty() && foot.iter().all(|v| (v[1] - 19.0).abs() <= CELL), "{foot:?}");
        // in the stem the line sits on the stem's axis away from the bend
        assert!(s.mean_line_cross_at(40.0).unwrap().abs() <= CELL);
    }

    #[test]
    fn holes_count_as_inside() {
        // a ring-shaped plume cross-section: a band with a clear hole in its middle
        let mask = Mask::from_fn(geom(), |s, c| c.abs() <= 8.0 && (10.0..=100.0).contains(&s) && (s - 50.0).hypot(c) > 3.0);
        let s = shape(&mask);
        let m = s.measure([50.0, 0.0]);
        assert!(m.inside && m.d_c_m == Some(0.0));
        // the contour is the outer one only
        assert!(s.contour_m.iter().all(|q| (q[0] - 50.0).hypot(q[1]) > 5.0));
    }

    #[test]
    fn whittaker_keeps_lines_fills_gaps_and_smooths_noise() {
        let y: Vec<f64> = (0..50).map(|i| 2.0 - 0.1 * i as f64).collect();
        let mut w = vec![1.0; 50];
        w[10..20].fill(0.0);
        let mut yg = y.clone();
        yg[10..20].fill(99.0); // ignored: zero weight
        for lambda in [0.0, 2.6, 1e4] {
            let z = whittaker(&yg, &w, lambda);
            for i in 0..50 {
                assert!((z[i] - y[i]).abs() < 1e-6, "lambda {lambda} at {i}: {} vs {}", z[i], y[i]);
            }
        }
        // alternating ±0.25 (half-cell quantisation) is damped to a fraction
        let noisy: Vec<f64> = (0..60).map(|i| if i % 2 == 0 { 0.25 } else { -0.25 }).collect();
        let lambda = (4.0 / (std::f64::consts::TAU * 0.5)).powi(4);
        let z = whittaker(&noisy, &[1.0; 60], lambda);
        assert!(z[5..55].iter().all(|v| v.abs() < 0.03), "{:?}", &z[5..15]);
        assert_eq!(whittaker(&[1.0, 3.0], &[1.0, 1.0], 10.0), vec![1.0, 3.0]);
    }

    #[test]
    fn polyline_distance_cases() {
        let line = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]];
        assert_eq!(polyline_distance(&line, [5.0, 3.0]), 3.0);
        assert_eq!(polyline_distance(&line, [13.0, 5.0]), 3.0);
        assert_eq!(polyline_distance(&line, [-3.0, -4.0]), 5.0);
        assert_eq!(polyline_distance(&line[..1], [3.0, 4.0]), 5.0);
        assert_eq!(polyline_distance(&[], [3.0, 4.0]), f64::INFINITY);
    }

    #[test]
    fn real_steady_plume_mean_line_lies_on_the_axis() {
        // steady wind [0, 4.5, 0] with no meander: the mean line must follow x = 0 along +y
        let plume = steady_plume(60.0, false);
        let p = ObserverParams::default();
        let image = TopDown::from_plume(&plume, [0.0, 4.5, 0.0], &p);
        let s = PlumeShape::from_image(&image, &p).expect("a plume");
        let line_x: Vec<f64> = [5.0, 20.0, 50.0, 80.0, 110.0, 140.0].iter().map(|&y| s.mean_line_cross_at(y).expect("line covers the station")).collect();
        assert!(line_x.iter().all(|x| x.abs() < 1.5), "mean line x {line_x:?}");
        // the outline at optical depth 1: narrow at the source, 10-20 m wide 100 m downwind
        let width = |st: f64| {
            let i = ((st - p.downwind_min_m) / p.cell_m) as usize;
            (0..s.geom.cols).filter(|&j| s.region[i * s.geom.cols + j]).count() as f64 * p.cell_m
        };
        let (w2, w100) = (width(2.0), width(100.0));
        eprintln!("plume width at 2 m: {w2} m, at 100 m: {w100} m, area {} cells", s.area_cells);
        assert!((2.0..=6.0).contains(&w2), "width at 2 m {w2}");
        assert!((10.0..=20.0).contains(&w100), "width at 100 m {w100}");
        // a drone on the axis is inside; one 30 m to the side is outside by 30 m less the half-width
        let frame = s.geom.frame;
        let on = s.measure(frame.to_frame([0.0, 50.0, 3.0]));
        assert!(on.inside && on.d_m_m.unwrap() < 1.5);
        let off = s.measure(frame.to_frame([30.0, 50.0, 3.0]));
        // the nearest contour cell may lie a few metres up or down the plume, where it is wider
        let half = width(50.0) / 2.0;
        let widest = [40.0, 45.0, 50.0, 55.0, 60.0].map(width).into_iter().fold(0.0, f64::max) / 2.0;
        let d = off.d_c_m.unwrap();
        assert!(!off.inside && d <= 30.0 - half + CELL && d >= 30.0 - widest - 2.0 * CELL, "{off:?} half-width {half}, widest {widest}");
    }

    #[test]
    fn real_meandering_plume_averages_to_the_axis() {
        // with meander the instantaneous line strays, but its average over time stays near x = 0
        let mut plume = steady_plume(50.0, true);
        let p = ObserverParams::default();
        let (mut sum, mut n) = (0.0, 0.0);
        for _ in 0..60 {
            for _ in 0..20 {
                plume.step(0.1, [0.0, 4.5, 0.0]);
            }
            let s = PlumeShape::from_image(&TopDown::from_plume(&plume, [0.0, 4.5, 0.0], &p), &p).expect("a plume");
            if let Some(x) = s.mean_line_cross_at(30.0) {
                sum += x;
                n += 1.0;
            }
        }
        assert!(n >= 50.0);
        assert!((sum / n).abs() < 3.0, "time-averaged mean line x at 30 m: {}", sum / n);
    }

    #[test]
    fn plot_draws_the_layers() {
        let plume = steady_plume(40.0, false);
        let p = ObserverParams::default();
        let image = TopDown::from_plume(&plume, [0.0, 4.5, 0.0], &p);
        let s = PlumeShape::from_image(&image, &p);
        let track = [[0.5, 80.0, 3.0], [1.0, 60.0, 3.0], [-0.5, 30.0, 3.0]];
        let rgb = render_topdown(&image, s.as_ref(), &track);
        assert_eq!((rgb.width, rgb.height), (600, 960));
        let k = PLOT_PX_PER_CELL as f64;
        let at = |x: f64, y: f64| {
            let sc = [y, x];
            let px = ((sc[1] + 50.0) / 0.5 * k) as usize;
            let py = ((150.0 - sc[0]) / 0.5 * k) as usize;
            rgb.pixel(px, py).unwrap()
        };
        assert_eq!(at(-40.0, 100.0), [52, 58, 66], "clear ground far to the side");
        assert_eq!(at(0.0, 0.0), SOURCE_RGB);
        assert_eq!(at(0.5, 80.0), START_RGB);
        assert_eq!(at(0.75, 70.0), TRACK_RGB);
        let colours: std::collections::HashSet<[u8; 3]> = rgb.data.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
        for c in [CONTOUR_RGB, MEAN_LINE_RGB, END_RGB] {
            assert!(colours.contains(&c), "{c:?} missing");
        }
        // through the file: a PNG that decodes to the same pixels
        let path = std::env::temp_dir().join(format!("plume_observer_plot_{}.png", std::process::id()));
        plot_png(&path, &plume, [0.0, 4.5, 0.0], &track, &p).unwrap();
        let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&path).unwrap()));
        let mut reader = dec.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (600, 960));
        assert_eq!(&buf[..info.buffer_size()], &rgb.data[..]);
        let _ = std::fs::remove_file(&path);
        assert!(matches!(plot_png(Path::new("/nonexistent-dir/x.png"), &plume, [0.0, 4.5, 0.0], &track, &p), Err(ObserverError::Io { .. })));
    }
}
