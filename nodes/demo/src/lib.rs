//! `talker` and `listener`, the demo_nodes of plumetrack: the smallest nodes on the runtime,
//! for checking an installation, DDS interop and parameter handling.
//!
//! | node | topic | type | QoS | direction |
//! |---|---|---|---|---|
//! | `talker` | `chatter` | std_msgs/String | reliable, keep last 10 | out |
//! | `talker` | `/diagnostics` | diagnostic_msgs/DiagnosticArray | reliable | out, every `diagnostics.period_s` |
//! | `listener` | `chatter` | std_msgs/String | reliable, keep last 10 | in |
//!
//! | talker parameter | type | default | range | meaning |
//! |---|---|---|---|---|
//! | `message` | string | `hello` | | text before the counter |
//! | `rate_hz` | double | 2.0 | 0.1 – 100 | messages per second |
//! | `max_count` | integer | 0 | 0 – 1e9 | stop after this many (0: never) |
//! | `diagnostics.period_s` | double | 1.0 | 0.1 – 60 | `/diagnostics` period |
//!
//! | listener parameter | type | default | range | meaning |
//! |---|---|---|---|---|
//! | `max_count` | integer | 0 | 0 – 1e9 | exit after this many messages (0: never) |
use plume_runtime::{NodeParams, ParamSpec};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Diagnostics {
    pub period_s: f64,
}

impl Default for Diagnostics {
    fn default() -> Self {
        Diagnostics { period_s: 1.0 }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TalkerParams {
    pub message: String,
    pub rate_hz: f64,
    pub max_count: i64,
    pub diagnostics: Diagnostics,
}

impl Default for TalkerParams {
    fn default() -> Self {
        TalkerParams { message: "hello".into(), rate_hz: 2.0, max_count: 0, diagnostics: Diagnostics::default() }
    }
}

impl NodeParams for TalkerParams {
    fn specs() -> Vec<ParamSpec> {
        vec![
            ParamSpec::new("message", "text before the counter"),
            ParamSpec::new("rate_hz", "messages per second").double_range(0.1, 100.0),
            ParamSpec::new("max_count", "stop after this many messages (0: never)").integer_range(0, 1_000_000_000),
            ParamSpec::new("diagnostics.period_s", "/diagnostics period").double_range(0.1, 60.0),
        ]
    }
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ListenerParams {
    pub max_count: i64,
}

impl NodeParams for ListenerParams {
    fn specs() -> Vec<ParamSpec> {
        vec![ParamSpec::new("max_count", "exit after this many messages (0: never)").integer_range(0, 1_000_000_000)]
    }
}

/// The text of message number `n`.
pub fn compose(p: &TalkerParams, n: u64) -> String {
    format!("{} {n}", p.message)
}

/// Whether the talker is done after sending `sent` messages.
pub fn done(max_count: i64, sent: u64) -> bool {
    max_count > 0 && sent >= max_count as u64
}

#[cfg(test)]
mod tests {
    use plume_runtime::params::{ParamSet, ParamValue};

    use super::*;

    #[test]
    fn compose_and_done() {
        let p = TalkerParams::default();
        assert_eq!(compose(&p, 3), "hello 3");
        assert!(!done(0, 1_000_000));
        assert!(!done(2, 1));
        assert!(done(2, 2));
    }

    #[test]
    fn the_shipped_params_file_loads() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../params/talker.yaml");
        let values = plume_runtime::params::load_params_file(&path, "/drone1/talker").unwrap();
        let set = ParamSet::<TalkerParams>::resolve([("talker.yaml", values)]).unwrap();
        assert_eq!(set.get("diagnostics.period_s"), Some(&ParamValue::Double(2.0)));
        assert_eq!(set.typed().message, "plume");
    }
}
