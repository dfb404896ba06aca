//! Replays a bag's `smoke/segment` and `smoke/mask` into the controller's library with the
//! default parameters and prints every step (the golden file format of tests/replay.rs).
//!
//! `cargo run --release -p plume_controller --example replay -- BAG_DIR/NAME_0.mcap > golden.txt`
use std::path::PathBuf;

use plume_controller::params::ControllerParams;
use plume_controller::replay::{read_bag, replay, to_text};

fn main() -> anyhow::Result<()> {
    let Some(path) = std::env::args().nth(1).map(PathBuf::from) else { anyhow::bail!("usage: replay BAG.mcap") };
    let inputs = read_bag(&path)?;
    print!("{}", to_text(&replay(&ControllerParams::default(), &inputs)));
    Ok(())
}
