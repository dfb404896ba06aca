//! The simulated world for in-process use (evaluation, training, the node): wind, plume, vehicle
//! and gimbal camera on one clock, with no DDS and no sockets.

use crate::camera::{CameraParams, CameraPose, Intrinsics};
use crate::observer::AxisFrame;
use crate::plume::{Plume, PlumeError, PlumeParams};
use crate::rng::Rng;
use crate::vehicle::{Target, Vehicle, VehicleParams};
use crate::wind::{WindError, WindModel, WindParams};
use serde::{Deserialize, Serialize};

/// Where the vehicle starts: the paper's tracking runs begin hovering in GUIDED tens of metres
/// downwind of the source, a few metres up, facing upwind. With `random` the start is drawn from
/// the world's seed instead (DESIGN §3's evaluation procedure): a downwind distance uniform in
/// `downwind_m`, placed on the plume's instantaneous centre line at that distance at t = 0 plus a
/// crosswind offset uniform in ±`crosswind_offset_m`, a height uniform in `height_m`, and a heading
/// uniform within ±`heading_error_deg` of upwind (the mean wind's horizontal direction).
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
    /// Draw the start from the seed (the ranges below) instead of `position_m` / `yaw_rad`.
    pub random: bool,
    /// Range of the drawn distance downwind of the source, m.
    pub downwind_m: Vec<f64>,
    /// Largest drawn crosswind offset from the plume's instantaneous centre line, m.
    pub crosswind_offset_m: f64,
    /// Range of the drawn height above home, m.
    pub height_m: Vec<f64>,
    /// Largest drawn heading error from upwind, degrees.
    pub heading_error_deg: f64,
    /// `in_plume`: the draw from the ranges above (DESIGN §3's tracking starts). `above`: the full mission's
    /// start high above the plume — `above_height_m` up, a point on the plume's centre line
    /// `downwind_m` from the source moved up to `above_offset_m` in any direction, any heading,
    /// the gimbal straight down.
    pub mode: String,
    pub above_height_m: Vec<f64>,
    pub above_offset_m: f64,
}

/// DESIGN §3's evaluation starts: 30–70 m downwind, 2–6 m up, within ±15° of upwind; ±1 m about
/// the centre line keeps the start inside the dense core (about 2.6 m to each side 40 m downwind).
impl Default for StartParams {
    fn default() -> Self {
        StartParams {
            position_m: vec![0.0, 40.0, 4.0],
            yaw_rad: -std::f64::consts::FRAC_PI_2,
            gimbal_pitch_deg: 0.0,
            airborne: true,
            random: false,
            downwind_m: vec![30.0, 70.0],
            crosswind_offset_m: 1.0,
            height_m: vec![2.0, 6.0],
            heading_error_deg: 15.0,
            mode: "in_plume".into(),
            above_height_m: vec![30.0, 60.0],
            above_offset_m: 40.0,
        }
    }
}

/// Seed stream of the drawn start, apart from the plume's.
const START_STREAM: u64 = 0x5354_4152;

/// A drawn start: where, and which way the vehicle faces.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DrawnStart {
    pub position_m: [f64; 3],
    pub yaw_rad: f64,
    pub downwind_m: f64,
    /// Offset from the plume's instantaneous centre line, m (right of downwind positive).
    pub crosswind_offset_m: f64,
    pub heading_error_deg: f64,
}

impl StartParams {
    fn check_range(name: &str, r: &[f64], min: f64) -> Result<(), WorldError> {
        if r.len() == 2 && r.iter().all(|v| v.is_finite()) && r[0] >= min && r[1] >= r[0] {
            Ok(())
        } else {
            Err(WorldError::Invalid(format!("start.{name} must be [low, high] with {min} <= low <= high, got {r:?}")))
        }
    }

