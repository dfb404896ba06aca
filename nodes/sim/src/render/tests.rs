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
