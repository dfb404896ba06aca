//! `plumetrack_sim._native`: the Python binding of [`plume_sim::env::TrackingEnv`], the in-plume
//! tracking task (DESIGN §3) that training and evaluation step with the node's own physics.
//!
//! Build it into the project's venv with `scripts/setup.sh` (it runs
//! `maturin develop --release -m nodes/sim/python/Cargo.toml`), then use the gymnasium wrapper:
//!
//! ```python
//! import gymnasium, plumetrack_sim
//! env = gymnasium.make("PlumeTrack-v0", obs_size=64, scenarios=["S"])
//! obs, info = env.reset(seed=1)                 # obs: uint8 (frame_stack, n, n), 0/255
//! obs, reward, terminated, truncated, info = env.step(3)   # 3 = "left"
//! ```
//!
//! or the native class directly: `TrackingEnv(seed=0, **options)` with `reset(seed=None) -> bytes`,
//! `step(action) -> (bytes, reward, terminated, truncated, info)`, `info()`, `observation_shape`,
//! `params`; module items `reward(eh, ev, action)`, `ACTION_NAMES`, `SCENARIOS`, `OPTION_NAMES`,
//! `default_params()`. The options are the fields of [`EnvParams`]; an unknown one raises
//! `TypeError` naming it, a bad value or an `EnvError` raises `ValueError` with its message.
//! `step` releases the GIL, so environments stepped from several threads run in parallel.
//!
//! | info key | meaning |
//! |---|---|
//! | `eh`, `ev` | the segment's errors: eh = cx − 0.5 (right +), ev = 0.5 − cy (up +) |
//! | `cx`, `cy`, `area_px` | the segment's centroid (0..1, x right, y down) and area, px |
//! | `segment_valid` | the errors come from a segment seen now (false: the last one, kept) |
//! | `smoke_visible` | a segment over the area threshold is seen now |
//! | `lost_s`, `time_s` | seconds without smoke; episode time |
//! | `inside_plume`, `outside_s` | the vehicle is inside the plume (vertical column density ≥ `outside_threshold_kgpm2`); seconds in a row outside |
//! | `position` | vehicle (x, y, z), ENU m from home |
//! | `scenario`, `end` | wind scenario of the episode; `running`, `smoke_lost`, `outside_plume`, `source_reached`, `time_limit` |
//!
//! Everything that does not touch Python lives outside the `python` feature, so the plain
//! workspace build and `cargo test` compile and test it without an interpreter or libpython.

use plume_sim::env::{Action, EnvParams, StepInfo, TrackingEnv};
use serde_json::{Map, Value};

#[cfg(feature = "python")]
mod py;

/// Action names, indexed by action number (plume_msgs/ControllerAction).
pub const ACTION_NAMES: [&str; 7] = Action::NAMES;

/// Why constructor options were refused.
#[derive(Debug, Clone, PartialEq)]
pub enum OptionError {
    /// A key that is not a field of [`EnvParams`].
    Unknown { key: String, known: Vec<String> },
    /// A value of the wrong type, or one that `EnvParams::validate` refuses.
    Invalid(String),
}

impl std::fmt::Display for OptionError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            OptionError::Unknown { key, known } => write!(f, "unknown option '{key}' (known: {})", known.join(", ")),
            OptionError::Invalid(m) => f.write_str(m),
        }
    }
}

/// The default parameters as a JSON object (the options a constructor takes, with their defaults).
pub fn default_params_json() -> Map<String, Value> {
    match serde_json::to_value(EnvParams::default()) {
        Ok(Value::Object(m)) => m,
        // EnvParams is a struct of plain fields: it always serialises to an object.
        other => unreachable!("EnvParams serialised to {other:?}"),
    }
}

/// The option names, in declaration order.
pub fn option_names() -> Vec<String> {
    default_params_json().keys().cloned().collect()
}

