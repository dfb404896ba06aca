//! std_srvs: Trigger.
use serde::{Deserialize, Serialize};

/// An empty request. The ROS 2 IDL generator gives empty structures one `uint8` member
/// (`structure_needs_at_least_one_member`), so that is what travels on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct TriggerRequest {
    pub structure_needs_at_least_one_member: u8,
}

#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct TriggerResponse {
    pub success: bool,
    pub message: String,
}

crate::ros_service!(Trigger(TriggerRequest, TriggerResponse) => "std_srvs/srv/Trigger");
