//! The observer image: its frame (downwind, crosswind), grid, column densities and thresholded
//! mask.

use super::*;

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
