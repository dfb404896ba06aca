//! geometry_msgs: Vector3, Point, Quaternion, QuaternionStamped, Pose, PoseStamped, PoseWithCovariance, Twist, TwistStamped.
use serde::{Deserialize, Serialize};

use crate::std_msgs::Header;

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// geometry_msgs/msg/Quaternion; the default is the identity rotation (w = 1), as in ROS.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }
    }
}

impl Quaternion {
    /// Rotation about z by `yaw_rad` (ENU yaw).
    pub fn from_yaw(yaw_rad: f64) -> Quaternion {
        let h = yaw_rad * 0.5;
        Quaternion { x: 0.0, y: 0.0, z: h.sin(), w: h.cos() }
    }

    /// The yaw (rotation about z, radians in (−π, π]) of this orientation, by the ZYX Euler
    /// convention; for an ENU orientation that is the ENU heading, 0 = facing east.
    pub fn yaw(&self) -> f64 {
        let Quaternion { x, y, z, w } = *self;
        (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose {
    pub position: Point,
    pub orientation: Quaternion,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PoseStamped {
    pub header: Header,
    pub pose: Pose,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    pub pose: Pose,
    #[serde(with = "crate::fixed_array")]
    pub covariance: [f64; 36],
}

impl Default for PoseWithCovariance {
    fn default() -> Self {
        PoseWithCovariance { pose: Pose::default(), covariance: [0.0; 36] }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Twist {
    pub linear: Vector3,
    pub angular: Vector3,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TwistStamped {
    pub header: Header,
    pub twist: Twist,
}

/// geometry_msgs/msg/QuaternionStamped (`/mavros/mount_control/orientation`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct QuaternionStamped {
    pub header: Header,
    pub quaternion: Quaternion,
}

crate::ros_message!(
    Vector3 => "geometry_msgs/msg/Vector3",
    Point => "geometry_msgs/msg/Point",
    Quaternion => "geometry_msgs/msg/Quaternion",
    Pose => "geometry_msgs/msg/Pose",
    PoseStamped => "geometry_msgs/msg/PoseStamped",
    PoseWithCovariance => "geometry_msgs/msg/PoseWithCovariance",
    Twist => "geometry_msgs/msg/Twist",
    TwistStamped => "geometry_msgs/msg/TwistStamped",
    QuaternionStamped => "geometry_msgs/msg/QuaternionStamped",
);
