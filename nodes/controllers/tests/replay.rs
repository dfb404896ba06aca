//! The committed replay fixture (tests/fixtures/bags/replay_S, recorded from a simulated run by
//! scripts/make_replay_bag.py) replayed into the controller's library: twice identical, and equal
//! to the committed golden commands line for line (every 20 Hz step, and the decision right after
//! each segment).
use std::path::{Path, PathBuf};

use plume_controller::params::ControllerParams;
use plume_controller::replay::{read_bag, replay, responses, to_text, Input};
use plume_controller::tracker::Status;

fn fixture() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/bags")
}

#[test]
fn replay_matches_the_golden_and_is_deterministic() {
    let bag = fixture().join("replay_S/replay_S_0.mcap");
    let inputs = read_bag(&bag).unwrap();
    let segments = inputs.iter().filter(|r| matches!(r.input, Input::Segment(_))).count();
    let masks = inputs.iter().filter(|r| matches!(r.input, Input::Mask(_))).count();
    assert!(segments >= 100 && masks >= 100, "{segments} segments, {masks} masks");
    let p = ControllerParams::default();
    let a = replay(&p, &inputs);
    assert_eq!(a, replay(&p, &inputs), "same bag, same commands");
    let tracking = a.iter().filter(|s| s.status == Status::Tracking).count();
    assert!(tracking >= 20, "the fixture should hold some tracking: {tracking} of {} steps", a.len());
    assert_eq!(a.last().unwrap().refused, 0, "the recorded inputs are well-formed");
    for (file, ours) in [("replay_S.golden.txt", to_text(&a)), ("replay_S.responses.txt", to_text(&responses(&p, &inputs)))] {
        let golden = std::fs::read_to_string(fixture().join(file)).unwrap();
        for (i, (g, o)) in golden.lines().zip(ours.lines()).enumerate() {
            assert_eq!(g, o, "{file} line {i} differs");
        }
        assert_eq!(golden.lines().count(), ours.lines().count(), "{file}");
    }
}

#[test]
fn a_truncated_bag_is_a_clear_error() {
    let bytes = std::fs::read(fixture().join("replay_S/replay_S_0.mcap")).unwrap();
    let dir = std::env::temp_dir().join(format!("plume_replay_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let e = read_bag(&cut).unwrap_err().to_string();
    assert!(e.contains("cut.mcap"), "{e}");
    let e = read_bag(&dir.join("missing.mcap")).unwrap_err().to_string();
    assert!(e.contains("missing.mcap"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
