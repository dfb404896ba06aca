//! Top-down observer plots of the paper's four scenarios, for docs/:
//! `cargo run --release -p plume_sim --example scenario_plots -- docs/img`
//!
//! For each scenario: the default world (seed 1), 35 s after the start, with the trajectory of a
//! vehicle that flew 1 m/s upwind from the start position along the plume's mean axis — what a
//! tracking run looks like to the observer when the plume meanders under it.

use anyhow::{Context, Result};
use plume_sim::observer::{plot_png, ObserverParams};
use plume_sim::vehicle::Target;
use plume_sim::wind::{scenario, SCENARIOS};
use plume_sim::world::{World, WorldConfig};
use std::path::PathBuf;

const SEED: u64 = 1;
const DURATION_S: f64 = 35.0;
const DT_S: f64 = 0.01;

fn main() -> Result<()> {
    let dir = PathBuf::from(std::env::args().nth(1).context("usage: scenario_plots OUTPUT_DIR")?);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    for name in SCENARIOS {
        let c = WorldConfig { wind: scenario(name).context("scenario")?, spin_up_s: -1.0, ..WorldConfig::default() };
        let mut w = World::new(&c, SEED)?;
        let yaw = w.vehicle().state().yaw;
        w.set_target(Target::Velocity { vel: [0.0, -1.0, 0.0], yaw_rate: None, yaw });
        let mut track = vec![];
        for i in 0..(DURATION_S / DT_S).round() as usize {
            w.step(DT_S);
            if i % 50 == 0 {
                track.push(w.vehicle().state().pos);
            }
        }
        let path = dir.join(format!("topdown_{name}.png"));
        plot_png(&path, w.plume(), w.wind().mean_velocity(), &track, &ObserverParams::default())?;
        println!("{}", path.display());
    }
    Ok(())
}