    pub fn validate(&self) -> Result<(), WorldError> {
        if self.position_m.len() != 3 || !self.position_m.iter().all(|v| v.is_finite()) || !self.yaw_rad.is_finite() {
            return Err(WorldError::Invalid(format!(
                "start.position_m must be 3 finite values and start.yaw_rad finite, got {:?}, {}",
                self.position_m, self.yaw_rad
            )));
        }
        if !(-90.0..=0.0).contains(&self.gimbal_pitch_deg) {
            return Err(WorldError::Invalid(format!("start.gimbal_pitch_deg must be within [-90, 0], got {}", self.gimbal_pitch_deg)));
        }
        Self::check_range("downwind_m", &self.downwind_m, 0.0)?;
        Self::check_range("height_m", &self.height_m, 0.0)?;
        Self::check_range("above_height_m", &self.above_height_m, 0.0)?;
        if !matches!(self.mode.as_str(), "in_plume" | "above") {
            return Err(WorldError::Invalid(format!("start.mode must be in_plume or above, got '{}'", self.mode)));
        }
        if !(self.above_offset_m.is_finite() && self.above_offset_m >= 0.0) {
            return Err(WorldError::Invalid(format!("start.above_offset_m must be finite and >= 0, got {}", self.above_offset_m)));
        }
        for (name, v) in [("crosswind_offset_m", self.crosswind_offset_m), ("heading_error_deg", self.heading_error_deg)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(WorldError::Invalid(format!("start.{name} must be finite and >= 0, got {v}")));
            }
        }
        Ok(())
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
    drawn: Option<DrawnStart>,
}

/// Crosswind offset (right of downwind positive) of the plume's puff centres within ±5 m of `down`
/// metres downwind of `src` along `dir`: the instantaneous centre line there (0 when no puff is).
pub fn crosswind_centre(plume: &Plume, src: [f64; 3], dir: [f64; 2], down: f64) -> f64 {
    let (mut s, mut n) = (0.0, 0.0);
    for p in plume.puffs() {
        let rx = p.pos[0] - src[0];
        let ry = p.pos[1] - src[1];
        let along = rx * dir[0] + ry * dir[1];
        if (along - down).abs() < 5.0 {
            s += rx * dir[1] - ry * dir[0];
            n += 1.0;
        }
    }
    if n > 0.0 {
        s / n
    } else {
        0.0
    }
}

/// The start `s` draws for `seed` on the spun-up `plume` under `mean_wind_mps` (`StartParams` docs).
pub fn draw_start(s: &StartParams, plume: &Plume, mean_wind_mps: [f64; 3], seed: u64) -> DrawnStart {
    if s.mode == "above" {
        return draw_start_above(s, plume, mean_wind_mps, seed);
    }
    let mut rng = Rng::derive(seed, START_STREAM);
    let down = rng.range(s.downwind_m[0], s.downwind_m[1]);
    let off = rng.range(-s.crosswind_offset_m, s.crosswind_offset_m);
    let height = rng.range(s.height_m[0], s.height_m[1]);
    let err_deg = rng.range(-s.heading_error_deg, s.heading_error_deg);
    let frame = AxisFrame::from_wind(plume.source(), mean_wind_mps);
    let centre = crosswind_centre(plume, plume.source(), frame.downwind, down);
    let xy = frame.to_enu([down, centre + off]);
    let upwind = (-frame.downwind[1]).atan2(-frame.downwind[0]);
    DrawnStart {
        position_m: [xy[0], xy[1], height],
        yaw_rad: crate::vehicle::wrap_pi(upwind + err_deg.to_radians()),
        downwind_m: down,
        crosswind_offset_m: off,
        heading_error_deg: err_deg,
    }
}

/// The full mission's start (`start.mode: above`): the offset uniform over the disc of
/// `above_offset_m`, the heading uniform; `heading_error_deg` is the heading's difference from
/// upwind, `crosswind_offset_m` the offset across the wind from the centre line.
fn draw_start_above(s: &StartParams, plume: &Plume, mean_wind_mps: [f64; 3], seed: u64) -> DrawnStart {
    let mut rng = Rng::derive(seed, START_STREAM);
    let down = rng.range(s.downwind_m[0], s.downwind_m[1]);
    let height = rng.range(s.above_height_m[0], s.above_height_m[1]);
    let r = s.above_offset_m * rng.uniform().sqrt();
    let bearing = rng.range(-std::f64::consts::PI, std::f64::consts::PI);
    let yaw = rng.range(-std::f64::consts::PI, std::f64::consts::PI);
    let frame = AxisFrame::from_wind(plume.source(), mean_wind_mps);
    let centre = crosswind_centre(plume, plume.source(), frame.downwind, down);
    let (d_down, d_cross) = (r * bearing.cos(), r * bearing.sin());
    let xy = frame.to_enu([down + d_down, centre + d_cross]);
    let upwind = (-frame.downwind[1]).atan2(-frame.downwind[0]);
    DrawnStart {
        position_m: [xy[0], xy[1], height],
        yaw_rad: yaw,
        downwind_m: down + d_down,
        crosswind_offset_m: d_cross,
        heading_error_deg: crate::vehicle::wrap_pi(yaw - upwind).to_degrees(),
    }
}