/// `EnvParams` from keyword options: missing keys keep their defaults, unknown keys are refused by
/// name, and the result is validated.
pub fn params_from_options(options: Map<String, Value>) -> Result<EnvParams, OptionError> {
    let known = option_names();
    if let Some(key) = options.keys().find(|k| !known.contains(k)) {
        return Err(OptionError::Unknown { key: key.clone(), known });
    }
    let p: EnvParams = serde_path_to_error::deserialize(Value::Object(options)).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        OptionError::Invalid(if path.is_empty() || path == "." { inner.to_string() } else { format!("{path}: {inner}") })
    })?;
    p.validate().map_err(|e| OptionError::Invalid(e.to_string()))?;
    Ok(p)
}

/// The info of one step (or of a reset), as the binding hands it to Python.
#[derive(Debug, Clone, PartialEq)]
pub struct Info {
    pub eh: f64,
    pub ev: f64,
    pub cx: f64,
    pub cy: f64,
    pub area_px: u32,
    pub segment_valid: bool,
    pub smoke_visible: bool,
    pub lost_s: f64,
    pub inside_plume: bool,
    pub outside_s: f64,
    pub time_s: f64,
    pub position: [f64; 3],
    pub scenario: String,
    pub end: &'static str,
}

impl Info {
    pub fn from_step(i: &StepInfo) -> Info {
        let s = i.segment;
        Info {
            eh: s.eh(),
            ev: s.ev(),
            cx: s.cx,
            cy: s.cy,
            area_px: s.area_px,
            segment_valid: s.valid,
            smoke_visible: i.smoke_visible,
            lost_s: i.lost_s,
            inside_plume: i.inside_plume,
            outside_s: i.outside_s,
            time_s: i.time_s,
            position: i.position,
            scenario: i.scenario.clone(),
            end: i.end.as_str(),
        }
    }

    /// Right after `reset`: nothing lost yet, still running.
    pub fn at_reset(env: &TrackingEnv) -> Info {
        Info::from_step(&env.reset_info())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use plume_sim::world::WorldConfig;
    use serde_json::json;

    fn opts(v: Value) -> Map<String, Value> {
        match v {
            Value::Object(m) => m,
            _ => panic!("not an object"),
        }
    }

    #[test]
    fn options_override_defaults() {
        let p = params_from_options(opts(json!({"obs_size": 32, "scenarios": ["UH"], "randomise": false, "dt_s": 0.2}))).unwrap();
        assert_eq!((p.obs_size, p.randomise, p.dt_s), (32, false, 0.2));
        assert_eq!(p.scenarios, vec!["UH".to_string()]);
        assert_eq!(p.frame_stack, EnvParams::default().frame_stack);
        assert_eq!(params_from_options(Map::new()).unwrap(), EnvParams::default());
        // An integer where a float is expected is fine.
        assert_eq!(params_from_options(opts(json!({"max_episode_s": 30}))).unwrap().max_episode_s, 30.0);
    }

    #[test]
    fn unknown_option_is_named() {
        let e = params_from_options(opts(json!({"obs_size": 32, "frame_stak": 2}))).unwrap_err();
        assert!(matches!(&e, OptionError::Unknown { key, .. } if key == "frame_stak"), "{e:?}");
        assert!(e.to_string().contains("'frame_stak'") && e.to_string().contains("frame_stack"), "{e}");
    }

    #[test]
    fn bad_values_say_which_option() {
        let e = params_from_options(opts(json!({"obs_size": "big"}))).unwrap_err().to_string();
        assert!(e.starts_with("obs_size:"), "{e}");
        let e = params_from_options(opts(json!({"obs_size": 4}))).unwrap_err().to_string();
        assert!(e.contains("obs_size must be within"), "{e}");
        let e = params_from_options(opts(json!({"scenarios": ["nope"]}))).unwrap_err().to_string();
        assert!(e.contains("unknown scenario 'nope'"), "{e}");
    }

    #[test]
    fn reset_info_is_running_with_nothing_lost() {
        let p = params_from_options(opts(json!({"obs_size": 16, "scenarios": ["S"], "randomise": false}))).unwrap();
        let env = TrackingEnv::new(&p, &WorldConfig::default(), 3).unwrap();
        let i = Info::at_reset(&env);
        assert_eq!((i.end, i.lost_s, i.scenario.as_str()), ("running", 0.0, "S"));
        assert_eq!(i.eh, i.cx - 0.5);
        assert_eq!(i.ev, 0.5 - i.cy);
    }
}
