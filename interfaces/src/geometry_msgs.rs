//! geometry_msgs: Vector3, Point, Quaternion, QuaternionStamped, Pose, PoseStamped, PoseWithCovariance, Twist, TwistStamped.
use plume_frames::{Quat, Vec3};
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
        Quat::from_yaw(yaw_rad).into()
    }

    /// The yaw (rotation about z, radians in (−π, π]) of this orientation, by the ZYX Euler
    /// convention; for an ENU orientation that is the ENU heading, 0 = facing east.
    pub fn yaw(&self) -> f64 {
        Quat::from(*self).yaw()
    }
}

// Conversions to and from the plain types of plume_frames, where the frame math lives.

impl From<Quaternion> for Quat {
    fn from(q: Quaternion) -> Quat {
        Quat::new(q.x, q.y, q.z, q.w)
    }
}

impl From<Quat> for Quaternion {
    fn from(q: Quat) -> Quaternion {
        Quaternion { x: q.x, y: q.y, z: q.z, w: q.w }
    }
}

impl From<Vector3> for Vec3 {
    fn from(v: Vector3) -> Vec3 {
        [v.x, v.y, v.z]
    }
}

impl From<Vec3> for Vector3 {
    fn from(v: Vec3) -> Vector3 {
        Vector3 { x: v[0], y: v[1], z: v[2] }
    }
}

impl From<Point> for Vec3 {
    fn from(p: Point) -> Vec3 {
        [p.x, p.y, p.z]
    }
}

impl From<Vec3> for Point {
    fn from(v: Vec3) -> Point {
        Point { x: v[0], y: v[1], z: v[2] }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conversions_to_and_from_plume_frames() {
        let v: Vector3 = [1.0, 2.0, 3.0].into();
        assert_eq!(Vec3::from(v), [1.0, 2.0, 3.0]);
        let p: Point = [4.0, 5.0, 6.0].into();
        assert_eq!(Vec3::from(p), [4.0, 5.0, 6.0]);
        let q: Quaternion = Quat::new(0.1, 0.2, 0.3, 0.9).into();
        assert_eq!((q.x, q.y, q.z, q.w), (0.1, 0.2, 0.3, 0.9));
        assert_eq!(Quat::from(q), Quat::new(0.1, 0.2, 0.3, 0.9));
        assert_eq!(Quat::from(Quaternion::default()), Quat::IDENTITY);
        let y = Quaternion::from_yaw(-2.5);
        assert!((y.yaw() + 2.5).abs() < 1e-12 && y.x == 0.0 && y.y == 0.0);
    }
}
