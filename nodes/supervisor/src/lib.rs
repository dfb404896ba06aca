//! `mission_supervisor`: the mission state machine, its failsafes, and the only node that
//! commands the vehicle. In the in-plume phase it forwards `controller/cmd_vel` (body FLU),
//! rotated to ENU by the vehicle's yaw, on `/mavros/setpoint_velocity/cmd_vel` as each command
//! arrives (repeated at 20 Hz when none comes) — only
//! while the vehicle is in a guided mode with the link up; it holds (zero velocity) when
//! perception or the link go quiet, and ends the run when smoke is lost for 2 s. While it waits
//! for the handover it streams zero-velocity setpoints, without which PX4 refuses OFFBOARD.
//! With `mission: full` a handover high above the plume starts the descending phase first:
//! SEARCH (gimbal down, an outward spiral until a box), FLOW_SURVEY (hover, `smoke/flow` until
//! its mean direction is stable), ALIGN_UPWIND (yaw against the flow), DESCEND (steering over the
//! box, waiting above it while the point below is off its middle), REACQUIRE (climb toward where
//! the box was last seen when it is lost), then TRACKING with the gimbal
//! forward; perception's mode is switched through its `set_parameters` (docs/mission_states.md).
//!
//! | | name | type | QoS |
//! |---|---|---|---|
//! | in | `/mavros/state` | mavros_msgs/State | latched |
//! | in | `/mavros/local_position/pose` | geometry_msgs/PoseStamped (ENU, home at the origin) | sensor |
//! | in | `smoke/segment` | plume_msgs/SmokeSegment | sensor |
//! | in | `controller/cmd_vel` | geometry_msgs/TwistStamped (body FLU) | reliable KL1 |
//! | in | `controller/action` | plume_msgs/ControllerAction (the controller's name) | reliable |
//! | in | `smoke/detections` | vision_msgs/Detection2DArray (`mission: full`) | sensor |
//! | in | `camera/camera_info` | sensor_msgs/CameraInfo: the image size (`mission: full`) | sensor |
//! | in | `smoke/flow` | plume_msgs/SmokeFlow (`mission: full`) | reliable |
//! | out | `/mavros/setpoint_velocity/cmd_vel` | geometry_msgs/TwistStamped (ENU, frame `map`), per command, at least `rate_hz` while commanding | sensor |
//! | out | `/mavros/mount_control/command` | mavros_msgs/MountControl, on entering tracking (forward) and search (down) | reliable |
//! | out | `supervisor/state` | plume_msgs/MissionState, on change and every `state_period_s` | latched |
//! | out | `/diagnostics` | diagnostic_msgs/DiagnosticArray, 1 Hz | reliable |
//! | service | `supervisor/start`, `supervisor/abort` | std_srvs/Trigger | |
//! | client | `<perception.node>/set_parameters` | rcl_interfaces/SetParameters: perception's `mode` (`mission: full`) | |
//!
//! Parameters ([`params::SupervisorParams`], `params/mission_supervisor.yaml`): `autostart`,
//! `rate_hz`, `duration_s`, `guided_modes`, `hold_stream_while_waiting`, `perception_timeout_s`, `link_timeout_s`,
//! `hold_timeout_s`, `smoke_lost_timeout_s`, `min_height_m`, `min_height_margin_m`, `climb_mps`,
//! `geofence_radius_m`, `tracking_gimbal_pitch_deg`, `max_horizontal_mps`, `max_vertical_mps`,
//! `state_period_s`, `diagnostics_period_s`, `mission`, `perception.*`, `search.*`, `survey.*`,
//! `align.*`, `descend.*`, `reacquire.*`.
//!
//! | module | what |
//! |---|---|
//! | [`descent`] | the descending phase: the plume box, the search spiral, the flow survey, the yaw to upwind, the descent law |
//! | [`machine`] | states, events in priority order, the transition table |
//! | [`supervisor`] | inputs, the events that hold, the step, the setpoint, `supervisor/state` |
//! | [`node`] | the node's handlers: a command forwarded on arrival, the timer's steps and repeats |
//! | [`params`] | the node's parameters |
pub mod descent;
pub mod machine;
pub mod node;
pub mod params;
pub mod supervisor;
