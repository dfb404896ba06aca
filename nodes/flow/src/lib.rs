//! `smoke_flow`: which way the smoke moves, from two top-down frames and the detection box —
//! the descending phase's flow survey measures the wind with it before the drone turns upwind.
//!
//! Method: a grid of points inside the box and in a ring around it is tracked from one frame to
//! the next by pyramidal Lucas–Kanade (3 levels, 15 x 15 windows, forward–backward checked);
//! the vectors are split into two motions (2-medians), the one that holds most of the ring is
//! the ground's (the camera's own drift), and the smoke's flow is the median of the other
//! motion's vectors inside the box, minus the ground's median. Frames are paired `1 / rate_hz`
//! apart (0.1 s), so the smoke moves a few pixels between them.
//!
//! | | name | type | QoS |
//! |---|---|---|---|
//! | in | `camera/image_raw` | sensor_msgs/Image rgb8, bgr8, mono8 (the newest waiting frame) | sensor |
//! | in | `smoke/detections` | vision_msgs/Detection2DArray: the best box scoring `min_box_score` or more | sensor |
//! | in | `camera/camera_info` | sensor_msgs/CameraInfo (fx, fy for m/s) | sensor |
//! | in | `/mavros/global_position/rel_alt`, `compass_hdg` | std_msgs/Float64 (height for m/s, heading for ENU) | sensor |
//! | out | `smoke/flow` | plume_msgs/SmokeFlow, one per frame pair | reliable KL10 |
//! | out | `/diagnostics` | diagnostic_msgs/DiagnosticArray: estimates, skips by reason | reliable |
//!
//! Parameters: [`params::FlowParams`] (`params/smoke_flow.yaml`).
//!
//! | module | what |
//! |---|---|
//! | [`pyramid`] | grey images (from rgb8 / mono8 rows), Gaussian pyramids, Scharr gradients |
//! | [`lk`] | pyramidal Lucas–Kanade with the forward–backward check |
//! | [`separate`] | the smoke's motion apart from the ground's |
//! | [`estimator`] | frames and boxes in, one estimate per pair out (or why not); image → ground and ENU |
//! | [`node`], [`params`] | the node's behaviour (frame admission, boxes, camera model, pose, diagnostics) and parameters |
//! | [`synthetic`] | textures and smoke-over-ground scenes with known motion (tests, benchmark) |
pub mod estimator;
pub mod lk;
pub mod node;
pub mod params;
pub mod pyramid;
pub mod separate;
pub mod synthetic;
