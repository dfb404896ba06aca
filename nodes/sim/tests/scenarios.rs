//! The scenario parameter files under `params/` load into the node's parameters and give the
//! paper's winds; bad files fail with the file, the key and what was expected.

use plume_runtime::params::{load_params_file, parse_params_yaml, ParamSet};
use plume_sim::params::SimParams;
use plume_sim::wind::{scenario, WindModel, SCENARIOS};
use std::path::PathBuf;

fn params_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../params")
}

fn load(files: &[PathBuf]) -> Result<ParamSet<SimParams>, String> {
    let mut layers = vec![];
    for f in files {
        let origin = f.display().to_string();
        let values = load_params_file(f, "/plume_sim").map_err(|e| e.to_string())?;
        layers.push((origin, values));
    }
    ParamSet::<SimParams>::resolve(layers.iter().map(|(o, v)| (o.as_str(), v.clone()))).map_err(|e| e.to_string())
}

#[test]
fn scenario_files_give_the_papers_winds() {
    for name in SCENARIOS {
        let set = load(&[params_dir().join("sim.yaml"), params_dir().join(format!("scenarios/{name}.yaml"))]).unwrap();
        let p = set.typed();
        assert_eq!(p.scenario, name);
        assert_eq!(p.wind, scenario(name).unwrap(), "{name}");
        let m = WindModel::new(&p.wind).unwrap();
        assert_eq!(m.velocity(0.0)[1], 4.5);
    }
}

#[test]
fn sim_yaml_holds_the_defaults() {
    // params/sim.yaml documents every parameter with its default value
    let file = load(&[params_dir().join("sim.yaml")]).unwrap();
    let defaults = ParamSet::<SimParams>::defaults();
    assert_eq!(file.typed(), defaults.typed());
    let listed = load_params_file(&params_dir().join("sim.yaml"), "/plume_sim").unwrap();
    let names: Vec<&str> = listed.iter().map(|(n, _)| n.as_str()).collect();
    for key in defaults.values().keys().filter(|k| k.as_str() != "use_sim_time") {
        assert!(names.contains(&key.as_str()), "params/sim.yaml does not list '{key}'");
    }
}

#[test]
fn gust_example_loads() {
    let set = load(&[params_dir().join("sim.yaml"), params_dir().join("scenarios/gust_step.yaml")]).unwrap();
    let m = WindModel::new(&set.typed().wind).unwrap();
    assert!((m.velocity(31.0)[0] - 3.0).abs() < 1e-12);
    assert_eq!(m.velocity(61.0)[0], -2.0);
}

#[test]
fn bad_scenario_files_are_named() {
    let bad = |text: &str| {
        let values = parse_params_yaml("bad.yaml", text, "/plume_sim").map_err(|e| e.to_string())?;
        ParamSet::<SimParams>::resolve([("bad.yaml", values)]).map(|_| ()).map_err(|e| e.to_string())
    };
    let e = bad("plume_sim:\n  ros__parameters:\n    wind:\n      sine_x: [1.0, 0.01]\n").unwrap_err();
    assert_eq!(e, "bad.yaml: parameter 'wind': wind.sine_x must be triples [amplitude_mps, frequency_hz, phase_rad, ...], got 2 values");
    let e = bad("plume_sim:\n  ros__parameters:\n    wind:\n      base_mps: [0.0, 4.5]\n").unwrap_err();
    assert_eq!(e, "bad.yaml: parameter 'wind': wind.base_mps must have 3 values [x, y, z], got 2");
    let e = bad("plume_sim:\n  ros__parameters:\n    wind:\n      speed: 3.0\n").unwrap_err();
    assert_eq!(e, "bad.yaml: parameter 'wind.speed': no such parameter on this node");
    let e = bad("plume_sim:\n  ros__parameters:\n    wind:\n      sine_x: \"fast\"\n").unwrap_err();
    assert!(e.starts_with("bad.yaml: parameter 'wind.sine_x': expected double array, got string"), "{e}");
    let e = bad("plume_sim:\n  ros__parameters:\n    mavlink:\n      bind: \"0.0.0.0:14555\"\n").unwrap_err();
    assert_eq!(e, "bad.yaml: parameter 'mavlink.bind': the simulator only talks on loopback (127.0.0.1), got 0.0.0.0:14555");
    let e = bad("plume_sim:\n  ros__parameters:\n    plume:\n      release_rate_hz: 0.0\n").unwrap_err();
    assert!(e.contains("plume.release_rate_hz") && e.contains("0.1"), "{e}");
}
