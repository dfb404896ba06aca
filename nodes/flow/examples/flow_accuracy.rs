//! The flow node's direction error against the true wind, on top-down sequences the simulator
//! renders (its plume, renderer and default look).
//!
//! `cargo run --release -p smoke_flow --example flow_accuracy -- [SEEDS] [SECONDS] [TEXTURE]`
//!
//! Per scenario (S, UL, UH, U3D) and seed (1..=SEEDS, default 10): the plume spun up for 60 s;
//! a camera looking straight down 30–60 m above a random puff 5–40 s old, up to 10 m off it, at
//! any heading, drifting at up to 0.5 m/s as a hovering drone does; 640x480 frames at 10 Hz for
//! SECONDS (default 4), the default look with `smoke_texture` TEXTURE (default 0.5; 0 gives the
//! smooth puffs of the closed-loop runs, which have no structure to track). The box is the bounding box of the frame's smoke (optical depth ≥ 1, the
//! detector's label) — the detector's own boxes are what the node gets in flight. Each pair's
//! direction is compared with the plume's advection at that time (the wind plus its meander, what
//! every puff shares) projected into the image; the ground's motion, from the drift, is what the
//! node takes out. A survey's direction
//! is the circular mean of its pairs', as the supervisor's survey takes it. Prints, per
//! scenario: pairs estimated and skipped, the pair error's median and p90, the survey error's
//! median and worst, the speed measured against the true one, the time per pair, and why pairs
//! were skipped.
use std::f64::consts::{PI, TAU};
use std::time::Instant;

use plume_sim::appearance::Look;
use plume_sim::camera::{CameraParams, CameraPose};
use plume_sim::plume::{Plume, PlumeParams};
use plume_sim::render::Renderer;
use plume_sim::rng::Rng;
use plume_sim::wind::{scenario, WindModel};
use smoke_flow::estimator::{BoxPx, EstimatorParams, FlowEstimator};
use smoke_flow::pyramid::Gray;

const SCENARIOS: [&str; 4] = ["S", "UL", "UH", "U3D"];
const DT_S: f64 = 0.1;
const SPIN_UP_S: f64 = 60.0;

