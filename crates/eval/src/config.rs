//! The parameters a run uses, read from the same ROS 2 parameter files the nodes read
//! (`params/sim.yaml` + a scenario file, `params/smoke_perception.yaml`,
//! `params/plume_controller.yaml`, `params/mission_supervisor.yaml`) with the same resolver, so the
//! harness flies what the graph flies. A scenario is any YAML in the `params/scenarios` format.
use std::path::{Path, PathBuf};

use mission_supervisor::params::SupervisorParams;
use plume_controller::params::ControllerParams;
use plume_runtime::params::{load_params_file, ParamSet, ParamValue};
use plume_runtime::NodeParams;
use plume_sim::params::SimParams;
use smoke_flow::params::FlowParams;
use smoke_perception::params::PerceptionParams;

/// Node names whose sections the files are read for (as the launch scripts run them).
const SIM_NODE: &str = "/plume_sim";
const PERCEPTION_NODE: &str = "/smoke_perception";
const CONTROLLER_NODE: &str = "/plume_controller";
const SUPERVISOR_NODE: &str = "/mission_supervisor";
const FLOW_NODE: &str = "/smoke_flow";

/// A problem with a parameter or scenario file: one line naming the file and, where there is one,
/// the key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct ConfigError(pub String);

/// A wind scenario: its label and the parameter values its file sets for `plume_sim`.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    pub name: String,
    /// The file it came from (error messages, the report).
    pub path: String,
    pub values: Vec<(String, ParamValue)>,
}

/// The parameter files of the graph.
#[derive(Debug, Clone)]
pub struct ParamFiles {
    pub dir: PathBuf,
}

fn file_layer(path: &Path, node: &str) -> Result<(String, Vec<(String, ParamValue)>), ConfigError> {
    let values = load_params_file(path, node).map_err(|e| ConfigError(e.to_string()))?;
    Ok((path.display().to_string(), values))
}

fn resolve<P: NodeParams>(layers: Vec<(String, Vec<(String, ParamValue)>)>) -> Result<P, ConfigError> {
    let refs = layers.iter().map(|(o, v)| (o.as_str(), v.clone()));
    ParamSet::<P>::resolve(refs).map(|s| s.typed().clone()).map_err(|e| ConfigError(e.to_string()))
}

impl ParamFiles {
    pub fn new(dir: impl Into<PathBuf>) -> ParamFiles {
        ParamFiles { dir: dir.into() }
    }

