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

impl Detection2D {
    /// One hypothesis (`class_id`, `score`) in the box of corners `x0, y0, x1, y1`, pixels.
    pub fn from_corners(header: Header, class_id: String, score: f64, corners: [f64; 4]) -> Detection2D {
        let [x0, y0, x1, y1] = corners;
        Detection2D {
            header,
            results: vec![ObjectHypothesisWithPose { hypothesis: ObjectHypothesis { class_id, score }, ..Default::default() }],
            bbox: BoundingBox2D {
                center: Pose2D { position: Point2D { x: 0.5 * (x0 + x1), y: 0.5 * (y0 + y1) }, theta: 0.0 },
                size_x: x1 - x0,
                size_y: y1 - y0,
            },
            id: String::new(),
        }
    }

    /// The best score among its hypotheses (0 without any).
    pub fn score(&self) -> f64 {
        self.results.iter().map(|r| r.hypothesis.score).fold(0.0, f64::max)
    }

    /// Its box has a finite centre and a finite, positive size.
    pub fn has_box(&self) -> bool {
        let b = &self.bbox;
        [b.center.position.x, b.center.position.y, b.size_x, b.size_y].iter().all(|v| v.is_finite()) && b.size_x > 0.0 && b.size_y > 0.0
    }
}

impl Detection2DArray {
    /// The best-scoring detection of at least `min_score` with a usable box (`has_box`): the plume
    /// box `smoke_flow` measures in and `mission_supervisor` descends on.
    pub fn best(&self, min_score: f64) -> Option<&Detection2D> {
        self.detections.iter().filter(|d| d.score() >= min_score && d.has_box()).max_by(|a, b| a.score().total_cmp(&b.score()))
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_best_usable_detection_and_boxes_from_corners() {
        let d = |score: f64, corners: [f64; 4]| Detection2D::from_corners(Header::default(), "0".into(), score, corners);
        let a = d(0.5, [0.0, 0.0, 10.0, 20.0]);
        assert_eq!((a.bbox.center.position.x, a.bbox.center.position.y, a.bbox.size_x, a.bbox.size_y), (5.0, 10.0, 10.0, 20.0));
        assert_eq!(a.score(), 0.5);
        let arr = Detection2DArray {
            header: Header::default(),
            detections: vec![a.clone(), d(0.9, [f64::NAN, 0.0, 1.0, 1.0]), d(0.8, [5.0, 5.0, 5.0, 9.0]), d(0.7, [1.0, 1.0, 3.0, 3.0])],
        };
        assert_eq!(arr.best(0.4).map(Detection2D::score), Some(0.7), "the NaN box and the empty one are not usable");
        assert_eq!(arr.best(0.75), None);
        assert_eq!(Detection2D::default().score(), 0.0);
    }
}
