//! std_msgs: Header, String, Float64.
use serde::{Deserialize, Serialize};

use crate::builtin_interfaces::Time;

/// std_msgs/msg/Header.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: std::string::String,
}

impl Header {
    pub fn new(stamp: Time, frame_id: impl Into<std::string::String>) -> Header {
        Header { stamp, frame_id: frame_id.into() }
    }
}

/// std_msgs/msg/String.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct String {
    pub data: std::string::String,
}

/// std_msgs/msg/Float64.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Float64 {
    pub data: f64,
}

crate::ros_message!(Header => "std_msgs/msg/Header", String => "std_msgs/msg/String", Float64 => "std_msgs/msg/Float64");
