//! `mavlink_bridge`: the MAVROS stand-in (issue 4, in progress). The library holds the pieces with
//! no DDS and no sockets in them, each tested on its own:
//!
//! - `frames`: ENU↔NED, FLU↔FRD and quaternion conversions, and the MAVROS velocity setpoint.
//! - `url`: MAVROS-style connection URLs (`fcu_url`, `gcs_url`).
//! - `modes`: flight-mode names as MAVROS spells them, for ArduCopter and PX4.
//!
//! The node that wires them to ROS 2 topics and services is not written yet.

pub mod frames;
pub mod modes;
pub mod url;