fn pct(v: &[f64], q: f64) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn wrap(a: f64) -> f64 {
    (a + PI).rem_euclid(TAU) - PI
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    let seeds: u64 = args.first().map(|s| s.parse()).transpose()?.unwrap_or(10);
    let seconds: f64 = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(4.0);
    let texture: f64 = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(0.5);
    let k = CameraParams::default().intrinsics();
    let look = Look { smoke_texture: texture, ..Look::default() };
    look.validate()?;
    let mut renderer = Renderer::new(k);
    let (mut rgb, mut mask) = (Vec::new(), Vec::new());
    println!("flow_accuracy: {seeds} seeds x {seconds} s per scenario, 640x480 at 10 Hz, camera 30-60 m up looking down, drifting <= 0.5 m/s, smoke_texture {texture}");
    println!(
        "{:<5} {:>6} {:>7} {:>10} {:>8} {:>12} {:>11} {:>12} {:>9}",
        "", "pairs", "skipped", "median_deg", "p90_deg", "survey_med", "survey_max", "speed_ratio", "ms/pair"
    );
    for name in SCENARIOS {
        let (mut errors, mut survey_errors, mut ratios, mut ms) = (vec![], vec![], vec![], vec![]);
        let mut skipped = 0usize;
        let mut reasons: std::collections::BTreeMap<&'static str, usize> = Default::default();
        for seed in 1..=seeds {
            let mut rng = Rng::derive(seed, 77);
            let wind = WindModel::new(&scenario(name).expect("a paper scenario"))?;
            let mut plume = Plume::new(&PlumeParams::default(), rng.next_u64())?;
            let mut t = 0.0;
            while t < SPIN_UP_S {
                plume.step(DT_S, wind.velocity(t));
                t += DT_S;
            }
            let aged: Vec<[f64; 3]> = plume.puffs().iter().filter(|p| (5.0..=40.0).contains(&p.age_s)).map(|p| p.pos).collect();
            let target = aged[((rng.uniform() * aged.len() as f64) as usize).min(aged.len() - 1)];
            let z = rng.range(30.0, 60.0);
            let yaw = rng.range(0.0, TAU);
            let drift_dir = rng.range(0.0, TAU);
            let drift = rng.range(0.0, 0.5);
            let mut pos = [target[0] + rng.range(-10.0, 10.0), target[1] + rng.range(-10.0, 10.0), z];
            let mut est = FlowEstimator::new(EstimatorParams::default());
            let (mut sx, mut sy, mut n) = (0.0, 0.0, 0);
            let mut truth_sum = [0.0, 0.0];
            let mut measured_speed = vec![];
            let mut true_speed = vec![];
            for frame in 0..(seconds / DT_S).round() as usize {
                let pose = CameraPose::looking(pos, yaw, -90.0);
                renderer.render_rgb(&plume, &pose, &look, rng.next_u64(), &mut rgb);
                renderer.render_mask(&plume, &pose, &k, 1.0 / look.extinction_m2pkg, &mut mask);
                let (w, h) = (k.width as usize, k.height as usize);
                let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
                for (i, _) in mask.iter().enumerate().filter(|(_, m)| **m > 0) {
                    let (x, y) = (i % w, i / w);
                    (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x + 1), y1.max(y + 1));
                }
                if x1 > x0 {
                    est.on_box(BoxPx { x0: x0 as f64, y0: y0 as f64, x1: x1 as f64, y1: y1 as f64, stamp_s: t });
                }
                let started = Instant::now();
                let result = est.on_frame(t, Gray::from_rgb8(w, h, 3 * w, &rgb));
                let elapsed = started.elapsed().as_secs_f64() * 1e3;
                let w = wind.velocity(t);
                let m = plume.meander();
                let v = [w[0] + m[0], w[1] + m[1], w[2] + m[2]];
                let truth = pose.image_direction_rad(v);
                match result {
                    Ok(f) => {
                        ms.push(elapsed);
                        errors.push(wrap(f.direction_image_rad - truth).abs().to_degrees());
                        sx += f.direction_image_rad.cos();
                        sy += f.direction_image_rad.sin();
                        truth_sum[0] += truth.cos();
                        truth_sum[1] += truth.sin();
                        n += 1;
                        measured_speed.push(f.speed_px_s * (z - target[2].max(0.0)) / k.fx);
                        true_speed.push(v[0].hypot(v[1]));
                    }
                    Err(_) if frame == 0 => {}
                    Err(e) => {
                        skipped += 1;
                        *reasons.entry(e.kind()).or_default() += 1;
                    }
                }
                plume.step(DT_S, w);
                t += DT_S;
                pos = [pos[0] + drift * drift_dir.cos() * DT_S, pos[1] + drift * drift_dir.sin() * DT_S, z];
            }
            if n > 0 {
                survey_errors.push(wrap(sy.atan2(sx) - truth_sum[1].atan2(truth_sum[0])).abs().to_degrees());
                ratios.push(pct(&measured_speed, 0.5) / pct(&true_speed, 0.5));
            }
        }
        println!(
            "{:<5} {:>6} {:>7} {:>10.1} {:>8.1} {:>12.1} {:>11.1} {:>12.2} {:>9.1}",
            name,
            errors.len(),
            skipped,
            pct(&errors, 0.5),
            pct(&errors, 0.9),
            pct(&survey_errors, 0.5),
            pct(&survey_errors, 1.0),
            pct(&ratios, 0.5),
            pct(&ms, 0.5)
        );
        if !reasons.is_empty() {
            println!("      skipped: {}", reasons.iter().map(|(k, n)| format!("{k} {n}")).collect::<Vec<_>>().join(", "));
        }
    }
    Ok(())
}
