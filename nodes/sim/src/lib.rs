//! `plume_sim`: the simulator that stands in for the paper's Unreal Engine 5 + AirSim + PX4 SITL
//! (docs/simulator.md).
//!
//! The library has no DDS in it: plume physics (`wind`, `plume`), the multirotor (`vehicle`,
//! `geo`), the gimbal camera and renderer (`camera`, `appearance`, `render`), the autopilot (`autopilot`,
//! and `mavlink_link`, its UDP endpoint), the observers and Table 1 metrics (`observer`, `photo`,
//! `metrics`), all on one clock in `world`; `pace` keeps it in step with wall time; `env` is the in-plume tracking task as a gymnasium-style
//! environment (`mask_noise`: perception's errors given to its masks) and `sim` the node's loop body. The binary (`main.rs`) wires `sim` to ROS 2.
//!
//! | interface | type | QoS | direction |
//! |---|---|---|---|
//! | `camera/image_raw` | sensor_msgs/Image rgb8 640x480 | sensor | out, 30 Hz |
//! | `camera/camera_info` | sensor_msgs/CameraInfo | sensor | out, with each image |
//! | `sim/ground_truth` | plume_msgs/SimGroundTruth | reliable | out, 10 Hz |
//! | `sim/metrics` | plume_msgs/TrackingMetrics | reliable | out, 10 Hz |
//! | `sim/plume_map` | nav_msgs/OccupancyGrid (the observer image) | reliable, KeepLast 1 | out, 1 Hz |
//! | `/clock` | rosgraph_msgs/Clock | clock | out, each physics step, when `clock.publish` |
//! | `supervisor/state` | plume_msgs/MissionState | latched | in, with `run.score_from` (scoring from TRACKING) |
//! | `/diagnostics` | diagnostic_msgs/DiagnosticArray | reliable | out, 1 Hz |
//! | MAVLink 2 over UDP, `mavlink.bind` | ArduCopter / PX4 autopilot | | in/out |
//!
//! Parameters: `params::SimParams` (every one, with defaults and comments, in `params/sim.yaml`;
//! the table is in docs/nodes.md).

// `!(x > 0.0)` is how this crate rejects NaN along with the out-of-range values: the lint's
// `partial_cmp` rewrite would hide that. Index loops over several same-length arrays (RGB
// channels, vector components) read clearer than zipped iterators in the renderer and vehicle.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

pub mod appearance;
pub mod autopilot;
pub mod camera;
pub mod env;
pub mod geo;
pub mod mask_noise;
pub mod mavlink_link;
pub mod metrics;
pub mod observer;
pub mod pace;
pub mod params;
pub mod photo;
pub mod plume;
pub mod render;
pub mod rng;
pub mod sim;
pub mod vehicle;
pub mod wind;
pub mod world;
