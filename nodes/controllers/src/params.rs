//! The `plume_controller` node's parameters, defaults the authors' values (DESIGN §3).
use plume_runtime::{NodeParams, ParamSpec};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PidParams {
    /// Lateral gain on eh (the authors' Kh).
    pub kh: f64,
    /// Vertical gain on ev (the authors' Kv).
    pub kv: f64,
    pub ki_h: f64,
    pub ki_v: f64,
    pub kd_h: f64,
    pub kd_v: f64,
    /// Bound on each error integral (error × s).
    pub integral_limit: f64,
    /// Constant forward speed while tracking, m/s.
    pub forward_mps: f64,
}

impl Default for PidParams {
    fn default() -> Self {
        PidParams { kh: 3.0, kv: 5.0, ki_h: 0.0, ki_v: 0.0, kd_h: 0.0, kd_v: 0.0, integral_limit: 1.0, forward_mps: 1.0 }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LostParams {
    /// Forward speed while the smoke is lost, m/s.
    pub forward_mps: f64,
    /// Keep the last lateral/vertical command while lost (else only move forward).
    pub keep_last_estimate: bool,
}

impl Default for LostParams {
    fn default() -> Self {
        LostParams { forward_mps: 0.5, keep_last_estimate: true }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LimitParams {
    pub forward_mps: f64,
    pub lateral_mps: f64,
    pub vertical_mps: f64,
}

impl Default for LimitParams {
    fn default() -> Self {
        LimitParams { forward_mps: 2.5, lateral_mps: 2.5, vertical_mps: 4.0 }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerParams {
    /// The active in-plume controller: `pid` (`drl` and `auto` arrive with the DRL controller).
    pub controller: String,
    /// `controller/cmd_vel` and `controller/action` rate, Hz (DESIGN §2: 20).
    pub rate_hz: f64,
    /// With no segment newer than this (s, by stamp) the controller hovers (DESIGN §4: 0.5).
    pub max_input_age_s: f64,
    /// Side of the `smoke/mask` images it accepts (DESIGN §3: 320).
    pub mask_side: i64,
    pub pid: PidParams,
    pub lost: LostParams,
    pub limits: LimitParams,
    pub diagnostics_period_s: f64,
}

impl Default for ControllerParams {
    fn default() -> Self {
        ControllerParams {
            controller: "pid".into(),
            rate_hz: 20.0,
            max_input_age_s: 0.5,
            mask_side: 320,
            pid: PidParams::default(),
            lost: LostParams::default(),
            limits: LimitParams::default(),
            diagnostics_period_s: 1.0,
        }
    }
}

impl NodeParams for ControllerParams {
    /// Gains, speeds, limits, timeouts and the rate can be changed in flight (`ros2 param set`,
    /// rqt_reconfigure) within their ranges; the controller choice (its own service) and the mask
    /// size cannot. The supervisor and the bridge clamp again, to the hard envelope.
    fn specs() -> Vec<ParamSpec> {
        let speed = |name: &'static str, what: &'static str| ParamSpec::new(name, what).double_range(0.0, 20.0);
        let gain = |name: &'static str, what: &'static str| ParamSpec::new(name, what).double_range(-100.0, 100.0);
        vec![
            ParamSpec::new("controller", "in-plume controller at start: pid (drl and auto arrive with the DRL controller)").read_only(),
            ParamSpec::new("rate_hz", "lowest command rate: the repeat period when no segment comes").double_range(1.0, 200.0),
            ParamSpec::new("max_input_age_s", "hover when no segment is newer than this (by stamp)").double_range(0.01, 60.0),
            ParamSpec::new("mask_side", "side of the smoke/mask images accepted, px").integer_range(8, 4096).read_only(),
            gain("pid.kh", "lateral gain on eh: left = -kh * eh"),
            gain("pid.kv", "vertical gain on ev: up = kv * ev"),
            gain("pid.ki_h", "lateral integral gain"),
            gain("pid.ki_v", "vertical integral gain"),
            gain("pid.kd_h", "lateral derivative gain"),
            gain("pid.kd_v", "vertical derivative gain"),
            ParamSpec::new("pid.integral_limit", "bound on each error integral").double_range(0.0, 100.0),
            speed("pid.forward_mps", "constant forward speed while tracking, m/s"),
            speed("lost.forward_mps", "forward speed while the smoke is lost, m/s"),
            ParamSpec::new("lost.keep_last_estimate", "keep the last lateral/vertical command while lost"),
            speed("limits.forward_mps", "largest forward/backward speed, m/s").capped_at_startup(),
            speed("limits.lateral_mps", "largest lateral speed, m/s").capped_at_startup(),
            speed("limits.vertical_mps", "largest vertical speed, m/s").capped_at_startup(),
            ParamSpec::new("diagnostics_period_s", "/diagnostics period").double_range(0.1, 60.0).read_only(),
        ]
    }

    fn validate(&self) -> Result<(), (String, String)> {
        match self.controller.as_str() {
            "pid" => Ok(()),
            "drl" | "auto" => Err(("controller".into(), format!("{}: not available in this build (no PPO policy controller yet); use pid", self.controller))),
            other => Err(("controller".into(), format!("expected pid, drl or auto, got '{other}'"))),
        }
    }
}
