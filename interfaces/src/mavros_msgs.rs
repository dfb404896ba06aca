//! mavros_msgs: State, ExtendedState, StatusText, MountControl; services SetMode, CommandBool, CommandTOL, CommandLong.
use serde::{Deserialize, Serialize};

use crate::std_msgs::Header;

/// mavros_msgs/msg/State, published by MAVROS on every FCU heartbeat.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct State {
    pub header: Header,
    pub connected: bool,
    pub armed: bool,
    pub guided: bool,
    pub manual_input: bool,
    pub mode: String,
    pub system_status: u8,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ExtendedState {
    pub header: Header,
    pub vtol_state: u8,
    pub landed_state: u8,
}

impl ExtendedState {
    pub const LANDED_STATE_UNDEFINED: u8 = 0;
    pub const LANDED_STATE_ON_GROUND: u8 = 1;
    pub const LANDED_STATE_IN_AIR: u8 = 2;
    pub const LANDED_STATE_TAKEOFF: u8 = 3;
    pub const LANDED_STATE_LANDING: u8 = 4;
}

/// mavros_msgs/msg/StatusText: a STATUSTEXT from the FCU (`statustext/recv`) or to it
/// (`statustext/send`); `severity` is MAV_SEVERITY.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct StatusText {
    pub header: Header,
    pub severity: u8,
    pub text: String,
}

impl StatusText {
    pub const EMERGENCY: u8 = 0;
    pub const ALERT: u8 = 1;
    pub const CRITICAL: u8 = 2;
    pub const ERROR: u8 = 3;
    pub const WARNING: u8 = 4;
    pub const NOTICE: u8 = 5;
    pub const INFO: u8 = 6;
    pub const DEBUG: u8 = 7;
}

/// mavros_msgs/msg/MountControl: angles in degrees.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct MountControl {
    pub header: Header,
    pub mode: u8,
    pub pitch: f32,
    pub roll: f32,
    pub yaw: f32,
    pub altitude: f32,
    pub latitude: f32,
    pub longitude: f32,
}

impl MountControl {
    pub const MAV_MOUNT_MODE_RETRACT: u8 = 0;
    pub const MAV_MOUNT_MODE_NEUTRAL: u8 = 1;
    pub const MAV_MOUNT_MODE_MAVLINK_TARGETING: u8 = 2;
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SetModeRequest {
    pub base_mode: u8,
    pub custom_mode: String,
}
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SetModeResponse {
    pub mode_sent: bool,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct CommandBoolRequest {
    pub value: bool,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct CommandTOLRequest {
    pub min_pitch: f32,
    pub yaw: f32,
    pub latitude: f32,
    pub longitude: f32,
    pub altitude: f32,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct CommandLongRequest {
    pub broadcast: bool,
    pub command: u16,
    pub confirmation: u8,
    pub param1: f32,
    pub param2: f32,
    pub param3: f32,
    pub param4: f32,
    pub param5: f32,
    pub param6: f32,
    pub param7: f32,
}

/// The response of CommandBool, CommandTOL and CommandLong has the same fields; each service
/// still has its own type name on the wire, hence the wrappers.
macro_rules! command_response {
    ($($t:ident),*) => {$(
        #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
        pub struct $t {
            pub success: bool,
            pub result: u8,
        }
    )*};
}
command_response!(CommandBoolResponse, CommandTOLResponse, CommandLongResponse);

crate::ros_message!(
    State => "mavros_msgs/msg/State",
    ExtendedState => "mavros_msgs/msg/ExtendedState",
    StatusText => "mavros_msgs/msg/StatusText",
    MountControl => "mavros_msgs/msg/MountControl",
);
crate::ros_service!(
    SetMode(SetModeRequest, SetModeResponse) => "mavros_msgs/srv/SetMode",
    CommandBool(CommandBoolRequest, CommandBoolResponse) => "mavros_msgs/srv/CommandBool",
    CommandTOL(CommandTOLRequest, CommandTOLResponse) => "mavros_msgs/srv/CommandTOL",
    CommandLong(CommandLongRequest, CommandLongResponse) => "mavros_msgs/srv/CommandLong",
);
