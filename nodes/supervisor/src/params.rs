//! The `mission_supervisor` node's parameters.
use plume_runtime::{NodeParams, ParamSpec};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SupervisorParams {
    /// Start the mission at launch, as if `supervisor/start` were called.
    pub autostart: bool,
    /// `tracking`: the handover leads straight to TRACKING (the vehicle starts in the plume).
    /// `full`: the paper's two phases — a handover above the tracking height leads to SEARCH,
    /// then the flow survey, the upwind alignment and the descent ([`crate::descent`]).
    pub mission: String,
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
    pub perception: PerceptionLink,
    pub search: SearchParams,
    pub survey: SurveyParams,
    pub align: AlignParams,
    pub descend: DescendParams,
    pub reacquire: ReacquireParams,
}

/// How the supervisor switches `smoke_perception` between its modes (full mission only).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PerceptionLink {
    /// The perception node whose `mode` parameter is set: `<node>/set_parameters`, relative to
    /// the supervisor's namespace.
    pub node: String,
    /// A `set_parameters` request unanswered for this long is sent again, s (a service client
    /// may not be matched yet when the first goes out).
    pub resend_s: f64,
}

impl Default for PerceptionLink {
    fn default() -> Self {
        PerceptionLink { node: "smoke_perception".into(), resend_s: 0.5 }
    }
}

/// SEARCH: gimbal down, an outward spiral at constant speed and height until a box is seen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SearchParams {
    /// Gimbal pitch in the descending phase, degrees (−90: straight down).
    pub gimbal_pitch_deg: f64,
    /// Ground speed along the spiral, m/s ("slow").
    pub speed_mps: f64,
    /// Distance between the spiral's turns, m: under the narrowest footprint the search flies
    /// at (30 m up with the 75° x 59° camera: 34 m), so no ground is missed.
    pub spacing_m: f64,
    /// DONE when no box was seen for this long, s.
    pub max_time_s: f64,
    /// Least detection score that counts as a box (the authors' detection confidence).
    pub min_box_score: f64,
    /// A box counts as seen when one of at least `min_box_score` is no older than this (by stamp), s.
    pub box_timeout_s: f64,
}

impl Default for SearchParams {
    fn default() -> Self {
        SearchParams { gimbal_pitch_deg: -90.0, speed_mps: 2.0, spacing_m: 25.0, max_time_s: 240.0, min_box_score: 0.4, box_timeout_s: 0.5 }
    }
}

/// FLOW_SURVEY: hover and collect `smoke/flow` until the mean direction is stable (the authors'
/// earlier code: ≥ 10 samples over ≥ 10 s, give up after 30 s).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SurveyParams {
    pub min_samples: u32,
    pub min_time_s: f64,
    /// Give up after this long and descend with the heading kept, s.
    pub max_time_s: f64,
    /// Least mean resultant length of the samples' directions (1: all the same) for a stable mean.
    pub min_stability: f64,
    /// During the survey and the alignment, keep the box in the middle of the frame (horizontal
    /// moves at `descend.gain` per unit of image error) instead of hovering in place (false: the
    /// authors' hold). `smoke_flow` takes the camera's own motion out. Measured in docs/results.md.
    pub hold_box: bool,
}

impl Default for SurveyParams {
    fn default() -> Self {
        SurveyParams { min_samples: 10, min_time_s: 10.0, max_time_s: 30.0, min_stability: 0.8, hold_box: true }
    }
}

/// ALIGN_UPWIND: yaw to face against the smoke's flow (the authors' earlier code).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AlignParams {
    pub yaw_rate_radps: f64,
    /// The rate within `fine_within_rad` of the heading, rad/s.
    pub fine_yaw_rate_radps: f64,
    pub fine_within_rad: f64,
    /// Aligned within this, rad.
    pub tolerance_rad: f64,
}

impl Default for AlignParams {
    fn default() -> Self {
        AlignParams { yaw_rate_radps: 0.2, fine_yaw_rate_radps: 0.04, fine_within_rad: 0.5, tolerance_rad: 0.05 }
    }
}

