//! The observer image as a ROS map (`nav_msgs/OccupancyGrid`, `sim/plume_map`): what the
//! ground station draws under the trajectory, and what Foxglove's 3D panel shows as a grid.

use super::*;
use plume_interfaces::geometry_msgs::{Point, Pose, Quaternion};
use plume_interfaces::nav_msgs::{MapMetaData, OccupancyGrid};
use plume_interfaces::std_msgs::Header;

/// Map value of a cell at the observer's smoke threshold and above (ROS maps: 0..100).
pub const MAP_SMOKE: i8 = 100;

impl TopDown {
    /// The image as an occupancy grid in the ENU frame of `header`: grid x along the downwind
    /// axis, grid y to its left; the origin is the image's upwind corner on the right of
    /// downwind, so grid cell (0, 0) is row 0 (nearest station) in the last column (farthest
    /// right), and column 0 (farthest left) is the grid's last y. Value = 100·min(1, column
    /// density / `threshold_kgpm2`), rounded: 100 is smoke as the observer counts it, lower
    /// values the fainter smoke around it.
    pub fn occupancy(&self, threshold_kgpm2: f64, header: Header) -> OccupancyGrid {
        let g = self.geom;
        let corner = g.frame.to_enu([g.station0_m, g.cross0_m + g.cols as f64 * g.cell_m]);
        let half_yaw = g.frame.downwind[1].atan2(g.frame.downwind[0]) / 2.0;
        let mut data = vec![0i8; g.len()];
        for i in 0..g.rows {
            for j in 0..g.cols {
                let v = self.column_kgpm2[i * g.cols + j] / threshold_kgpm2;
                // grid x = row (station), grid y = columns from the left, i.e. cols - 1 - j
                data[(g.cols - 1 - j) * g.rows + i] = if v.is_finite() { (v.clamp(0.0, 1.0) * MAP_SMOKE as f64).round() as i8 } else { -1 };
            }
        }
        OccupancyGrid {
            header,
            info: MapMetaData {
                map_load_time: Default::default(),
                resolution: g.cell_m as f32,
                width: g.rows as u32,
                height: g.cols as u32,
                origin: Pose {
                    position: Point { x: corner[0], y: corner[1], z: 0.0 },
                    orientation: Quaternion { x: 0.0, y: 0.0, z: half_yaw.sin(), w: half_yaw.cos() },
                },
            },
            data,
        }
    }
}
