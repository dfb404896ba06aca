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
        let closed = plume.vertical_column_density(x, y);
        assert!((closed - want).abs() <= 1e-9 * want.max(1e-12), "({x}, {y}): closed form {closed} vs the ray's {want}");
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

/// The map's cell holding an ENU point, by the OccupancyGrid convention alone (origin pose,
/// yaw, resolution, x fastest): the independent reading of what `occupancy` wrote.
fn map_value_at(m: &plume_interfaces::nav_msgs::OccupancyGrid, enu: [f64; 2]) -> i8 {
    let o = &m.info.origin;
    let yaw = 2.0 * o.orientation.z.atan2(o.orientation.w);
    let (dx, dy) = (enu[0] - o.position.x, enu[1] - o.position.y);
    let gx = dx * yaw.cos() + dy * yaw.sin();
    let gy = -dx * yaw.sin() + dy * yaw.cos();
    let res = f64::from(m.info.resolution);
    let (ix, iy) = ((gx / res).floor() as i64, (gy / res).floor() as i64);
    assert!(ix >= 0 && iy >= 0 && ix < i64::from(m.info.width) && iy < i64::from(m.info.height), "{enu:?} off the map");
    m.data[(iy * i64::from(m.info.width) + ix) as usize]
}

#[test]
fn the_plume_map_puts_the_smoke_where_it_is() {
    for wind in [[0.0, 4.5, 0.0], [3.0, -3.0, 0.0], [-4.5, 0.0, 0.0]] {
        let p = ObserverParams::default();
        let mut image = TopDown::new(GridGeom::new(AxisFrame::from_wind([5.0, -3.0, 2.0], wind), &p));
        let puff = [5.0 + 30.0 * wind[0] / 4.5 + 6.0, -3.0 + 30.0 * wind[1] / 4.5 - 2.0, 3.0];
        image.add_puff(puff, 0.5, 1.0);
        let m = image.occupancy(p.threshold_kgpm2, Default::default());
        assert_eq!((m.info.width, m.info.height), (320, 200));
        assert_eq!(m.data.len(), 320 * 200);
        assert_eq!(map_value_at(&m, [puff[0], puff[1]]), MAP_SMOKE, "wind {wind:?}: the puff's cell is smoke");
        assert_eq!(map_value_at(&m, [puff[0] + 8.0, puff[1] + 8.0]), 0, "wind {wind:?}: 11 m off, clear");
        assert_eq!(m.data.iter().filter(|&&v| v == MAP_SMOKE).count(), image.threshold(p.threshold_kgpm2 * 0.995).count(), "values round to 100 from 99.5 %");
    }
}
