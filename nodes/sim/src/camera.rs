//! Pinhole camera on the gimbal: intrinsics, pose, pixel rays and projection.
//!
//! Optical frame as ROS (REP 103 `_optical`): x right, y down, z forward. The default intrinsics are
//! 640x480 with fx = fy = 417 px (the authors' observer camera), a horizontal field of view of
//! 2·atan(320/417) = 75.0°.

use crate::vehicle::VehicleState;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Intrinsics {
    /// The same field of view at another resolution (masks, training observations).
    pub fn scaled(&self, width: u32, height: u32) -> Intrinsics {
        let sx = width as f64 / self.width as f64;
        let sy = height as f64 / self.height as f64;
        Intrinsics { width, height, fx: self.fx * sx, fy: self.fy * sy, cx: self.cx * sx, cy: self.cy * sy }
    }
    pub fn hfov_deg(&self) -> f64 {
        2.0 * (self.width as f64 / (2.0 * self.fx)).atan().to_degrees()
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraParams {
    pub width: i64,
    pub height: i64,
    pub fx_px: f64,
    pub fy_px: f64,
    pub rate_hz: f64,
    /// Camera position relative to the vehicle centre, body FLU metres (gimbal under the nose).
    pub offset_m: Vec<f64>,
}

impl Default for CameraParams {
    fn default() -> Self {
        CameraParams { width: 640, height: 480, fx_px: 417.0, fy_px: 417.0, rate_hz: 30.0, offset_m: vec![0.1, 0.0, -0.1] }
    }
}

impl CameraParams {
    pub fn validate(&self) -> Result<(), String> {
        if !(16..=4096).contains(&self.width) || !(16..=4096).contains(&self.height) {
            return Err(format!("camera.width/height must be within 16..4096, got {}x{}", self.width, self.height));
        }
        if !(self.fx_px > 1.0 && self.fy_px > 1.0 && self.fx_px.is_finite() && self.fy_px.is_finite()) {
            return Err(format!("camera.fx_px/fy_px must be finite and > 1, got {} / {}", self.fx_px, self.fy_px));
        }
        if !(self.rate_hz > 0.0 && self.rate_hz <= 240.0) {
            return Err(format!("camera.rate_hz must be in (0, 240], got {}", self.rate_hz));
        }
        if self.offset_m.len() != 3 || !self.offset_m.iter().all(|v| v.is_finite()) {
            return Err(format!("camera.offset_m must be 3 finite values [forward, left, up], got {:?}", self.offset_m));
        }
        Ok(())
    }
    pub fn intrinsics(&self) -> Intrinsics {
        Intrinsics {
            width: self.width as u32,
            height: self.height as u32,
            fx: self.fx_px,
            fy: self.fy_px,
            cx: self.width as f64 / 2.0,
            cy: self.height as f64 / 2.0,
        }
    }
}

/// Camera position and axes in the world (ENU).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraPose {
    pub pos: [f64; 3],
    /// Optical z (viewing direction).
    pub forward: [f64; 3],
    /// Optical x (image right).
    pub right: [f64; 3],
    /// Optical y (image down).
    pub down: [f64; 3],
}

impl CameraPose {
    /// Looking along ENU heading `yaw` (rad from east, CCW) tilted by `pitch_deg` (0 forward, −90 down);
    /// stabilised, so no roll.
    pub fn looking(pos: [f64; 3], yaw: f64, pitch_deg: f64) -> CameraPose {
        let p = pitch_deg.to_radians();
        let (sy, cy) = yaw.sin_cos();
        let (sp, cp) = p.sin_cos();
        let forward = [cp * cy, cp * sy, sp];
        let right = [sy, -cy, 0.0];
        let down = cross(forward, right);
        CameraPose { pos, forward, right, down }
    }

    /// The gimbal camera of a vehicle.
    pub fn of_vehicle(s: &VehicleState, offset_flu: &[f64]) -> CameraPose {
        let (sy, cy) = s.yaw.sin_cos();
        let (f, l, u) = (offset_flu[0], offset_flu[1], offset_flu[2]);
        let pos = [s.pos[0] + f * cy - l * sy, s.pos[1] + f * sy + l * cy, s.pos[2] + u];
        CameraPose::looking(pos, s.yaw, s.gimbal_pitch_deg)
    }

    /// Unnormalised world direction of pixel coordinate (u, v) (pixel centres at +0.5).
    pub fn ray(&self, k: &Intrinsics, u: f64, v: f64) -> [f64; 3] {
        let x = (u - k.cx) / k.fx;
        let y = (v - k.cy) / k.fy;
        [0, 1, 2].map(|i| self.forward[i] + x * self.right[i] + y * self.down[i])
    }

    /// Pixel coordinates and depth (along the optical axis) of a world point in front of the camera.
    pub fn project(&self, k: &Intrinsics, p: [f64; 3]) -> Option<(f64, f64, f64)> {
        let r = [p[0] - self.pos[0], p[1] - self.pos[1], p[2] - self.pos[2]];
        let z = dot(r, self.forward);
        if z <= 1e-6 {
            return None;
        }
        Some((k.cx + k.fx * dot(r, self.right) / z, k.cy + k.fy * dot(r, self.down) / z, z))
    }

    /// The direction in which a world point moving with velocity `v` moves in the image at the
    /// principal point, `atan2(-v_down, v_right)`: radians counter-clockwise from the image's right, as
    /// `plume_msgs/SmokeFlow.direction_image_rad` gives it. Motion along the optical axis does not
    /// move that point, so only `v`'s part across the view counts (square pixels).
    pub fn image_direction_rad(&self, v: [f64; 3]) -> f64 {
        (-dot(v, self.down)).atan2(dot(v, self.right))
    }
}

pub fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

pub fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_fov_is_75_degrees() {
        let k = CameraParams::default().intrinsics();
        assert!((k.hfov_deg() - 75.0).abs() < 0.05);
        assert!((k.scaled(64, 64).fx - 41.7).abs() < 1e-9);
    }

    #[test]
    fn axes_and_projection() {
        // Facing north (yaw 90°), level: image right is east, image down is world down.
        let c = CameraPose::looking([0.0, 0.0, 5.0], std::f64::consts::FRAC_PI_2, 0.0);
        for (a, b) in c.right.iter().zip([1.0, 0.0, 0.0]) {
            assert!((a - b).abs() < 1e-12);
        }
        for (a, b) in c.down.iter().zip([0.0, 0.0, -1.0]) {
            assert!((a - b).abs() < 1e-12);
        }
        let k = CameraParams::default().intrinsics();
        let (u, v, z) = c.project(&k, [1.0, 10.0, 4.0]).unwrap();
        assert!((u - (320.0 + 41.7)).abs() < 1e-9 && (v - (240.0 + 41.7)).abs() < 1e-9 && (z - 10.0).abs() < 1e-12);
        assert!(c.project(&k, [0.0, -1.0, 5.0]).is_none());
        // Looking straight down: the top of the image is the heading.
        let d = CameraPose::looking([0.0, 0.0, 20.0], std::f64::consts::FRAC_PI_2, -90.0);
        let (_, v, _) = d.project(&k, [0.0, 5.0, 0.0]).unwrap();
        assert!(v < 240.0);
        // A pixel's ray goes through the point that projects there.
        let r = c.ray(&k, u, v);
        let p = [0, 1, 2].map(|i| c.pos[i] + r[i] * 10.0);
        let (u2, v2, _) = c.project(&k, p).unwrap();
        assert!((u2 - u).abs() < 1e-9 && (v2 - v).abs() < 1e-9);
    }

    #[test]
    fn image_direction_is_where_a_moving_point_goes() {
        use std::f64::consts::{FRAC_PI_2, PI};
        let k = CameraParams::default().intrinsics();
        // Looking down, heading south: northward motion goes to the image's bottom, eastward to its left.
        let c = CameraPose::looking([3.0, -2.0, 40.0], -FRAC_PI_2, -90.0);
        assert!((c.image_direction_rad([0.0, 4.5, 0.0]) + FRAC_PI_2).abs() < 1e-12);
        assert!((c.image_direction_rad([1.0, 0.0, 0.3]).abs() - PI).abs() < 1e-12);
        // At any pose and velocity, the point on the optical axis moves that way over a short step.
        for (yaw, pitch, v) in [(0.3, -90.0, [1.0, 2.0, 0.0]), (2.5, -60.0, [-3.0, 0.5, 0.2]), (-1.2, -45.0, [0.4, -1.5, -0.3])] {
            let c = CameraPose::looking([5.0, 7.0, 30.0], yaw, pitch);
            let p = [0, 1, 2].map(|i| c.pos[i] + 25.0 * c.forward[i]);
            let (u0, v0, _) = c.project(&k, p).unwrap();
            let (u1, v1, _) = c.project(&k, [0, 1, 2].map(|i| p[i] + 1e-4 * v[i])).unwrap();
            assert!(((v0 - v1).atan2(u1 - u0) - c.image_direction_rad(v)).abs() < 1e-6);
        }
    }
}