impl World {
    pub fn new(c: &WorldConfig, seed: u64) -> Result<World, WorldError> {
        let wind = WindModel::new(&c.wind)?;
        let mut plume = Plume::new(&c.plume, seed)?;
        c.vehicle.validate().map_err(WorldError::Invalid)?;
        c.camera.validate().map_err(WorldError::Invalid)?;
        let s = &c.start;
        s.validate()?;
        let spin_up = if c.spin_up_s < 0.0 { c.plume.lifetime_s } else { c.spin_up_s };
        let steps = (spin_up / SPIN_UP_DT_S).round() as usize;
        for i in 0..steps {
            let t = -spin_up + i as f64 * SPIN_UP_DT_S;
            plume.step(SPIN_UP_DT_S, wind.velocity(t));
        }
        let drawn = s.random.then(|| draw_start(s, &plume, wind.mean_velocity(), seed));
        let (pos, yaw) = match drawn {
            Some(d) => (d.position_m, d.yaw_rad),
            None => ([s.position_m[0], s.position_m[1], s.position_m[2]], s.yaw_rad),
        };
        let z = if s.airborne { pos[2].max(0.0) } else { 0.0 };
        let mut vehicle = Vehicle::new(&c.vehicle, [pos[0], pos[1], z], yaw);
        vehicle.set_gimbal_pitch(if s.random && s.mode == "above" { -90.0 } else { s.gimbal_pitch_deg });
        vehicle.teleport([pos[0], pos[1], z], yaw);
        let intrinsics = c.camera.intrinsics();
        let mut world = World { t_s: 0.0, wind, plume, vehicle, camera: c.camera.clone(), intrinsics, drawn };
        // a vehicle that has been hovering: its velocity loop holds it against the wind already
        world.vehicle.set_wind(world.wind_now());
        world.vehicle.settle_in_wind();
        Ok(world)
    }

    /// The drawn start, when `start.random` asked for one.
    pub fn drawn_start(&self) -> Option<DrawnStart> {
        self.drawn
    }

    /// Advance everything by `dt_s`.
    pub fn step(&mut self, dt_s: f64) {
        let w = self.wind.velocity(self.t_s);
        self.vehicle.set_wind(self.wind_now());
        self.plume.step(dt_s, w);
        self.vehicle.step(dt_s);
        self.t_s += dt_s;
    }

