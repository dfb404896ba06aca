//! `mavlink_bridge`: the MAVROS stand-in. MAVROS's topic and service names, types and
//! conventions over MAVLink to an ArduPilot or PX4 flight controller; docs/nodes.md has the full
//! reference (every topic, service and parameter).
//!
//! | interface | type | QoS | direction |
//! |---|---|---|---|
//! | `/mavros/state` | mavros_msgs/State | LATCHED | out, per FCU heartbeat; `connected: false` after `conn.timeout` |
//! | `/mavros/extended_state` | mavros_msgs/ExtendedState | LATCHED | out |
//! | `/mavros/battery` | sensor_msgs/BatteryState | SENSOR | out |
//! | `/mavros/statustext/recv` | mavros_msgs/StatusText | RELIABLE | out |
//! | `/mavros/local_position/pose`, `velocity_local` | PoseStamped, TwistStamped (ENU, `map`) | SENSOR | out |
//! | `/mavros/global_position/global`, `rel_alt`, `compass_hdg` | NavSatFix, Float64, Float64 | SENSOR | out |
//! | `/mavros/imu/data` | sensor_msgs/Imu (`base_link`) | SENSOR | out |
//! | `/mavros/mount_control/orientation` | geometry_msgs/QuaternionStamped | SENSOR | out |
//! | `/mavros/setpoint_velocity/cmd_vel`, `cmd_vel_unstamped` | TwistStamped, Twist | SENSOR | in → SET_POSITION_TARGET_LOCAL_NED 0x5C7 |
//! | `/mavros/mount_control/command` | mavros_msgs/MountControl | RELIABLE | in → DO_MOUNT_CONTROL / GIMBAL_MANAGER_SET_PITCHYAW |
//! | `/mavros/set_mode`, `cmd/arming`, `cmd/takeoff`, `cmd/land`, `cmd/command` | SetMode, CommandBool, CommandTOL, CommandLong | services | COMMAND_LONG, ack awaited |
//! | `/diagnostics` | diagnostic_msgs/DiagnosticArray | RELIABLE | out, 1 Hz |
//!
//! Parameters (`params::BridgeParams`, all in `params/mavlink_bridge.yaml`): `fcu_url`,
//! `gcs_url`, own and target ids, `mavlink_version`, `conn.*`, `cmd.*`,
//! `setpoint_velocity.mav_frame`, `safety.*`, frame ids, `mount.*`, `signing.*`,
//! `diagnostics.period_s`.
//!
//! The library holds each concern with no DDS in it, tested on its own:
//!
//! - `bridge`: the node's behaviour over the concerns below — FCU frame routing, GCS relaying,
//!   the service-request cache and ack routing, the guided decision from mode numbers, setpoints
//!   written on arrival and streamed — tested on scripted streams.
//! - `commands`: the MAVROS `command` plugin and set_mode as a pending-COMMAND_LONG tracker.
//! - `frames`: the MAVROS velocity setpoint and the telemetry conversions (the frames themselves: `plume_frames`).
//! - `guard`: the setpoint guard ([`guard::SetpointGuard`], parameters `safety.*`), the safety layer
//!   beyond MAVROS — its watchdog (zero once in GUIDED/OFFBOARD when setpoints stop, then silence),
//!   hard velocity limits (DESIGN §3), rejection of NaN/absurd setpoints, counters.
//! - `link`: the FCU / GCS link from a URL (UDP, TCP client and server, serial), signing,
//!   version policy, counters — the only module with sockets.
//! - `modes`: flight-mode names as MAVROS spells them, for ArduCopter and PX4.
//! - `mount`: MountControl → the gimbal command.
//! - `params`: the node's parameters and the checked configuration built from them.
//! - `system`: the MAVROS `sys_status` concern — `/mavros/state` per FCU heartbeat, the
//!   connection timeout, `extended_state`, `battery`, `statustext/recv`, the companion heartbeat.
//! - `telemetry`: LOCAL_POSITION_NED, ATTITUDE*, *IMU, GLOBAL_POSITION_INT, MOUNT_ORIENTATION →
//!   MAVROS topics.
//! - `url`: MAVROS-style connection URLs (`fcu_url`, `gcs_url`).
//!
//! The binary (`src/main.rs`) wires `bridge` to the link and to ROS 2 on the runtime's executor.

pub mod bridge;
pub mod commands;
pub mod frames;
pub mod guard;
pub mod link;
pub mod modes;
pub mod mount;
pub mod params;
pub mod system;
pub mod telemetry;
pub mod url;
