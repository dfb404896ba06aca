//! The node runtime every plumetrack node is built on.
//!
//! | module | what |
//! |---|---|
//! | [`args`] | the ROS 2 command line (`--ros-args -r/-p/--params-file/--log-level ...`) |
//! | [`params`] | parameter values, ROS 2 parameter files, typed per-node parameter structs |
//! | [`param_services`] | the logic of the six rcl_interfaces parameter services |
//! | [`executor`] | [`Executor`]: the event loop every node runs on (readiness, timers, diagnostics, shutdown) |
//! | [`node`] | [`RosNode`]: the DDS node with services, `/parameter_events`, `/rosout`, sim time, shutdown |
//! | [`qos`], [`names`] | QoS presets; every topic and service name of the graph with its QoS |
//! | [`clock`] | wall, sim (`/clock`) and mock clocks |
//! | [`diagnostics`] | `/diagnostics` rate monitor and builders |
//! | [`logging`] | console and `/rosout` logging |
pub mod args;
pub mod clock;
pub mod diagnostics;
pub mod executor;
pub mod logging;
pub mod names;
pub mod node;
pub mod param_services;
pub mod params;
pub mod qos;

pub use executor::{Ctx, Delivery, Executor, TimeBase, TimerId};
pub use node::{publish, run_main, RosNode};
pub use params::{NodeParams, ParamSpec};
pub use ros2_client::Publisher;
