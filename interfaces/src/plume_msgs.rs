//! plume_msgs: plumetrack's own messages (definitions in `interfaces/ros/plume_msgs/`).
use serde::{Deserialize, Serialize};

use crate::geometry_msgs::{Point, Vector3};
use crate::std_msgs::Header;

/// plume_msgs/msg/SmokeSegment: the densest-smoke segment of one in-plume frame.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SmokeSegment {
    pub header: Header,
    pub valid: bool,
    pub area_px: u32,
    pub area_fraction: f32,
    pub centroid_x: f32,
    pub centroid_y: f32,
    pub eh: f32,
    pub ev: f32,
    pub confidence: f32,
    pub image_width: u32,
    pub image_height: u32,
}

/// plume_msgs/msg/SmokeFlow: the smoke's flow inside the detection box over one frame pair.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SmokeFlow {
    pub header: Header,
    pub u_px_s: f32,
    pub v_px_s: f32,
    pub speed_px_s: f32,
    pub direction_image_rad: f32,
    pub speed_mps: f32,
    pub direction_enu_rad: f32,
    pub coherence: f32,
    pub sample_count: u32,
    pub background_count: u32,
    pub background_u_px_s: f32,
    pub background_v_px_s: f32,
    pub dt_s: f32,
}

/// plume_msgs/msg/ControllerAction: one in-plume controller decision.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ControllerAction {
    pub header: Header,
    pub controller: String,
    pub action: u8,
    pub forward_mps: f32,
    pub left_mps: f32,
    pub up_mps: f32,
    pub eh: f32,
    pub ev: f32,
    pub smoke_visible: bool,
    pub inference_ms: f32,
    pub mode: String,
    pub probabilities: Vec<f32>,
    pub switch_reason: String,
}

impl ControllerAction {
    pub const ACTION_NONE: u8 = 0;
    pub const ACTION_UP: u8 = 1;
    pub const ACTION_HARD_LEFT: u8 = 2;
    pub const ACTION_LEFT: u8 = 3;
    pub const ACTION_RIGHT: u8 = 4;
    pub const ACTION_HARD_RIGHT: u8 = 5;
    pub const ACTION_DOWN: u8 = 6;
    pub const ACTION_CONTINUOUS: u8 = 255;
}

/// plume_msgs/msg/MissionState: the supervisor's phase, latched.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MissionState {
    pub header: Header,
    pub phase: u8,
    pub phase_name: String,
    pub controller: String,
    pub reason: String,
    pub altitude_m: f32,
    pub smoke_visible: bool,
    pub time_in_phase_s: f32,
    pub upwind_heading_rad: f32,
    pub controller_reason: String,
}

impl MissionState {
    pub const PHASE_IDLE: u8 = 0;
    pub const PHASE_WAIT_FOR_GUIDED: u8 = 1;
    pub const PHASE_SEARCH: u8 = 2;
    pub const PHASE_FLOW_SURVEY: u8 = 3;
    pub const PHASE_ALIGN_UPWIND: u8 = 4;
    pub const PHASE_DESCEND: u8 = 5;
    pub const PHASE_TRACKING: u8 = 6;
    pub const PHASE_SMOKE_LOST: u8 = 7;
    pub const PHASE_DONE: u8 = 8;
    pub const PHASE_HOLD: u8 = 9;
    pub const PHASE_FAILSAFE: u8 = 10;
    pub const PHASE_REACQUIRE: u8 = 11;
}

/// plume_msgs/msg/TrackingMetrics: the paper's Table 1 metrics for a run so far.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TrackingMetrics {
    pub header: Header,
    pub scenario: String,
    pub controller: String,
    pub samples: u32,
    pub l_ref_m: f32,
    pub mean_dm_pct: f32,
    pub max_dm_pct: f32,
    pub mean_dc_pct: f32,
    pub max_dc_pct: f32,
    pub t_r_pct: f32,
    pub d_m_m: f32,
    pub d_c_m: f32,
    pub inside: bool,
}

/// plume_msgs/msg/SimGroundTruth: the simulator's ground truth about the vehicle and the plume.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SimGroundTruth {
    pub header: Header,
    pub scenario: String,
    pub position: Point,
    pub velocity: Vector3,
    pub yaw_rad: f64,
    pub gimbal_pitch_deg: f64,
    pub flight_mode: String,
    pub armed: bool,
    pub source: Point,
    pub wind: Vector3,
    pub flow_direction_enu_rad: f64,
    pub flow_direction_image_rad: f64,
    pub puff_count: u32,
    pub concentration_kgpm3: f64,
    pub inside_plume: bool,
    pub distance_to_mean_line_m: f64,
}

#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct SelectControllerRequest {
    pub controller: String,
}

#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct SelectControllerResponse {
    pub success: bool,
    pub message: String,
    pub active: String,
}

crate::ros_message!(
    SmokeSegment => "plume_msgs/msg/SmokeSegment",
    SmokeFlow => "plume_msgs/msg/SmokeFlow",
    ControllerAction => "plume_msgs/msg/ControllerAction",
    MissionState => "plume_msgs/msg/MissionState",
    TrackingMetrics => "plume_msgs/msg/TrackingMetrics",
    SimGroundTruth => "plume_msgs/msg/SimGroundTruth",
);
crate::ros_service!(
    SelectController(SelectControllerRequest, SelectControllerResponse) => "plume_msgs/srv/SelectController",
);