/// DESCEND: the authors' box-guided descent (DESIGN §4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DescendParams {
    /// Above this height the box steers the descent and a lost box means REACQUIRE; below it
    /// the same with `steer_when_low` for a box lost off to the side, else a lost box does not
    /// stop the descent, m.
    pub guided_above_m: f64,
    /// Below `guided_above_m`: steer by the box while one is seen and REACQUIRE one lost off to
    /// the side (true), or go straight down (false: the authors' law). Measured in docs/results.md ("Full mission").
    pub steer_when_low: bool,
    /// TRACKING at this height: gimbal forward, perception to segment, m.
    pub tracking_height_m: f64,
    pub descent_mps: f64,
    /// The box's centre is held at this vertical error (ev = 0.5 − cy; 0.10: cy = 0.40).
    pub box_ev: f64,
    /// m/s per unit of image error, forward and lateral (the authors' law; used while
    /// `gain_per_m` is 0).
    pub gain: f64,
    /// When > 0, the box steers by its offset on the ground instead (1/s: m/s per metre): the
    /// image error times the camera's footprint at the height (`camera_hfov_deg`,
    /// `camera_vfov_deg`, looking straight down), so the same metres off give the same speed
    /// at 50 m as at 10 m. Measured in docs/results.md ("Full mission").
    pub gain_per_m: f64,
    /// The gimbal camera's fields of view, degrees (the simulator's and the authors' camera:
    /// 640x480 at fx = fy = 417 px).
    pub camera_hfov_deg: f64,
    pub camera_vfov_deg: f64,
    /// Descend at full speed only while the point straight below lies within this middle share
    /// of the box's width, slowing to a hover at the box's side (1: descend wherever the box
    /// is). Measured in docs/results.md ("Full mission").
    pub over_box_within: f64,
    /// Upwind speed while the descent is slowed off the box and the box spans the image's
    /// height (with `gain_per_m`), and in REACQUIRE, once ALIGN_UPWIND turned the vehicle
    /// upwind: the plume outruns the vehicle where it swings fastest, far downwind, m/s.
    pub chase_upwind_mps: f64,
    /// REACQUIRE when no box was seen for this long (see `guided_above_m`), s.
    pub box_lost_s: f64,
}

impl Default for DescendParams {
    fn default() -> Self {
        DescendParams {
            guided_above_m: 15.0,
            steer_when_low: true,
            tracking_height_m: 6.5,
            descent_mps: 3.0,
            box_ev: 0.10,
            gain: 5.0,
            gain_per_m: 1.0,
            camera_hfov_deg: 75.0,
            camera_vfov_deg: 59.8,
            over_box_within: 0.5,
            chase_upwind_mps: 1.0,
            box_lost_s: 1.0,
        }
    }
}

/// REACQUIRE: the box was lost in the descent: climb until it is seen again, a limited number of times.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReacquireParams {
    pub climb_mps: f64,
    /// Horizontal speed toward the side of the image where the box was last seen, m/s.
    pub toward_last_mps: f64,
    /// HOLD when this much climbing did not bring the box back, m.
    pub max_climb_m: f64,
    /// HOLD at the loss after this many returns to DESCEND.
    pub max_retries: u32,
}

impl Default for ReacquireParams {
    fn default() -> Self {
        ReacquireParams { climb_mps: 1.5, toward_last_mps: 2.5, max_climb_m: 25.0, max_retries: 8 }
    }
}

impl Default for SupervisorParams {
    fn default() -> Self {
        SupervisorParams {
            autostart: false,
            mission: "tracking".into(),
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
            perception: PerceptionLink::default(),
            search: SearchParams::default(),
            survey: SurveyParams::default(),
            align: AlignParams::default(),
            descend: DescendParams::default(),
            reacquire: ReacquireParams::default(),
        }
    }
}

