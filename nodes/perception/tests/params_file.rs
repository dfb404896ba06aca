//! `params/smoke_perception.yaml` lists every parameter with its default, except the model paths:
//! empty in the code (the node runs bare, in mode off), the shipped model in the file.
use std::path::PathBuf;

use plume_runtime::params::{load_params_file, ParamSet};
use smoke_perception::params::PerceptionParams;

#[test]
fn the_file_holds_every_default() {
    let file = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../params/smoke_perception.yaml");
    let values = load_params_file(&file, "/smoke_perception").unwrap();
    let defaults = ParamSet::<PerceptionParams>::defaults();
    let from_file = ParamSet::<PerceptionParams>::resolve([("file", values.clone())].iter().map(|(o, v)| (*o, v.clone()))).unwrap();
    let mut shipped = from_file.typed().clone();
    for m in [&mut shipped.detect.model, &mut shipped.segment.model] {
        assert_eq!(m, "models/smoke_seg_320x256.onnx");
        assert!(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..").join(&m).exists(), "{m} is not in the repository");
        m.clear();
    }
    assert_eq!(&shipped, defaults.typed());
    let names: Vec<&String> = values.iter().map(|(k, _)| k).collect();
    for k in defaults.values().keys().filter(|k| *k != "use_sim_time") {
        assert!(names.contains(&k), "{k} missing from params/smoke_perception.yaml");
    }
}
