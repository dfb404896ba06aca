//! Body (FLU, REP 103) to ENU: a rotation about up by the vehicle's ENU yaw.
use plume_interfaces::geometry_msgs::Vector3;

/// `v` (x forward, y left, z up) in ENU (x east, y north, z up) for a vehicle with ENU yaw
/// `yaw_rad` (0 = facing east, counter-clockwise positive). Roll and pitch are left out: the
/// command is a velocity in the level body frame.
pub fn body_to_enu(v: Vector3, yaw_rad: f64) -> Vector3 {
    let (s, c) = yaw_rad.sin_cos();
    Vector3 { x: c * v.x - s * v.y, y: s * v.x + c * v.y, z: v.z }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_2;

    fn close(a: Vector3, b: Vector3) -> bool {
        (a.x - b.x).abs() < 1e-12 && (a.y - b.y).abs() < 1e-12 && (a.z - b.z).abs() < 1e-12
    }

    #[test]
    fn rotation_by_yaw() {
        let fwd_left_up = Vector3 { x: 1.0, y: 0.5, z: 0.2 };
        // Facing east: forward is east, left is north.
        assert!(close(body_to_enu(fwd_left_up, 0.0), Vector3 { x: 1.0, y: 0.5, z: 0.2 }));
        // Facing north: forward is north, left is west.
        assert!(close(body_to_enu(fwd_left_up, FRAC_PI_2), Vector3 { x: -0.5, y: 1.0, z: 0.2 }));
        // Facing south (the simulator's plume blows north; upwind is south): left is east.
        assert!(close(body_to_enu(fwd_left_up, -FRAC_PI_2), Vector3 { x: 0.5, y: -1.0, z: 0.2 }));
    }
}
