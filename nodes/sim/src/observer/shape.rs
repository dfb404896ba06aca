//! The plume's shape in the observer image (the contour, the smoothed mean line) and what a drone
//! at a point measures against it (module docs: "Per-sample distances").

use super::*;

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

pub(super) fn segment_distance(a: [f64; 2], b: [f64; 2], p: [f64; 2]) -> f64 {
    let ab = [b[0] - a[0], b[1] - a[1]];
    let ap = [p[0] - a[0], p[1] - a[1]];
    let len2 = ab[0] * ab[0] + ab[1] * ab[1];
    let t = if len2 > 0.0 { ((ap[0] * ab[0] + ap[1] * ab[1]) / len2).clamp(0.0, 1.0) } else { 0.0 };
    (ap[0] - t * ab[0]).hypot(ap[1] - t * ab[1])
}

/// Membership of the largest 8-connected region of `cells` (ties: the first in row-major order);
/// `None` when there is no true cell.
pub(super) fn largest_region(cells: &[bool], rows: usize, cols: usize) -> Option<Vec<bool>> {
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
pub(super) fn fill_holes(region: &[bool], rows: usize, cols: usize) -> Vec<bool> {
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
pub(super) fn interpolate_gaps(y: &[f64], w: &[f64]) -> Vec<f64> {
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