    /// Advance the plume by `dt_s` and the vehicle in sub-steps of at most `max_vehicle_dt_s`
    /// (the vehicle's dynamics need a finer step than the plume's).
    pub fn step_substeps(&mut self, dt_s: f64, max_vehicle_dt_s: f64) {
        let w = self.wind.velocity(self.t_s);
        self.vehicle.set_wind(self.wind_now());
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
    /// Flow ground truth now: which way the smoke travels (`wind_now`, shared by every puff).
    pub fn flow_truth(&self) -> FlowTruth {
        let w = self.wind_now();
        FlowTruth { enu_rad: w[1].atan2(w[0]), image_rad: self.camera_pose().image_direction_rad(w) }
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

/// Which way the smoke travels, as `sim/ground_truth` publishes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlowTruth {
    /// ENU heading of the horizontal motion, radians from east, CCW.
    pub enu_rad: f64,
    /// Direction in the gimbal camera's image at its centre, `atan2(-v, u)` (as `SmokeFlow.direction_image_rad`).
    pub image_rad: f64,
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
    fn the_start_above_the_plume_is_drawn_within_its_ranges_with_the_gimbal_down() {
        let mut c = config("UH");
        c.start = StartParams { random: true, mode: "above".into(), ..StartParams::default() };
        let (mut headings, mut offsets) = (Vec::new(), Vec::new());
        for seed in 1..=40 {
            let w = World::new(&c, seed).unwrap();
            let d = w.drawn_start().unwrap();
            let v = w.vehicle().state();
            assert!((30.0..=60.0).contains(&v.pos[2]) && v.pos[2] == d.position_m[2], "{seed}: height {}", v.pos[2]);
            assert_eq!(w.vehicle().gimbal_target_deg(), -90.0);
            // within the disc of 40 m about a centre-line point 30-70 m downwind
            assert!(d.crosswind_offset_m.abs() <= 40.0 && (-10.0..=110.0).contains(&d.downwind_m), "{d:?}");
            let frame = AxisFrame::from_wind(w.plume().source(), w.wind().mean_velocity());
            let point = frame.to_enu([d.downwind_m, 0.0]);
            assert!((point[1] - d.position_m[1]).abs() < 1e-9, "downwind is +y in UH: {d:?}");
            assert!(crate::vehicle::wrap_pi(d.yaw_rad - v.yaw).abs() < 1e-9);
            headings.push(d.yaw_rad);
            offsets.push(d.crosswind_offset_m);
            assert_eq!(World::new(&c, seed).unwrap().drawn_start(), Some(d), "{seed}: the same seed, the same start");
        }
        // any heading, offsets either side
        assert!(headings.iter().any(|h| *h > 2.0) && headings.iter().any(|h| *h < -2.0) && headings.iter().any(|h| h.abs() < 1.0), "{headings:?}");
        assert!(offsets.iter().any(|o| *o > 10.0) && offsets.iter().any(|o| *o < -10.0), "{offsets:?}");
    }

    #[test]
    fn the_flow_truth_is_the_way_the_smoke_in_view_moves_in_the_image() {
        let k = crate::camera::CameraParams::default().intrinsics();
        for (name, seed) in [("S", 1), ("UH", 2), ("U3D", 3)] {
            let mut c = config(name);
            c.start = StartParams { random: true, mode: "above".into(), ..StartParams::default() };
            let mut w = World::new(&c, seed).unwrap();
            for _ in 0..40 {
                w.step(0.05);
            }
            // the mean image motion of the puffs in view over one step, each puff found again by its age
            let pose = w.camera_pose();
            let in_view = |p: &crate::plume::Puff| pose.project(&k, p.pos).filter(|(u, v, _)| (0.0..640.0).contains(u) && (0.0..480.0).contains(v));
            let before: Vec<(f64, (f64, f64, f64))> = w.plume().puffs().iter().filter_map(|p| in_view(p).map(|x| (p.age_s, x))).collect();
            let truth = w.flow_truth();
            w.step(0.05);
            let (mut du, mut dv, mut n) = (0.0, 0.0, 0);
            for p in w.plume().puffs() {
                if let (Some((u1, v1, _)), Some((_, (u0, v0, _)))) = (pose.project(&k, p.pos), before.iter().find(|(a, _)| (a + 0.05 - p.age_s).abs() < 1e-6)) {
                    (du, dv, n) = (du + u1 - u0, dv + v1 - v0, n + 1);
                }
            }
            assert!(n > 20, "{name}: {n} puffs in view");
            let seen = (-dv).atan2(du);
            assert!(crate::vehicle::wrap_pi(seen - truth.image_rad).abs() < 5f64.to_radians(), "{name}: seen {seen:.3}, truth {truth:?}");
            let wn = w.wind_now();
            assert!(crate::vehicle::wrap_pi(truth.enu_rad - wn[1].atan2(wn[0])).abs() < 0.05, "{name}: {truth:?}");
        }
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
        // settled in the wind at the start; the meander's gusts move it by centimetres
        assert!((s.pos[2] - 4.0).abs() < 1e-6 && (s.pos[1] - 40.0).abs() < 0.05 && s.pos[0].abs() < 0.05, "{:?}", s.pos);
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
