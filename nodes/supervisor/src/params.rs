//! The `mission_supervisor` node's parameters.
use plume_runtime::{NodeParams, ParamSpec};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SupervisorParams {
    /// Start the mission at launch, as if `supervisor/start` were called.
    pub autostart: bool,
    /// Setpoint rate, Hz (DESIGN §2: 20).
    pub rate_hz: f64,
    /// End the run this long after tracking began, s; 0 = no limit.
    pub duration_s: f64,
    /// `/mavros/state` modes in which the supervisor may command (ArduPilot GUIDED, PX4 OFFBOARD).
    pub guided_modes: Vec<String>,
    /// While started and waiting for the handover (WAIT_FOR_GUIDED) with the link up, stream
    /// zero-velocity setpoints at `rate_hz`: PX4 enters OFFBOARD only while a setpoint stream
    /// runs (> 2 Hz, as every MAVROS offboard example does), and ArduCopter ignores velocity
    /// targets outside its guided modes, so one rule serves both.
    pub hold_stream_while_waiting: bool,
    /// HOLD when no segment (by stamp) or no controller command is newer than this, s (DESIGN: 0.5).
    pub perception_timeout_s: f64,
    /// HOLD when `/mavros/state` says disconnected or no local pose came for this long, s.
    pub link_timeout_s: f64,
    /// FAILSAFE when a HOLD lasts longer than this, s.
    pub hold_timeout_s: f64,
    /// DONE when smoke is lost for longer than this, s (the authors' end condition: 2).
    pub smoke_lost_timeout_s: f64,
    /// Never below this height above home, m (the authors' 0.7): no descent commanded within
    /// `min_height_margin_m` of it, FAILSAFE and a climb when below it.
    pub min_height_m: f64,
    pub min_height_margin_m: f64,
    /// Climb rate commanded while below `min_height_m`, m/s.
    pub climb_mps: f64,
    /// FAILSAFE when farther than this from home (the local origin), horizontally, m; 0 = off.
    pub geofence_radius_m: f64,
    /// Gimbal pitch set on entering tracking, degrees (0 = forward, −90 = down).
    pub tracking_gimbal_pitch_deg: f64,
    /// Largest horizontal and vertical speed forwarded, m/s (DESIGN §3: 2.5, 4).
    pub max_horizontal_mps: f64,
    pub max_vertical_mps: f64,
    /// `supervisor/state` is republished at this period besides every change, s.
    pub state_period_s: f64,
    pub diagnostics_period_s: f64,
}

impl Default for SupervisorParams {
    fn default() -> Self {
        SupervisorParams {
            autostart: false,
            rate_hz: 20.0,
            duration_s: 0.0,
            guided_modes: vec!["GUIDED".into(), "OFFBOARD".into()],
            hold_stream_while_waiting: true,
            perception_timeout_s: 0.5,
            link_timeout_s: 1.0,
            hold_timeout_s: 10.0,
            smoke_lost_timeout_s: 2.0,
            min_height_m: 0.7,
            min_height_margin_m: 0.3,
            climb_mps: 0.5,
            geofence_radius_m: 300.0,
            tracking_gimbal_pitch_deg: 0.0,
            max_horizontal_mps: 2.5,
            max_vertical_mps: 4.0,
            state_period_s: 1.0,
            diagnostics_period_s: 1.0,
        }
    }
}

impl NodeParams for SupervisorParams {
    fn specs() -> Vec<ParamSpec> {
        let time = |name: &'static str, what: &'static str| ParamSpec::new(name, what).double_range(0.0, 3600.0);
        vec![
            ParamSpec::new("autostart", "start the mission at launch").read_only(),
            ParamSpec::new("rate_hz", "setpoint rate").double_range(1.0, 200.0),
            time("duration_s", "end the run this long after tracking began (0: no limit)"),
            ParamSpec::new("guided_modes", "/mavros/state modes in which the supervisor commands").read_only(),
            ParamSpec::new("hold_stream_while_waiting", "stream zero-velocity setpoints while waiting for the handover (PX4 needs them to enter OFFBOARD)"),
            time("perception_timeout_s", "hold when segments or controller commands are older"),
            time("link_timeout_s", "hold when disconnected or without local pose this long"),
            time("hold_timeout_s", "failsafe when a hold lasts longer"),
            time("smoke_lost_timeout_s", "done when smoke is lost for longer"),
            ParamSpec::new("min_height_m", "minimum height above home").double_range(0.0, 1000.0).read_only(),
            ParamSpec::new("min_height_margin_m", "no descent commanded within this of the minimum").double_range(0.0, 100.0).read_only(),
            ParamSpec::new("climb_mps", "climb rate below the minimum height").double_range(0.0, 4.0),
            ParamSpec::new("geofence_radius_m", "failsafe beyond this horizontal distance from home (0: off)").double_range(0.0, 100_000.0).read_only(),
            ParamSpec::new("tracking_gimbal_pitch_deg", "gimbal pitch on entering tracking").double_range(-90.0, 30.0),
            ParamSpec::new("max_horizontal_mps", "largest horizontal speed forwarded").double_range(0.0, 20.0).capped_at_startup(),
            ParamSpec::new("max_vertical_mps", "largest vertical speed forwarded").double_range(0.0, 20.0).capped_at_startup(),
            ParamSpec::new("state_period_s", "supervisor/state republication period").double_range(0.1, 60.0),
            ParamSpec::new("diagnostics_period_s", "/diagnostics period").double_range(0.1, 60.0).read_only(),
        ]
    }

    fn validate(&self) -> Result<(), (String, String)> {
        if self.guided_modes.is_empty() || self.guided_modes.iter().any(|m| m.trim().is_empty()) {
            return Err(("guided_modes".into(), "at least one non-empty mode name (e.g. [GUIDED, OFFBOARD])".into()));
        }
        Ok(())
    }
}
