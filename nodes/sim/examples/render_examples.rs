//! Writes example frames of the camera renderer to a directory:
//! `cargo run --release -p plume_sim --example render_examples -- docs/img`
//!
//! A steady plume (default parameters, seed 7, 60 s of the paper's S wind, 4.5 m/s along +y) seen
//! from inside it 40 m downwind (the start of a tracking run), from beside it, from 40 m above, with
//! a randomised look, and its ground-truth masks at the suggested threshold.

use anyhow::{Context, Result};
use plume_sim::appearance::Look;
use plume_sim::camera::{CameraParams, CameraPose};
use plume_sim::plume::{Plume, PlumeParams};
use plume_sim::render::{write_png, Renderer, DEFAULT_MASK_THRESHOLD_KGPM2};
use plume_sim::rng::Rng;
use std::f64::consts::FRAC_PI_2;
use std::path::PathBuf;

/// Plume seed and spin-up of the examples (the benchmark uses the same).
const SEED: u64 = 7;
const SPIN_UP_S: f64 = 60.0;
const DT_S: f64 = 0.1;

fn main() -> Result<()> {
    let dir = PathBuf::from(std::env::args().nth(1).context("usage: render_examples OUTPUT_DIR")?);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut plume = Plume::new(&PlumeParams::default(), SEED)?;
    for _ in 0..(SPIN_UP_S / DT_S).round() as usize {
        plume.step(DT_S, [0.0, 4.5, 0.0]);
    }
    let k = CameraParams::default().intrinsics();
    let mut r = Renderer::new(k);
    let views = [
        ("in_plume", CameraPose::looking([0.0, 40.0, 4.0], -FRAC_PI_2, 0.0)),
        ("beside", CameraPose::looking([-55.0, 55.0, 9.0], 0.0, -8.0)),
        ("top_down", CameraPose::looking([0.0, 40.0, 40.0], -FRAC_PI_2, -90.0)),
    ];
    let mut rgb = Vec::new();
    let mut mask = Vec::new();
    // Sensor noise off for the default-look frames: noise does not compress, and the PNGs are kept
    // small for the repository (the randomised-look frames keep theirs, at half size).
    let default = Look { noise_sigma: 0.0, ..Look::default() };
    for (name, pose) in &views {
        r.render_rgb(&plume, pose, &default, 1, &mut rgb);
        let path = dir.join(format!("render_{name}.png"));
        write_png(&path, k.width, k.height, &rgb, 3)?;
        println!("{}: {} puffs, {:?}", path.display(), plume.puffs().len(), r.last_stats());
    }
    for (name, pose) in [&views[0], &views[2]] {
        r.render_mask(&plume, pose, &k, DEFAULT_MASK_THRESHOLD_KGPM2, &mut mask);
        let path = dir.join(format!("mask_{name}.png"));
        write_png(&path, k.width, k.height, &mask, 1)?;
        let on = mask.iter().filter(|&&m| m > 0).count() as f64 / mask.len() as f64;
        println!("{}: threshold {DEFAULT_MASK_THRESHOLD_KGPM2} kg/m², {:.1} % of pixels", path.display(), 100.0 * on);
    }
    let mut rng = Rng::new(3);
    let half = k.scaled(320, 240);
    let mut rh = Renderer::new(half);
    for i in 0..2 {
        let look = Look::random(&mut rng);
        let pose = if i == 0 { views[1].1 } else { CameraPose::looking([6.0, 75.0, 6.0], -FRAC_PI_2 - 0.15, -4.0) };
        rh.render_rgb(&plume, &pose, &look, 2, &mut rgb);
        let path = dir.join(format!("render_random_{i}.png"));
        write_png(&path, half.width, half.height, &rgb, 3)?;
        println!("{}: {}", path.display(), serde_json::to_string(&look)?);
    }
    Ok(())
}
