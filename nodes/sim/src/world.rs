//! The simulated world for in-process use (evaluation, training, the node): wind, plume, vehicle
//! and gimbal camera on one clock, with no DDS and no sockets.

use crate::camera::{CameraParams, CameraPose, Intrinsics};
use crate::plume::{Plume, PlumeError, PlumeParams};
use crate::vehicle::{Target, Vehicle, VehicleParams};
use crate::wind::{WindError, WindModel, WindParams};
use serde::{Deserialize, Serialize};

/// Where the vehicle starts: the paper's tracking runs begin hovering in GUIDED tens of metres
/// downwind of the source, a few metres up, facing upwind.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StartParams {
    /// ENU metres from home; the default is 40 m downwind of the source, 4 m up.
    pub position_m: Vec<f64>,
    /// ENU heading, rad; −π/2 faces south, i.e. upwind of the paper's +y wind.
    pub yaw_rad: f64,
    /// Gimbal pitch at start, degrees (0 forward, −90 down).
    pub gimbal_pitch_deg: f64,
    /// Start airborne, armed and in GUIDED (the paper's procedure); false: disarmed on the ground at `position_m` x, y.
    pub airborne: bool,
}

impl Default for StartParams {
    fn default() -> Self {
        StartParams { position_m: vec![0.0, 40.0, 4.0], yaw_rad: -std::f64::consts::FRAC_PI_2, gimbal_pitch_deg: 0.0, airborne: true }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    #[error(transparent)]
    Wind(#[from] WindError),
    #[error(transparent)]
    Plume(#[from] PlumeError),
    #[error("{0}")]
    Invalid(String),
}

/// Everything that makes a world, as the node's parameter sections give it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct WorldConfig {
    pub wind: WindParams,
    pub plume: PlumeParams,
    pub vehicle: VehicleParams,
    pub camera: CameraParams,
    pub start: StartParams,
    /// Seconds of plume released before t = 0, so the plume is fully developed at the start
    /// (negative: one lifetime).
    pub spin_up_s: f64,
}

/// Plume time step used for the spin-up, s.
const SPIN_UP_DT_S: f64 = 0.1;

#[derive(Debug, Clone)]
pub struct World {
    t_s: f64,
    wind: WindModel,
    plume: Plume,
    vehicle: Vehicle,
    camera: CameraParams,
    intrinsics: Intrinsics,
}

impl World {
    pub fn new(c: &WorldConfig, seed: u64) -> Result<World, WorldError> {
        let wind = WindModel::new(&c.wind)?;
        let mut plume = Plume::new(&c.plume, seed)?;
        c.vehicle.validate().map_err(WorldError::Invalid)?;
        c.camera.validate().map_err(WorldError::Invalid)?;
        let s = &c.start;
        if s.position_m.len() != 3 || !s.position_m.iter().all(|v| v.is_finite()) || !s.yaw_rad.is_finite() {
            return Err(WorldError::Invalid(format!("start.position_m must be 3 finite values and start.yaw_rad finite, got {:?}, {}", s.position_m, s.yaw_rad)));
        }
        if !(-90.0..=0.0).contains(&s.gimbal_pitch_deg) {
            return Err(WorldError::Invalid(format!("start.gimbal_pitch_deg must be within [-90, 0], got {}", s.gimbal_pitch_deg)));
        }
        let spin_up = if c.spin_up_s < 0.0 { c.plume.lifetime_s } else { c.spin_up_s };
        let steps = (spin_up / SPIN_UP_DT_S).round() as usize;
        for i in 0..steps {
            let t = -spin_up + i as f64 * SPIN_UP_DT_S;
            plume.step(SPIN_UP_DT_S, wind.velocity(t));
        }
        let z = if s.airborne { s.position_m[2].max(0.0) } else { 0.0 };
        let mut vehicle = Vehicle::new(&c.vehicle, [s.position_m[0], s.position_m[1], z], s.yaw_rad);
        vehicle.set_gimbal_pitch(s.gimbal_pitch_deg);
        vehicle.teleport([s.position_m[0], s.position_m[1], z], s.yaw_rad);
        let intrinsics = c.camera.intrinsics();
        Ok(World { t_s: 0.0, wind, plume, vehicle, camera: c.camera.clone(), intrinsics })
    }

    /// Advance everything by `dt_s`.
    pub fn step(&mut self, dt_s: f64) {
        let w = self.wind.velocity(self.t_s);
        self.plume.step(dt_s, w);
        self.vehicle.step(dt_s);
        self.t_s += dt_s;
    }

    /// Advance the plume by `dt_s` and the vehicle in sub-steps of at most `max_vehicle_dt_s`
    /// (the vehicle's dynamics need a finer step than the plume's).
    pub fn step_substeps(&mut self, dt_s: f64, max_vehicle_dt_s: f64) {
        let w = self.wind.velocity(self.t_s);
        self.plume.step(dt_s, w);
        let n = (dt_s / max_vehicle_dt_s).ceil().max(1.0) as usize;
        for _ in 0..n {
            self.vehicle.step(dt_s / n as f64);
        }
        self.t_s += dt_s;
    }

    pub fn time_s(&self) -> f64 {
        self.t_s
    }
    pub fn wind(&self) -> &WindModel {
        &self.wind
    }
    /// Scenario wind plus the plume's meander now, m/s.
    pub fn wind_now(&self) -> [f64; 3] {
        let w = self.wind.velocity(self.t_s);
        let m = self.plume.meander();
        [w[0] + m[0], w[1] + m[1], w[2] + m[2]]
    }
    pub fn plume(&self) -> &Plume {
        &self.plume
    }
    pub fn vehicle(&self) -> &Vehicle {
        &self.vehicle
    }
    pub fn vehicle_mut(&mut self) -> &mut Vehicle {
        &mut self.vehicle
    }
    pub fn set_target(&mut self, t: Target) {
        self.vehicle.set_target(t);
    }
    pub fn camera_params(&self) -> &CameraParams {
        &self.camera
    }
    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }
    pub fn camera_pose(&self) -> CameraPose {
        CameraPose::of_vehicle(self.vehicle.state(), &self.camera.offset_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wind::scenario;

    fn config(name: &str) -> WorldConfig {
        WorldConfig { wind: scenario(name).unwrap(), spin_up_s: -1.0, ..WorldConfig::default() }
    }

    /// Crosswind mean position of the puffs between `y0` and `y1` downwind.
    fn axis_x(w: &World, y0: f64, y1: f64) -> f64 {
        let sel: Vec<f64> = w.plume().puffs().iter().filter(|p| p.pos[1] >= y0 && p.pos[1] < y1).map(|p| p.pos[0]).collect();
        sel.iter().sum::<f64>() / sel.len() as f64
    }

    #[test]
    fn spin_up_fills_the_plume_and_the_vehicle_hovers() {
        let mut w = World::new(&config("S"), 5).unwrap();
        assert_eq!(w.plume().puffs().len(), 500);
        let far = w.plume().puffs().iter().map(|p| p.pos[1]).fold(0.0, f64::max);
        assert!(far > 180.0 && far < 260.0, "plume length {far}");
        for _ in 0..100 {
            w.step(0.01);
        }
        let s = w.vehicle().state();
        assert!((s.pos[2] - 4.0).abs() < 1e-6 && (s.pos[1] - 40.0).abs() < 1e-6);
    }

    #[test]
    fn steady_plume_mean_axis_runs_along_y() {
        // averaged over 3000 s, the S plume's axis is straight along +y (x ≈ 0)
        let mut w = World::new(&config("S"), 9).unwrap();
        let mut sum = [0.0; 3];
        let n = 600;
        for _ in 0..n {
            for _ in 0..50 {
                w.step(0.1);
            }
            for (k, (a, b)) in [(20.0, 40.0), (60.0, 80.0), (100.0, 120.0)].into_iter().enumerate() {
                sum[k] += axis_x(&w, a, b) / n as f64;
            }
        }
        for (k, x) in sum.iter().enumerate() {
            assert!(x.abs() < 2.5, "band {k}: mean axis at x = {x:.2}");
        }
    }

    #[test]
    fn unsteady_plumes_meander_at_the_scenario_frequency() {
        // The crosswind position of the plume 30 m downwind follows the wind's sinusoid:
        // count its zero crossings over 400 s (UL: 0.01 Hz → 8, UH: 0.02 Hz → 16).
        for (name, f_hz) in [("UL", 0.01), ("UH", 0.02)] {
            let mut c = config(name);
            c.plume.meander.sigma_mps = vec![0.0; 3];
            let mut w = World::new(&c, 2).unwrap();
            let mut xs = vec![];
            for _ in 0..400 {
                for _ in 0..10 {
                    w.step(0.1);
                }
                xs.push(axis_x(&w, 25.0, 35.0));
            }
            let mean = xs.iter().sum::<f64>() / xs.len() as f64;
            let crossings = xs.windows(2).filter(|p| (p[0] - mean).signum() != (p[1] - mean).signum()).count();
            let expected = (2.0 * f_hz * 400.0) as usize;
            assert!(crossings.abs_diff(expected) <= 1, "{name}: {crossings} crossings, expected {expected}");
            let amp = xs.iter().map(|x| (x - mean).abs()).fold(0.0, f64::max);
            assert!(amp > 2.0, "{name}: amplitude {amp:.2} m");
        }
    }

    #[test]
    fn bad_config_is_named() {
        let mut c = config("S");
        c.start.gimbal_pitch_deg = 10.0;
        assert_eq!(World::new(&c, 1).unwrap_err().to_string(), "start.gimbal_pitch_deg must be within [-90, 0], got 10");
        let mut c = config("S");
        c.plume.sigma0_m = -1.0;
        assert_eq!(World::new(&c, 1).unwrap_err().to_string(), "plume.sigma0_m must be > 0, got [-1.0]");
    }
}