impl SupervisorParams {
    /// `mission`: Some(true) for `full`, Some(false) for `tracking`, None for anything else.
    pub fn mission_full(&self) -> Option<bool> {
        match self.mission.as_str() {
            "full" => Some(true),
            "tracking" => Some(false),
            _ => None,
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
            ParamSpec::new("mission", "tracking (start in the plume) or full (search, flow survey, upwind alignment, descent, tracking)").read_only(),
            ParamSpec::new("perception.node", "perception node whose mode the full mission sets").read_only(),
            ParamSpec::new("perception.resend_s", "resend an unanswered set_parameters after this").double_range(0.05, 10.0),
            ParamSpec::new("search.gimbal_pitch_deg", "gimbal pitch in the descending phase").double_range(-90.0, 0.0),
            ParamSpec::new("search.speed_mps", "ground speed along the search spiral").double_range(0.0, 10.0),
            ParamSpec::new("search.spacing_m", "distance between the spiral's turns").double_range(1.0, 1000.0),
            time("search.max_time_s", "done when no box was seen for this long"),
            ParamSpec::new("search.min_box_score", "least detection score that counts as a box").double_range(0.0, 1.0),
            time("search.box_timeout_s", "a box older than this (by stamp) is not seen"),
            ParamSpec::new("survey.min_samples", "flow samples for a stable mean").integer_range(1, 10_000),
            time("survey.min_time_s", "least survey time"),
            time("survey.max_time_s", "give up the survey (descend with the heading kept) after this"),
            ParamSpec::new("survey.min_stability", "least mean resultant length of the flow directions").double_range(0.0, 1.0),
            ParamSpec::new("survey.hold_box", "keep the box centred during the survey and the alignment (false: hover in place)"),
            ParamSpec::new("align.yaw_rate_radps", "yaw rate toward upwind").double_range(0.0, 1.0),
            ParamSpec::new("align.fine_yaw_rate_radps", "yaw rate near the upwind heading").double_range(0.0, 1.0),
            ParamSpec::new("align.fine_within_rad", "the fine rate within this of the heading").double_range(0.0, 3.2),
            ParamSpec::new("align.tolerance_rad", "aligned within this").double_range(0.001, 1.0),
            ParamSpec::new("descend.guided_above_m", "above this height the box steers and a lost box means reacquire (below too with steer_when_low)")
                .double_range(0.0, 500.0),
            ParamSpec::new(
                "descend.steer_when_low",
                "below guided_above_m steer by the box while seen and reacquire one lost off to the side (false: straight down, the authors' law)",
            ),
            ParamSpec::new("descend.tracking_height_m", "tracking begins at this height").double_range(0.0, 500.0),
            ParamSpec::new("descend.descent_mps", "descent speed").double_range(0.0, 10.0),
            ParamSpec::new("descend.box_ev", "vertical image error the box is held at").double_range(-0.5, 0.5),
            ParamSpec::new("descend.gain", "m/s per unit image error").double_range(0.0, 50.0),
            ParamSpec::new("descend.gain_per_m", "when > 0: m/s per metre of the box's offset on the ground, instead of gain").double_range(0.0, 10.0),
            ParamSpec::new("descend.camera_hfov_deg", "the gimbal camera's horizontal field of view").double_range(1.0, 179.0),
            ParamSpec::new("descend.camera_vfov_deg", "the gimbal camera's vertical field of view").double_range(1.0, 179.0),
            ParamSpec::new("descend.over_box_within", "full descent speed while straight below is within this middle share of the box's width (1: anywhere)")
                .double_range(0.0, 1.0),
            ParamSpec::new("descend.chase_upwind_mps", "upwind speed while the plume outruns the descent").double_range(0.0, 5.0),
            time("descend.box_lost_s", "reacquire when no box was seen for this long"),
            ParamSpec::new("reacquire.climb_mps", "climb rate while reacquiring").double_range(0.0, 10.0),
            ParamSpec::new("reacquire.toward_last_mps", "horizontal speed toward where the box was last seen").double_range(0.0, 10.0),
            ParamSpec::new("reacquire.max_climb_m", "hold when this much climbing did not bring the box back").double_range(0.0, 500.0),
            ParamSpec::new("reacquire.max_retries", "hold at the loss after this many returns to the descent").integer_range(0, 1000),
        ]
    }

    fn validate(&self) -> Result<(), (String, String)> {
        if self.guided_modes.is_empty() || self.guided_modes.iter().any(|m| m.trim().is_empty()) {
            return Err(("guided_modes".into(), "at least one non-empty mode name (e.g. [GUIDED, OFFBOARD])".into()));
        }
        if self.mission_full().is_none() {
            return Err(("mission".into(), format!("expected tracking or full, got '{}'", self.mission)));
        }
        if self.descend.tracking_height_m > self.descend.guided_above_m {
            return Err(("descend.tracking_height_m".into(), format!("must not exceed descend.guided_above_m ({})", self.descend.guided_above_m)));
        }
        if self.descend.tracking_height_m < self.min_height_m + self.min_height_margin_m {
            return Err(("descend.tracking_height_m".into(), "must be above min_height_m + min_height_margin_m".into()));
        }
        Ok(())
    }
}
