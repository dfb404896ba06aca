//! The most of a run any tracking controller could spend inside the plume, given the vehicle's
//! speeds: an upper bound on the harness's t_R for a scenario and seed.
//!
//!     cargo run --release -p plume_eval --example reach_bound -- --scenario-file params/scenarios/unseen/UH_weak.yaml --seeds 5
//!
//! During TRACKING the policy flies `drl.forward_mps` forward at every action, along the heading
//! the run started with (no controller commands yaw), and at most `drl.lateral_max_mps` sideways
//! (params/plume_controller.yaml: 1 and 2.5 m/s; the PID the same while it sees smoke, its
//! `limits.lateral_mps` 2.5 m/s, and 0.5 m/s forward without). The
//! observer scores the drone's horizontal position only (the vertical column density there), so a
//! controller chooses one thing that matters to t_R: its lateral offset from the straight path,
//! s(t) with |ds/dt| ≤ the lateral limit. For the same world as `plume_eval` builds (params/,
//! the scenario, the seed's plume and drawn start), this takes the observer's plume at each of its
//! samples (5 Hz), marks which offsets are inside, and finds by dynamic programming the offset path
//! with the highest fraction of samples inside, a run ending at the duration or when the drone
//! comes within `run.stop_at_source_m` of the source, as the harness's runs do.
//!
//! It is generous to the controller in every other way: it knows where the plume will be, its
//! lateral speed changes at once, the vehicle is not pushed by the wind, and the end the
//! supervisor gives a run whose camera has lost the smoke for 2 s is not applied.

use anyhow::{bail, Context, Result};
use plume_eval::bound::best_fraction;
use plume_eval::config::ParamFiles;
use plume_runtime::params::ParamValue;
use plume_sim::metrics::MeanStd;
use plume_sim::observer::{PlumeShape, TopDown};
use plume_sim::world::World;
use std::path::PathBuf;

/// Lateral offsets considered, m either side of the straight path, and their spacing.
const HALF_RANGE_M: f64 = 80.0;
const STEP_M: f64 = 0.05;

struct Args {
    params: PathBuf,
    scenarios: Vec<String>,
    files: Vec<PathBuf>,
    seeds: Vec<u64>,
    duration_s: f64,
}

fn parse() -> Result<Args> {
    let mut a = Args { params: "params".into(), scenarios: vec![], files: vec![], seeds: (1..=5).collect(), duration_s: 60.0 };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().with_context(|| format!("{flag} wants a value"));
        match flag.as_str() {
            "--params" => a.params = value()?.into(),
            "--scenario" => a.scenarios.push(value()?),
            "--scenario-file" => a.files.push(value()?.into()),
            "--seeds" => a.seeds = (1..=value()?.parse::<u64>().context("--seeds wants a count")?).collect(),
            "--seed-list" => a.seeds = value()?.split(',').map(|s| s.trim().parse::<u64>()).collect::<Result<_, _>>().context("--seed-list wants A,B,...")?,
            "--duration" => a.duration_s = value()?.parse().context("--duration wants seconds")?,
            other => bail!(
                "unknown argument '{other}'\nusage: reach_bound [--scenario NAME ...] [--scenario-file PATH ...] [--seeds N | --seed-list A,B,...] [--duration S] [--params DIR]"
            ),
        }
    }
    if a.scenarios.is_empty() && a.files.is_empty() {
        bail!("name a scenario (--scenario UH) or a scenario file (--scenario-file PATH)");
    }
    if a.seeds.is_empty() {
        bail!("no seeds: --seeds wants a count >= 1, --seed-list at least one seed");
    }
    if !(a.duration_s > 0.0 && a.duration_s.is_finite()) {
        bail!("--duration wants seconds > 0, got {}", a.duration_s);
    }
    Ok(a)
}

fn main() -> Result<()> {
    let a = parse()?;
    let files = ParamFiles::new(&a.params);
    let mut scenarios = a.scenarios.iter().map(|s| files.named_scenario(s)).collect::<Result<Vec<_>, _>>()?;
    for f in &a.files {
        scenarios.push(files.scenario_file(f)?);
    }
    let controller = files.controller_params(&[])?;
    let forward = controller.drl.forward_mps;
    let lateral = controller.drl.lateral_max_mps;
    println!("forward {forward} m/s along the start heading, lateral at most {lateral} m/s, {} s", a.duration_s);
    println!("| scenario | seed | start downwind m | the best path ends at | t_R bound % |");
    println!("|---|---|---|---|---|");
    let mut all = vec![];
    for sc in &scenarios {
        let overrides = [("start.random".to_owned(), ParamValue::Bool(true)), ("run.stop_at_source_m".to_owned(), ParamValue::Double(5.0))];
        let sim = files.sim_params(sc, &overrides)?;
        let dt = 1.0 / sim.physics_rate_hz;
        let period = 1.0 / sim.observer.rate_hz;
        let reach = (lateral * period / STEP_M).floor() as usize;
        let cells = 2 * (HALF_RANGE_M / STEP_M).round() as usize + 1;
        let mut bounds = vec![];
        for &seed in &a.seeds {
            let mut world = World::new(&sim.world_config(), seed)?;
            let start = world.drawn_start().context("start.random gave no drawn start")?;
            let (p0, yaw) = (start.position_m, start.yaw_rad);
            let (fwd, left) = ([yaw.cos(), yaw.sin()], [-yaw.sin(), yaw.cos()]);
            let src = world.plume().source();
            let mean = world.wind().mean_velocity();
            let (mut inside, mut end) = (vec![], vec![]);
            let samples = (a.duration_s / period).round() as usize + 1;
            for k in 0..samples {
                let t = k as f64 * period;
                while world.time_s() + 1e-9 < t {
                    world.step(dt);
                }
                let image = TopDown::from_plume(world.plume(), mean, &sim.observer);
                let shape = PlumeShape::from_image(&image, &sim.observer);
                let (mut row_in, mut row_end) = (vec![false; cells], vec![false; cells]);
                for j in 0..cells {
                    let s = j as f64 * STEP_M - HALF_RANGE_M;
                    let p = [p0[0] + fwd[0] * forward * t + left[0] * s, p0[1] + fwd[1] * forward * t + left[1] * s, p0[2]];
                    row_in[j] = shape.as_ref().is_some_and(|sh| sh.contains(sh.geom.frame.to_frame(p)));
                    row_end[j] = (p[0] - src[0]).hypot(p[1] - src[1]) < sim.run.stop_at_source_m;
                }
                inside.push(row_in);
                end.push(row_end);
            }
            let best = best_fraction(&inside, &end, cells / 2, reach);
            let bound = 100.0 * best.fraction;
            let last = (best.samples - 1) as f64 * period;
            let how = if best.samples < samples { format!("the source, {last:.1} s") } else { format!("the duration, {last:.1} s") };
            println!("| {} | {seed} | {:.1} | {how} | {bound:.1} |", sc.name, start.downwind_m);
            bounds.push(bound);
        }
        all.push((sc.name.clone(), MeanStd::of(bounds.into_iter().map(Some)).context("no seeds")?));
    }
    for (name, m) in all {
        println!("{name}: t_R bound {:.1} ± {:.1} % over {} seeds", m.mean, m.std, m.n);
    }
    Ok(())
}
