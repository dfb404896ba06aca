//! rosgraph_msgs: Clock (the standard `/clock` type).
use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Time;

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Clock {
    pub clock: Time,
}

crate::ros_message!(Clock => "rosgraph_msgs/msg/Clock");
