//! `plume_controller`: the in-plume tracking controller. It turns the densest-smoke segment of
//! each frame into a body-frame velocity command (DESIGN §3): lateral (left positive) = −Kh·eh,
//! vertical = Kv·ev, constant forward speed; slow forward on the last estimate while the smoke is
//! lost (the mission supervisor alone decides when it has been lost too long, and ends the run),
//! hover when perception goes quiet.
//!
//! | | name | type | QoS |
//! |---|---|---|---|
//! | in | `smoke/segment` | plume_msgs/SmokeSegment | sensor |
//! | in | `smoke/mask` | sensor_msgs/Image mono8 (checked; the DRL policy's input) | sensor |
//! | out | `controller/cmd_vel` | geometry_msgs/TwistStamped, body FLU, frame `base_link`: per segment, at least `rate_hz` | reliable KL1 |
//! | out | `controller/action` | plume_msgs/ControllerAction, with every command | reliable KL10 |
//! | out | `/diagnostics` | diagnostic_msgs/DiagnosticArray, 1 Hz | reliable |
//! | service | `controller/select` | plume_msgs/SelectController (`pid`; `drl`/`auto` refused: not in this build) | |
//!
//! Parameters ([`params::ControllerParams`], `params/plume_controller.yaml`): `controller`,
//! `rate_hz`, `max_input_age_s`, `mask_side`, `pid.{kh,kv,ki_h,ki_v,kd_h,kd_v,integral_limit,forward_mps}`,
//! `lost.{forward_mps,keep_last_estimate,timeout_s}`, `limits.{forward_mps,lateral_mps,vertical_mps}`,
//! `diagnostics_period_s`.
//!
//! | module | what |
//! |---|---|
//! | [`pid`] | the PID law and speed limits |
//! | [`tracker`] | input checks, smoke-lost and no-input behaviour, the decision at a time, `controller/select` |
//! | [`node`] | the node's handlers: a command per segment, the timer's repeats, diagnostics |
//! | [`params`] | the node's parameters |
//! | [`replay`] | recorded segments and masks (a rosbag2 MCAP file) replayed into the tracker on their own clock |
pub mod node;
pub mod params;
pub mod pid;
pub mod replay;
pub mod tracker;
