//! Replays a bag's `smoke/segment` and `smoke/mask` into the controller's library with the
//! default parameters and prints every 20 Hz step, or with `--responses` the decision right
//! after each segment (the golden file formats of tests/replay.rs).
//!
//! `cargo run --release -p plume_controller --example replay -- BAG_DIR/NAME_0.mcap [--responses] > golden.txt`
use std::path::PathBuf;

use plume_controller::params::ControllerParams;
use plume_controller::replay::{read_bag, replay, responses, to_text};

fn main() -> anyhow::Result<()> {
    let Some(path) = std::env::args().nth(1).map(PathBuf::from) else { anyhow::bail!("usage: replay BAG.mcap [--responses]") };
    let inputs = read_bag(&path)?;
    let p = ControllerParams::default();
    let steps = if std::env::args().nth(2).as_deref() == Some("--responses") { responses(&p, &inputs) } else { replay(&p, &inputs) };
    print!("{}", to_text(&steps));
    Ok(())
}
