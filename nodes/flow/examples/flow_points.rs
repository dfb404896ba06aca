//! The tracker on two image files, for cross-checks against other implementations
//! (tests/python/test_flow_opencv.py runs OpenCV's `calcOpticalFlowPyrLK` on the same points).
//!
//! `cargo run --release -p smoke_flow --example flow_points -- A.png B.png [SPACING_PX]`
//!
//! Tracks a grid of points (every SPACING_PX, default 16, at least 20 px from the border) from A
//! to B with the node's default Lucas–Kanade settings (3 levels, 15 x 15 windows, 20 iterations,
//! ε 0.01 px, forward–backward ≤ 1 px) and prints one JSON object: `points` [[x, y], ...] and
//! `displacements` [[dx, dy] or null, ...] in px.
use anyhow::{bail, Context};
use smoke_flow::lk::{displacements, LkParams};
use smoke_flow::pyramid::{Gray, Pyramid};

fn load(path: &str) -> anyhow::Result<Gray> {
    let file = std::fs::File::open(path).with_context(|| path.to_owned())?;
    let mut reader = png::Decoder::new(std::io::BufReader::new(file)).read_info().with_context(|| format!("{path}: not a PNG"))?;
    let mut data = vec![0; reader.output_buffer_size().context("PNG size")?];
    let info = reader.next_frame(&mut data).with_context(|| format!("{path}: PNG data"))?;
    let (w, h) = (info.width as usize, info.height as usize);
    match (info.color_type, info.bit_depth) {
        (png::ColorType::Grayscale, png::BitDepth::Eight) => Ok(Gray::from_mono8(w, h, info.line_size, &data)),
        (png::ColorType::Rgb, png::BitDepth::Eight) => Ok(Gray::from_rgb8(w, h, info.line_size, &data)),
        (c, d) => bail!("{path}: {c:?} {d:?}; 8-bit grey or RGB wanted"),
    }
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    if args.len() < 2 {
        bail!("usage: flow_points A.png B.png [SPACING_PX]");
    }
    let spacing: usize = args.get(2).map(|s| s.parse()).transpose().context("SPACING_PX")?.unwrap_or(16);
    let (a, b) = (load(&args[0])?, load(&args[1])?);
    if (a.width, a.height) != (b.width, b.height) {
        bail!("{} is {}x{}, {} is {}x{}", args[0], a.width, a.height, args[1], b.width, b.height);
    }
    let p = LkParams::default();
    let points: Vec<[f32; 2]> = (20..a.height.saturating_sub(20))
        .step_by(spacing)
        .flat_map(|y| (20..a.width.saturating_sub(20)).step_by(spacing).map(move |x| [x as f32, y as f32]))
        .collect();
    let (pa, pb) = (Pyramid::new(a, 3, 2 * p.window_radius + 2), Pyramid::new(b, 3, 2 * p.window_radius + 2));
    let d = displacements(&pa, &pb, &points, &p);
    println!("{}", serde_json::json!({"points": points, "displacements": d}));
    Ok(())
}
