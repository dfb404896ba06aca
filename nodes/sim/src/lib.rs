//! `plume_sim`: the simulator that stands in for the paper's Unreal Engine 5 + AirSim + PX4 SITL.
//!
//! The library has no DDS and no sockets in it: plume physics (`plume`, `wind`), the multirotor
//! (`vehicle`), the gimbal camera (`camera`). The node binary wires it to ROS 2 topics and a MAVLink
//! UDP endpoint.

pub mod autopilot;
pub mod camera;
pub mod geo;
pub mod look;
pub mod mavlink_link;
pub mod metrics;
pub mod observer;
pub mod plume;
pub mod render;
pub mod rng;
pub mod vehicle;
pub mod wind;
pub mod world;
