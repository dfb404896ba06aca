//! vision_msgs 4.x: Detection2DArray, Detection2D, BoundingBox2D, ObjectHypothesisWithPose.
use serde::{Deserialize, Serialize};

use crate::{geometry_msgs::PoseWithCovariance, std_msgs::Header};

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Point2D {
    pub x: f64,
    pub y: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose2D {
    pub position: Point2D,
    pub theta: f64,
}

/// Box centre and size in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct BoundingBox2D {
    pub center: Pose2D,
    pub size_x: f64,
    pub size_y: f64,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ObjectHypothesis {
    pub class_id: String,
    pub score: f64,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ObjectHypothesisWithPose {
    pub hypothesis: ObjectHypothesis,
    pub pose: PoseWithCovariance,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Detection2D {
    pub header: Header,
    pub results: Vec<ObjectHypothesisWithPose>,
    pub bbox: BoundingBox2D,
    pub id: String,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Detection2DArray {
    pub header: Header,
    pub detections: Vec<Detection2D>,
}

crate::ros_message!(
    Point2D => "vision_msgs/msg/Point2D",
    Pose2D => "vision_msgs/msg/Pose2D",
    BoundingBox2D => "vision_msgs/msg/BoundingBox2D",
    ObjectHypothesis => "vision_msgs/msg/ObjectHypothesis",
    ObjectHypothesisWithPose => "vision_msgs/msg/ObjectHypothesisWithPose",
    Detection2D => "vision_msgs/msg/Detection2D",
    Detection2DArray => "vision_msgs/msg/Detection2DArray",
);
