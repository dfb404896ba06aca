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
//!
//! # Files
//!
//! This file holds the constants; `params` the parameters and errors, `grid` the observer image
//! (frame, grid, column densities, mask), `shape` the contour, the mean line and the per-sample
//! measures, `plot` the top-down plot and the snapshot files, `tests` the tests.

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

mod grid;
mod map;
mod params;
mod plot;
mod shape;

pub use grid::*;
pub use map::*;
pub use params::*;
pub use plot::*;
pub use shape::*;

#[cfg(test)]
mod tests;
