//! The `plume_controller` node's parameters, defaults the authors' values (DESIGN §3).
use plume_runtime::{NodeParams, ParamSpec};
use plume_tracking::drl::ActionSpeeds;
use serde::{Deserialize, Serialize};

/// The controllers `controller` and `controller/select` take.
pub const CONTROLLERS: [&str; 3] = ["pid", "drl", "auto"];

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DrlParams {
    /// The policy file (`scripts/train_ppo.py export`); relative paths from the working directory.
    pub model: String,
    /// Policy decisions per second (DESIGN §3: 10).
    pub rate_hz: f64,
    /// Draw the action from the policy's probabilities instead of taking the most probable.
    pub sample: bool,
    /// Seed of the draws.
    pub seed: i64,
    /// The action speeds the policy was trained with (the shared crate's defaults, DESIGN §3).
    pub forward_mps: f64,
    pub lateral_mps: f64,
    pub hard_factor: f64,
    pub lateral_max_mps: f64,
    pub vertical_mps: f64,
    /// A mask counts as smoke when its reduction's largest region covers this fraction of the
    /// policy's input (the training environment's `min_area_fraction`: 200 px of 320 x 320).
    pub min_area_fraction: f64,
}

impl Default for DrlParams {
    fn default() -> Self {
        let s = ActionSpeeds::default();
        DrlParams {
            model: "models/ppo_policy.onnx".into(),
            rate_hz: 10.0,
            sample: false,
            seed: 0,
            forward_mps: s.forward_mps,
            lateral_mps: s.lateral_mps,
            hard_factor: s.hard_factor,
            lateral_max_mps: s.lateral_max_mps,
            vertical_mps: s.vertical_mps,
            min_area_fraction: 200.0 / (320.0 * 320.0),
        }
    }
}

impl DrlParams {
    pub fn speeds(&self) -> ActionSpeeds {
        ActionSpeeds {
            forward_mps: self.forward_mps,
            lateral_mps: self.lateral_mps,
            hard_factor: self.hard_factor,
            lateral_max_mps: self.lateral_max_mps,
            vertical_mps: self.vertical_mps,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AutoParams {
    /// Window of the unsteadiness signal (the RMS of the segments' eh, lost smoke counting as
    /// 0.5), s.
    pub window_s: f64,
    /// With the PID active, switch to the policy when the signal rises above this.
    pub drl_above: f64,
    /// With the policy active, switch back to the PID when it falls below this (< drl_above:
    /// the hysteresis).
    pub pid_below: f64,
    /// Least time between two switches, s.
    pub min_dwell_s: f64,
    /// Window of the lateral motion (the RMS of the smoothed lateral command), s.
    pub lateral_window_s: f64,
    /// With the policy active, the hand-back to the PID also needs the lateral motion below
    /// this, m/s: a policy that keeps eh small by following a swinging plume keeps it.
    pub pid_below_lateral_mps: f64,
}

impl Default for AutoParams {
    /// The thresholds from the signals' spread with ideal masks, seeds 101–103 (outside the
    /// evaluation's; docs/results.md): the RMS of eh under the PID, median 0.06–0.10 in S,
    /// 0.11–0.17 in UL, 0.23–0.26 in UH and U3D; the lateral motion under the first policy, at least
    /// 0.68 m/s in nine of ten seconds in UH and U3D, median 0.23–0.57 m/s in S and UL.
    fn default() -> Self {
        AutoParams { window_s: 5.0, drl_above: 0.22, pid_below: 0.12, min_dwell_s: 5.0, lateral_window_s: 15.0, pid_below_lateral_mps: 0.4 }
    }
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OnnxRuntimeParams {
    /// libonnxruntime.so path; "" reads ORT_DYLIB_PATH.
    pub library: String,
}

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
    /// The in-plume controller at start: `pid`, `drl` or `auto` (`controller/select` changes it).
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
    pub drl: DrlParams,
    pub auto: AutoParams,
    /// A switch of controller ramps the command from the old controller's to the new one's over
    /// this long, s (bumpless; 0 switches at once).
    pub switch_blend_s: f64,
    pub onnxruntime: OnnxRuntimeParams,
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
            drl: DrlParams::default(),
            auto: AutoParams::default(),
            switch_blend_s: 0.5,
            onnxruntime: OnnxRuntimeParams::default(),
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
            ParamSpec::new("controller", "in-plume controller at start: pid, drl or auto (starts on the policy); controller/select switches at run time")
                .read_only(),
            ParamSpec::new("rate_hz", "lowest command rate: the repeat period when no segment comes").double_range(1.0, 200.0),
            ParamSpec::new("max_input_age_s", "hover when no segment (PID) / mask (DRL) is within this of now (by stamp)").double_range(0.01, 60.0),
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
            ParamSpec::new("drl.model", "PPO policy file (ONNX, scripts/train_ppo.py export)").read_only(),
            ParamSpec::new("drl.rate_hz", "policy decisions per second").double_range(0.5, 100.0).read_only(),
            ParamSpec::new("drl.sample", "draw the action from the policy's probabilities instead of the arg-max"),
            ParamSpec::new("drl.seed", "seed of the draws").read_only(),
            speed("drl.forward_mps", "forward speed of every action, m/s"),
            speed("drl.lateral_mps", "lateral speed of left/right, m/s"),
            ParamSpec::new("drl.hard_factor", "hard left/right: this times lateral_mps").double_range(0.01, 10.0),
            speed("drl.lateral_max_mps", "clamp on the lateral speeds, m/s"),
            speed("drl.vertical_mps", "vertical speed of up/down, m/s"),
            ParamSpec::new("drl.min_area_fraction", "a mask counts as smoke from this fraction of the policy's input").double_range(0.0, 1.0).read_only(),
            ParamSpec::new("auto.window_s", "window of the unsteadiness signal (RMS of eh, lost smoke 0.5), s").double_range(0.5, 120.0),
            ParamSpec::new("auto.drl_above", "PID active: switch to the policy above this signal").double_range(0.0, 1.0),
            ParamSpec::new("auto.pid_below", "policy active: switch to the PID below this signal").double_range(0.0, 1.0),
            ParamSpec::new("auto.min_dwell_s", "least time between two switches, s").double_range(0.0, 600.0),
            ParamSpec::new("auto.lateral_window_s", "window of the lateral motion (RMS of the smoothed lateral command), s").double_range(2.0, 120.0),
            ParamSpec::new("auto.pid_below_lateral_mps", "policy active: switching back to the PID also needs the lateral motion below this, m/s")
                .double_range(0.0, 20.0),
            ParamSpec::new("switch_blend_s", "a switch ramps the command over this long, s").double_range(0.0, 10.0),
            ParamSpec::new("onnxruntime.library", "libonnxruntime.so path (\"\": ORT_DYLIB_PATH)").read_only(),
            ParamSpec::new("diagnostics_period_s", "/diagnostics period").double_range(0.1, 60.0).read_only(),
        ]
    }

    fn validate(&self) -> Result<(), (String, String)> {
        if !CONTROLLERS.contains(&self.controller.as_str()) {
            return Err(("controller".into(), format!("expected pid, drl or auto, got '{}'", self.controller)));
        }
        self.drl.speeds().validate().map_err(|e| ("drl".into(), e))?;
        if self.auto.pid_below > self.auto.drl_above {
            return Err((
                "auto.pid_below".into(),
                format!("{} is above auto.drl_above ({}): the hysteresis needs pid_below <= drl_above", self.auto.pid_below, self.auto.drl_above),
            ));
        }
        Ok(())
    }
}
