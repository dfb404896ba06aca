//! nav_msgs: MapMetaData, OccupancyGrid (the simulator's top-down plume map, `sim/plume_map`).
use serde::{Deserialize, Serialize};

use crate::{builtin_interfaces::Time, geometry_msgs::Pose, std_msgs::Header};

#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct MapMetaData {
    pub map_load_time: Time,
    /// m per cell
    pub resolution: f32,
    /// cells
    pub width: u32,
    pub height: u32,
    /// Pose of the corner of cell (0, 0) farthest from the others, in the header's frame.
    pub origin: Pose,
}

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct OccupancyGrid {
    pub header: Header,
    pub info: MapMetaData,
    /// Row-major from cell (0, 0), x fastest: `width × height` values.
    pub data: Vec<i8>,
}

crate::ros_message!(
    MapMetaData => "nav_msgs/msg/MapMetaData",
    OccupancyGrid => "nav_msgs/msg/OccupancyGrid",
);
