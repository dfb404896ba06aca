//! The node runtime every plumetrack node is built on.
pub mod args;
pub mod params;
