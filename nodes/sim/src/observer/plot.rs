//! The top-down plot and the snapshot files (observer.png, observer.json).

use super::*;

/// Image pixels per observer cell in the plot: 0.5 m cells → 6 px/m, a 600 × 960 image by default.
pub const PLOT_PX_PER_CELL: usize = 3;

/// Plot colours (RGB): dark ground so white smoke, the green mean line (the paper's Figure 6b colour)
/// and the red drone track all read.
pub(super) const GROUND_RGB: [f64; 3] = [52.0, 58.0, 66.0];
pub(super) const SMOKE_RGB: [f64; 3] = [235.0, 235.0, 230.0];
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
    pub(super) fn put(&mut self, x: isize, y: isize, rgb: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            let k = 3 * (y as usize * self.width + x as usize);
            self.data[k..k + 3].copy_from_slice(&rgb);
        }
    }
    pub(super) fn disc(&mut self, cx: f64, cy: f64, r: f64, rgb: [u8; 3]) {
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
    pub(super) fn ring(&mut self, cx: f64, cy: f64, r: f64, width: f64, rgb: [u8; 3]) {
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
    pub(super) fn line(&mut self, a: [f64; 2], b: [f64; 2], r: f64, rgb: [u8; 3]) {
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
