//! `plume_controller`: the in-plume tracking controllers. The PID turns the densest-smoke segment
//! of each frame into a body-frame velocity command (DESIGN §3): lateral (left positive) = −Kh·eh,
//! vertical = Kv·ev, constant forward speed. The DRL controller runs the PPO policy
//! (`models/ppo_policy.onnx`, ONNX Runtime) on the last few `smoke/mask`s, reduced to its input by
//! the training environment's own function, at 10 Hz, and flies the chosen action's velocity.
//! `auto` switches between them by how unsteady the plume looks (the error eh, and how fast the
//! drone must move sideways to stay in it). Both go slow forward while the
//! smoke is lost (the mission supervisor alone decides when it has been lost too long, and ends
//! the run) and hover when perception goes quiet.
//!
//! | | name | type | QoS |
//! |---|---|---|---|
//! | in | `smoke/segment` | plume_msgs/SmokeSegment (the PID's input, and `auto`'s signal) | sensor |
//! | in | `smoke/mask` | sensor_msgs/Image mono8 `mask_side` square (the policy's input; checked) | sensor |
//! | out | `controller/cmd_vel` | geometry_msgs/TwistStamped, body FLU, frame `base_link`: per segment (PID) or decision (DRL), at least `rate_hz` | reliable KL1 |
//! | out | `controller/action` | plume_msgs/ControllerAction, with every command: active controller, mode, action and its probabilities, inference time, switch reason | reliable KL10 |
//! | out | `/diagnostics` | diagnostic_msgs/DiagnosticArray, 1 Hz | reliable |
//! | service | `controller/select` | plume_msgs/SelectController (`pid`, `drl`, `auto`; `drl`/`auto` need the policy) | |
//!
//! Parameters ([`params::ControllerParams`], `params/plume_controller.yaml`): `controller`,
//! `rate_hz`, `max_input_age_s`, `mask_side`, `pid.{kh,kv,ki_h,ki_v,kd_h,kd_v,integral_limit,forward_mps}`,
//! `lost.{forward_mps,keep_last_estimate}`, `limits.{forward_mps,lateral_mps,vertical_mps}`,
//! `drl.{model,rate_hz,sample,seed,forward_mps,lateral_mps,hard_factor,lateral_max_mps,vertical_mps,min_area_fraction}`,
//! `auto.{window_s,drl_above,pid_below,min_dwell_s,lateral_window_s,pid_below_lateral_mps}`, `switch_blend_s`, `onnxruntime.library`,
//! `diagnostics_period_s`.
//!
//! | module | what |
//! |---|---|
//! | [`pid`] | the PID law and speed limits |
//! | [`tracker`] | input checks, the PID's smoke-lost and no-input behaviour, its decision at a time |
//! | [`drl`] | the policy's observation (reduced masks, frame stack), its action choice and velocity |
//! | [`policy`] | the PPO policy file on ONNX Runtime |
//! | [`switching`] | `pid`/`drl`/`auto`, the unsteadiness signal, the lateral motion, the hysteresis, the bumpless ramp |
//! | [`node`] | the node's handlers: commands per segment or decision, the timers' repeats, `controller/select`, diagnostics |
//! | [`params`] | the node's parameters |
//! | [`replay`] | recorded segments and masks (a rosbag2 MCAP file) replayed into the tracker on their own clock |
pub mod drl;
pub mod node;
pub mod params;
pub mod pid;
pub mod policy;
pub mod replay;
pub mod switching;
pub mod tracker;
