//! `params/mavlink_bridge.yaml` lists every parameter with its default, and every example URL in
//! its comments is one the bridge accepts.
use std::path::PathBuf;

use mavlink_bridge::params::BridgeParams;
use mavlink_bridge::url::ConnectionUrl;
use plume_runtime::params::{load_params_file, ParamSet};

fn file() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../params/mavlink_bridge.yaml")
}

#[test]
fn the_file_holds_every_default() {
    let values = load_params_file(&file(), "/mavlink_bridge").unwrap();
    let defaults = ParamSet::<BridgeParams>::defaults();
    let from_file = ParamSet::<BridgeParams>::resolve([("file", values.clone())].iter().map(|(o, v)| (*o, v.clone()))).unwrap();
    assert_eq!(from_file.typed(), defaults.typed());
    let names: Vec<&String> = values.iter().map(|(k, _)| k).collect();
    for k in defaults.values().keys().filter(|k| *k != "use_sim_time") {
        assert!(names.contains(&k), "{k} missing from params/mavlink_bridge.yaml");
    }
}

#[test]
fn every_example_url_parses() {
    let text = std::fs::read_to_string(file()).unwrap();
    let mut n = 0;
    for line in text.lines().filter(|l| l.trim_start().starts_with('#')) {
        for key in ["fcu_url: \"", "gcs_url: \""] {
            if let Some(rest) = line.split(key).nth(1) {
                let url = rest.split('"').next().unwrap();
                ConnectionUrl::parse(url).unwrap_or_else(|e| panic!("example {url}: {e}"));
                let p = BridgeParams { fcu_url: url.into(), ..BridgeParams::default() };
                p.config().unwrap_or_else(|e| panic!("example {url}: {e:?}"));
                n += 1;
            }
        }
    }
    assert!(n >= 8, "{n} examples");
}
