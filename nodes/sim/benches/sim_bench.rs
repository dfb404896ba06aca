//! Simulator benchmark (plain `main`, no harness): `cargo bench -p plume_sim --bench sim_bench`.
//!
//! Prints, single-threaded:
//! (a) the DRL training step: plume step at 10 Hz (dt 0.1 s) plus a 64x64 ground-truth mask from a
//!     drone in the plume 40 m downwind at 4 m, facing upwind — steps/s (target ≥ 2000);
//! (b) 640x480 RGB frames of the plume, frames/s (target ≥ 60), (i) from that in-plume view and
//!     (ii) top-down from 40 m;
//! (c) cost against the number of puffs (plume lifetime 12.5 .. 100 s) and against image width.
//!
//! The plume: default parameters, seed 7, 60 s of spin-up (past the lifetime of 50 s, so it is
//! steady) in the paper's S wind, 4.5 m/s along +y from the source at [0, 0, 2].

use plume_sim::appearance::Look;
use plume_sim::camera::{CameraParams, CameraPose, Intrinsics};
use plume_sim::plume::{Plume, PlumeParams};
use plume_sim::render::{Renderer, DEFAULT_MASK_THRESHOLD_KGPM2};
use std::f64::consts::FRAC_PI_2;
use std::hint::black_box;
use std::time::{Duration, Instant};

const SEED: u64 = 7;
const SPIN_UP_S: f64 = 60.0;
/// The training rate: DRL inference at 10 Hz (DESIGN §3).
const DT_S: f64 = 0.1;
const WIND_MPS: [f64; 3] = [0.0, 4.5, 0.0];
/// Each figure is the best of this many timed runs (the machine is shared).
const REPEATS: usize = 5;
/// Minimum wall time of one timed run.
const RUN_S: f64 = 0.4;

fn steady(p: &PlumeParams) -> Plume {
    let mut plume = Plume::new(p, SEED).expect("default plume parameters are valid");
    for _ in 0..(SPIN_UP_S / DT_S).round() as usize {
        plume.step(DT_S, WIND_MPS);
    }
    plume
}

fn in_plume() -> CameraPose {
    CameraPose::looking([0.0, 40.0, 4.0], -FRAC_PI_2, 0.0)
}
fn top_down() -> CameraPose {
    CameraPose::looking([0.0, 40.0, 40.0], -FRAC_PI_2, -90.0)
}

/// Calls per second of `f`: best of `REPEATS` runs of at least `RUN_S` each.
fn rate(mut f: impl FnMut()) -> f64 {
    f();
    let mut best = 0.0f64;
    for _ in 0..REPEATS {
        let t0 = Instant::now();
        let mut n = 0u64;
        while t0.elapsed() < Duration::from_secs_f64(RUN_S) {
            f();
            n += 1;
        }
        best = best.max(n as f64 / t0.elapsed().as_secs_f64());
    }
    best
}

fn main() {
    let k = CameraParams::default().intrinsics();
    let base = steady(&PlumeParams::default());
    println!("plume: {} puffs alive, threshold {DEFAULT_MASK_THRESHOLD_KGPM2} kg/m²", base.puffs().len());

    // (a) physics step + 64x64 mask
    let k64 = k.scaled(64, 64);
    let mut r = Renderer::new(k);
    let mut mask = Vec::new();
    let mut plume = base.clone();
    let step_only = rate(|| plume.step(DT_S, WIND_MPS));
    let mut plume = base.clone();
    let mask_only = rate(|| r.render_mask(black_box(&plume), &in_plume(), &k64, DEFAULT_MASK_THRESHOLD_KGPM2, &mut mask));
    let both = rate(|| {
        plume.step(DT_S, WIND_MPS);
        r.render_mask(&plume, &in_plume(), &k64, DEFAULT_MASK_THRESHOLD_KGPM2, &mut mask);
    });
    println!("(a) training step (plume step dt {DT_S} s + 64x64 mask, in-plume view): {both:.0} steps/s  [step alone {step_only:.0}/s, mask alone {mask_only:.0}/s, {} samples]", r.last_stats().samples);

    // (b) 640x480 RGB
    let look = Look::default();
    let mut rgb = Vec::new();
    for (name, pose) in [("in-plume", in_plume()), ("top-down 40 m", top_down())] {
        let fps = rate(|| r.render_rgb(black_box(&base), &pose, &look, 1, &mut rgb));
        println!("(b) 640x480 RGB {name}: {fps:.1} frames/s  [{:?}]", r.last_stats());
    }
    let mut no_smoke = Plume::new(&PlumeParams::default(), SEED).expect("valid");
    no_smoke.step(1e-3, WIND_MPS);
    let bg = rate(|| r.render_rgb(black_box(&no_smoke), &in_plume(), &look, 1, &mut rgb));
    let mut plain = look.clone();
    plain.noise_sigma = 0.0;
    let nn = rate(|| r.render_rgb(black_box(&base), &in_plume(), &plain, 1, &mut rgb));
    println!("    background only (no puffs): {bg:.1} frames/s; in-plume without sensor noise: {nn:.1} frames/s");

    // (c) growth with puff count and image size
    println!("(c) cost vs puff count (lifetime): puffs | in-plume RGB ms | top-down RGB ms | in-plume 64x64 mask us | top-down 64x64 mask us");
    for life in [12.5, 25.0, 50.0, 100.0] {
        let p = PlumeParams { lifetime_s: life, ..PlumeParams::default() };
        let mut pl = Plume::new(&p, SEED).expect("valid");
        for _ in 0..((life + 10.0) / DT_S).round() as usize {
            pl.step(DT_S, WIND_MPS);
        }
        let a = 1e3 / rate(|| r.render_rgb(&pl, &in_plume(), &look, 1, &mut rgb));
        let b = 1e3 / rate(|| r.render_rgb(&pl, &top_down(), &look, 1, &mut rgb));
        let c = 1e6 / rate(|| r.render_mask(&pl, &in_plume(), &k64, DEFAULT_MASK_THRESHOLD_KGPM2, &mut mask));
        let d = 1e6 / rate(|| r.render_mask(&pl, &top_down(), &k64, DEFAULT_MASK_THRESHOLD_KGPM2, &mut mask));
        println!("    {:5} | {a:6.2} | {b:6.2} | {c:7.1} | {d:7.1}", pl.puffs().len());
    }
    println!("(c) cost vs image width (4:3, default FOV): width | RGB in-plume ms | RGB top-down ms | mask in-plume us | mask top-down us");
    for w in [64u32, 160, 320, 640] {
        let kw: Intrinsics = k.scaled(w, w * 3 / 4);
        let mut rw = Renderer::new(kw);
        let a = 1e3 / rate(|| rw.render_rgb(&base, &in_plume(), &look, 1, &mut rgb));
        let b = 1e3 / rate(|| rw.render_rgb(&base, &top_down(), &look, 1, &mut rgb));
        let c = 1e6 / rate(|| rw.render_mask(&base, &in_plume(), &kw, DEFAULT_MASK_THRESHOLD_KGPM2, &mut mask));
        let d = 1e6 / rate(|| rw.render_mask(&base, &top_down(), &kw, DEFAULT_MASK_THRESHOLD_KGPM2, &mut mask));
        println!("    {w:5} | {a:6.2} | {b:6.2} | {c:8.1} | {d:8.1}");
    }
}
