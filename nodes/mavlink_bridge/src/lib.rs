//! `mavlink_bridge`: the MAVROS stand-in (issue 4, in progress). The library holds the pieces with
//! no DDS and no sockets in them, each tested on its own:
//!
//! - `commands`: the MAVROS `command` plugin and set_mode as a pending-COMMAND_LONG tracker.
//! - `frames`: ENU↔NED, FLU↔FRD and quaternion conversions, and the MAVROS velocity setpoint.
//! - `url`: MAVROS-style connection URLs (`fcu_url`, `gcs_url`).
//! - `modes`: flight-mode names as MAVROS spells them, for ArduCopter and PX4.
//! - `system`: the MAVROS `sys_status` concern — `/mavros/state` per FCU heartbeat, the
//!   connection timeout, `extended_state`, `battery`, `statustext/recv`, the companion heartbeat.
//! - `watchdog`: the safety layer beyond MAVROS — setpoint watchdog (zero once in GUIDED/OFFBOARD, then
//!   silence), hard velocity limits (DESIGN §3), rejection of NaN/absurd setpoints, counters.
//!
//! The node that wires them to ROS 2 topics and services is not written yet.

pub mod commands;
pub mod frames;
pub mod link;
pub mod modes;
pub mod mount;
pub mod params;
pub mod system;
pub mod telemetry;
pub mod url;
pub mod watchdog;