    fn file(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    /// `params/scenarios/<name>.yaml`.
    pub fn named_scenario(&self, name: &str) -> Result<Scenario, ConfigError> {
        let path = self.file("scenarios").join(format!("{name}.yaml"));
        if !path.is_file() {
            let mut known: Vec<String> = std::fs::read_dir(self.file("scenarios"))
                .map(|d| d.filter_map(|e| e.ok()?.path().file_stem()?.to_str().map(str::to_owned)).collect())
                .unwrap_or_default();
            known.sort();
            return Err(ConfigError(format!("no scenario '{name}' (known: {}; or give a file with --scenario-file)", known.join(", "))));
        }
        self.scenario_file(&path)
    }

    /// A scenario file in the `params/scenarios` format, checked by resolving it over
    /// `params/sim.yaml` exactly as `plume_sim` would: a malformed file fails here with its path and
    /// the key at fault.
    pub fn scenario_file(&self, path: &Path) -> Result<Scenario, ConfigError> {
        let (origin, values) = file_layer(path, SIM_NODE)?;
        if values.is_empty() {
            return Err(ConfigError(format!(
                "{origin}: no parameters for {SIM_NODE} (expected a '/**/plume_sim: ros__parameters:' section with scenario and wind, as in params/scenarios)"
            )));
        }
        let scenario = Scenario { name: String::new(), path: origin, values };
        let p = self.sim_params(&scenario, &[])?;
        let name = if p.scenario.is_empty() || values_lack(&scenario.values, "scenario") {
            path.file_stem().and_then(|s| s.to_str()).unwrap_or("custom").to_owned()
        } else {
            p.scenario.clone()
        };
        Ok(Scenario { name, ..scenario })
    }

    /// `plume_sim`'s parameters: `sim.yaml`, the scenario, then `overrides` (as `-p` would).
    pub fn sim_params(&self, scenario: &Scenario, overrides: &[(String, ParamValue)]) -> Result<SimParams, ConfigError> {
        let mut layers = vec![file_layer(&self.file("sim.yaml"), SIM_NODE)?, (scenario.path.clone(), scenario.values.clone())];
        if !overrides.is_empty() {
            layers.push(("plume_eval".to_owned(), overrides.to_vec()));
        }
        resolve(layers)
    }

    pub fn perception_params(&self, overrides: &[(String, ParamValue)]) -> Result<PerceptionParams, ConfigError> {
        resolve(vec![file_layer(&self.file("smoke_perception.yaml"), PERCEPTION_NODE)?, ("plume_eval".to_owned(), overrides.to_vec())])
    }

    pub fn controller_params(&self, overrides: &[(String, ParamValue)]) -> Result<ControllerParams, ConfigError> {
        resolve(vec![file_layer(&self.file("plume_controller.yaml"), CONTROLLER_NODE)?, ("plume_eval".to_owned(), overrides.to_vec())])
    }

    pub fn supervisor_params(&self, overrides: &[(String, ParamValue)]) -> Result<SupervisorParams, ConfigError> {
        resolve(vec![file_layer(&self.file("mission_supervisor.yaml"), SUPERVISOR_NODE)?, ("plume_eval".to_owned(), overrides.to_vec())])
    }

    pub fn flow_params(&self, overrides: &[(String, ParamValue)]) -> Result<FlowParams, ConfigError> {
        resolve(vec![file_layer(&self.file("smoke_flow.yaml"), FLOW_NODE)?, ("plume_eval".to_owned(), overrides.to_vec())])
    }
}

fn values_lack(values: &[(String, ParamValue)], key: &str) -> bool {
    !values.iter().any(|(k, _)| k == key)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn files() -> ParamFiles {
        ParamFiles::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../params"))
    }

    fn temp(name: &str, text: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("plume_eval_config_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn the_paper_scenarios_load_by_name() {
        for name in ["S", "UL", "UH", "U3D"] {
            let s = files().named_scenario(name).unwrap();
            assert_eq!(s.name, name);
            let p = files().sim_params(&s, &[]).unwrap();
            assert_eq!(p.wind, plume_sim::wind::scenario(name).unwrap(), "{name}");
        }
        let e = files().named_scenario("XX").unwrap_err().to_string();
        assert!(e.starts_with("no scenario 'XX' (known: ") && e.contains("UH"), "{e}");
    }

    #[test]
    fn a_wind_file_of_ones_own_loads_and_a_malformed_one_is_named() {
        let ok = temp("gusty.yaml", "/**/plume_sim:\n  ros__parameters:\n    wind:\n      base_mps: [1.0, 3.0, 0.0]\n      sine_x: [0.5, 0.05, 0.0]\n");
        let s = files().scenario_file(&ok).unwrap();
        assert_eq!(s.name, "gusty", "no scenario key: named by the file");
        assert_eq!(files().sim_params(&s, &[]).unwrap().wind.base_mps, vec![1.0, 3.0, 0.0]);
        let cases = [
            ("typo.yaml", "/**/plume_sim:\n  ros__parameters:\n    wind:\n      base_mp: [0.0, 4.5, 0.0]\n", "parameter 'wind.base_mp'"),
            ("odd.yaml", "/**/plume_sim:\n  ros__parameters:\n    wind:\n      sine_x: [1.0, 0.1]\n", "parameter 'wind'"),
            ("type.yaml", "/**/plume_sim:\n  ros__parameters:\n    wind:\n      base_mps: fast\n", "parameter 'wind.base_mps'"),
            ("yaml.yaml", "/**/plume_sim: [\n", "not valid YAML"),
            ("other.yaml", "/**/talker:\n  ros__parameters:\n    rate_hz: 2.0\n", "no parameters for /plume_sim"),
        ];
        for (name, text, want) in cases {
            let p = temp(name, text);
            let e = files().scenario_file(&p).unwrap_err().to_string();
            assert!(e.starts_with(&p.display().to_string()), "{name}: names the file: {e}");
            assert!(e.contains(want), "{name}: {e}");
            assert!(!e.contains('\n'), "{name}: one line: {e}");
        }
        let missing = files().scenario_file(Path::new("/nonexistent/wind.yaml")).unwrap_err().to_string();
        assert!(missing.starts_with("/nonexistent/wind.yaml: cannot read"), "{missing}");
    }
}
