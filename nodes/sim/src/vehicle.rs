//! A multirotor that tracks a velocity (or position) target the way ArduCopter's position
//! controller does at the level that matters here: a first-order velocity lag, acceleration and
//! speed limits, a yaw-rate lag and limit, ground contact, and a 2-axis stabilised gimbal.
//!
//! Frame: local ENU metres from home; yaw is the ENU heading (radians from east, counter-clockwise),
//! as MAVROS reports it. Roll and pitch are derived from the acceleration (a multirotor tilts to
//! accelerate); the gimbal keeps the camera level in roll and at its commanded pitch.
//!
//! | parameter | default | source |
//! |---|---|---|
//! | `velocity_tau_s` | 0.4 | closed-loop velocity response of a tuned ~2 kg quad (PSC_VELXY_P ≈ 2–3 with filtering) |
//! | `accel_xy_mps2` | 2.5 | ArduCopter WPNAV_ACCEL default 250 cm/s² |
//! | `accel_z_mps2` | 2.5 | ArduCopter PILOT_ACCEL_Z default 250 cm/s² |
//! | `speed_xy_max_mps` | 10 | ArduCopter WPNAV_SPEED default 1000 cm/s |
//! | `climb_max_mps` | 2.5 | ArduCopter WPNAV_SPEED_UP default 250 cm/s |
//! | `descent_max_mps` | 1.5 | ArduCopter WPNAV_SPEED_DN default 150 cm/s |
//! | `yaw_rate_max_radps` | 1.57 | ArduCopter ATC_RATE_Y_MAX-like 90 °/s |
//! | `yaw_tau_s` | 0.25 | yaw-rate loop response |
//! | `land_speed_mps` | 0.5 | ArduCopter LAND_SPEED default 50 cm/s |
//! | `gimbal_rate_dps` | 90 | a hobby 2-axis brushless gimbal slews about 90 °/s |

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleParams {
    pub velocity_tau_s: f64,
    pub accel_xy_mps2: f64,
    pub accel_z_mps2: f64,
    pub speed_xy_max_mps: f64,
    pub climb_max_mps: f64,
    pub descent_max_mps: f64,
    pub yaw_rate_max_radps: f64,
    pub yaw_tau_s: f64,
    pub land_speed_mps: f64,
    pub gimbal_rate_dps: f64,
    /// Gain of the position hold / go-to loop, 1/s (ArduCopter PSC_POSXY_P default 1).
    pub position_gain_ps: f64,
}

impl Default for VehicleParams {
    fn default() -> Self {
        VehicleParams {
            velocity_tau_s: 0.4,
            accel_xy_mps2: 2.5,
            accel_z_mps2: 2.5,
            speed_xy_max_mps: 10.0,
            climb_max_mps: 2.5,
            descent_max_mps: 1.5,
            yaw_rate_max_radps: 1.57,
            yaw_tau_s: 0.25,
            land_speed_mps: 0.5,
            gimbal_rate_dps: 90.0,
            position_gain_ps: 1.0,
        }
    }
}

impl VehicleParams {
    pub fn validate(&self) -> Result<(), String> {
        let all = [
            ("velocity_tau_s", self.velocity_tau_s),
            ("accel_xy_mps2", self.accel_xy_mps2),
            ("accel_z_mps2", self.accel_z_mps2),
            ("speed_xy_max_mps", self.speed_xy_max_mps),
            ("climb_max_mps", self.climb_max_mps),
            ("descent_max_mps", self.descent_max_mps),
            ("yaw_rate_max_radps", self.yaw_rate_max_radps),
            ("yaw_tau_s", self.yaw_tau_s),
            ("land_speed_mps", self.land_speed_mps),
            ("gimbal_rate_dps", self.gimbal_rate_dps),
            ("position_gain_ps", self.position_gain_ps),
        ];
        for (name, v) in all {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("vehicle.{name} must be a finite number > 0, got {v}"));
            }
        }
        Ok(())
    }
}

/// What the flight controller asks the airframe to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Target {
    /// Motors off (disarmed); the vehicle rests on the ground or falls to it.
    Idle,
    /// Hold this position and heading (LOITER, BRAKE, GUIDED without a fresh target).
    Hold { pos: [f64; 3], yaw: f64 },
    /// Track an ENU velocity; `yaw_rate` (rad/s, ENU, CCW positive) or hold `yaw`.
    Velocity { vel: [f64; 3], yaw_rate: Option<f64>, yaw: f64 },
    /// Fly to a position at up to `speed` m/s, then hold it (takeoff, RTL legs).
    Position { pos: [f64; 3], yaw: f64, speed: f64 },
    /// Descend at the land speed to the ground, holding horizontal position.
    Land { xy: [f64; 2], yaw: f64 },
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleState {
    /// ENU m from home.
    pub pos: [f64; 3],
    /// ENU m/s.
    pub vel: [f64; 3],
    /// ENU m/s².
    pub acc: [f64; 3],
    /// ENU heading, rad in (−π, π].
    pub yaw: f64,
    pub yaw_rate: f64,
    /// Body attitude from the acceleration, rad (aerospace convention: roll right, pitch nose up positive).
    pub roll: f64,
    pub pitch: f64,
    pub on_ground: bool,
    /// Gimbal pitch, degrees: 0 forward, −90 straight down.
    pub gimbal_pitch_deg: f64,
}

const GRAVITY: f64 = 9.806_65;

pub fn wrap_pi(a: f64) -> f64 {
    let mut a = a % std::f64::consts::TAU;
    if a > std::f64::consts::PI {
        a -= std::f64::consts::TAU;
    } else if a <= -std::f64::consts::PI {
        a += std::f64::consts::TAU;
    }
    a
}

fn clamp_norm2(v: [f64; 2], max: f64) -> [f64; 2] {
    let n = (v[0] * v[0] + v[1] * v[1]).sqrt();
    if n > max {
        [v[0] * max / n, v[1] * max / n]
    } else {
        v
    }
}

#[derive(Debug, Clone)]
pub struct Vehicle {
    p: VehicleParams,
    s: VehicleState,
    target: Target,
    gimbal_target_deg: f64,
}

impl Vehicle {
    pub fn new(p: &VehicleParams, pos: [f64; 3], yaw: f64) -> Vehicle {
        let on_ground = pos[2] <= 0.0;
        let pos = [pos[0], pos[1], pos[2].max(0.0)];
        Vehicle {
            p: p.clone(),
            s: VehicleState { pos, vel: [0.0; 3], acc: [0.0; 3], yaw: wrap_pi(yaw), yaw_rate: 0.0, roll: 0.0, pitch: 0.0, on_ground, gimbal_pitch_deg: 0.0 },
            target: if on_ground { Target::Idle } else { Target::Hold { pos, yaw } },
            gimbal_target_deg: 0.0,
        }
    }

    pub fn state(&self) -> &VehicleState {
        &self.s
    }
    pub fn target(&self) -> Target {
        self.target
    }
    pub fn params(&self) -> &VehicleParams {
        &self.p
    }
    pub fn set_target(&mut self, t: Target) {
        self.target = t;
    }
    /// Command the gimbal pitch, degrees, clamped to [−90, 0].
    pub fn set_gimbal_pitch(&mut self, deg: f64) {
        if deg.is_finite() {
            self.gimbal_target_deg = deg.clamp(-90.0, 0.0);
        }
    }
    pub fn gimbal_target_deg(&self) -> f64 {
        self.gimbal_target_deg
    }
    /// Place the vehicle (tests, episode resets).
    pub fn teleport(&mut self, pos: [f64; 3], yaw: f64) {
        *self = Vehicle { gimbal_target_deg: self.gimbal_target_deg, ..Vehicle::new(&self.p, pos, yaw) };
        self.s.gimbal_pitch_deg = self.gimbal_target_deg;
    }

    pub fn step(&mut self, dt: f64) {
        if !(dt > 0.0) {
            return;
        }
        let p = &self.p;
        let s = &mut self.s;
        // The velocity this step wants, and the yaw rate.
        let (mut want, yaw_rate_cmd) = match self.target {
            Target::Idle => ([0.0, 0.0, if s.on_ground { 0.0 } else { -p.descent_max_mps }], 0.0),
            Target::Hold { pos, yaw } => (pos_loop(p, s, pos, p.speed_xy_max_mps), yaw_loop(p, s.yaw, yaw)),
            Target::Position { pos, yaw, speed } => (pos_loop(p, s, pos, speed), yaw_loop(p, s.yaw, yaw)),
            Target::Velocity { vel, yaw_rate, yaw } => (vel, yaw_rate.unwrap_or_else(|| yaw_loop(p, s.yaw, yaw))),
            Target::Land { xy, yaw } => {
                let h = pos_loop(p, s, [xy[0], xy[1], s.pos[2]], p.speed_xy_max_mps);
                ([h[0], h[1], -p.land_speed_mps], yaw_loop(p, s.yaw, yaw))
            }
        };
        let h = clamp_norm2([want[0], want[1]], p.speed_xy_max_mps);
        want = [h[0], h[1], want[2].clamp(-p.descent_max_mps, p.climb_max_mps)];
        if matches!(self.target, Target::Idle) && s.on_ground {
            want = [0.0; 3];
        }
        // First-order lag with acceleration limits.
        let mut a = [0.0; 3];
        for i in 0..3 {
            a[i] = (want[i] - s.vel[i]) / p.velocity_tau_s.max(dt);
        }
        let axy = clamp_norm2([a[0], a[1]], p.accel_xy_mps2);
        a = [axy[0], axy[1], a[2].clamp(-p.accel_z_mps2, p.accel_z_mps2)];
        if matches!(self.target, Target::Idle) && !s.on_ground {
            a = [0.0, 0.0, -GRAVITY];
        }
        for i in 0..3 {
            s.vel[i] += a[i] * dt;
            s.pos[i] += s.vel[i] * dt;
        }
        s.acc = a;
        // Ground contact: nothing goes below z = 0; touching it stops vertical and horizontal motion
        // unless the vehicle is climbing away.
        if s.pos[2] <= 0.0 {
            s.pos[2] = 0.0;
            if s.vel[2] <= 0.0 {
                s.vel = [0.0; 3];
                s.acc = [0.0; 3];
            }
        }
        s.on_ground = s.pos[2] <= 1e-3 && s.vel[2] <= 0.0;
        // Yaw rate lag and limit.
        let rate_cmd = yaw_rate_cmd.clamp(-p.yaw_rate_max_radps, p.yaw_rate_max_radps);
        let rate_cmd = if s.on_ground { 0.0 } else { rate_cmd };
        s.yaw_rate += (rate_cmd - s.yaw_rate) * (dt / p.yaw_tau_s).min(1.0);
        s.yaw = wrap_pi(s.yaw + s.yaw_rate * dt);
        // Tilt from acceleration, in the body frame (forward along yaw, right 90° clockwise of it).
        let (sy, cy) = s.yaw.sin_cos();
        let a_fwd = s.acc[0] * cy + s.acc[1] * sy;
        let a_right = s.acc[0] * sy - s.acc[1] * cy;
        s.pitch = -(a_fwd / GRAVITY).atan();
        s.roll = (a_right / GRAVITY).atan();
        // Gimbal slew.
        let step = p.gimbal_rate_dps * dt;
        let d = self.gimbal_target_deg - s.gimbal_pitch_deg;
        s.gimbal_pitch_deg += d.clamp(-step, step);
    }
}

fn pos_loop(p: &VehicleParams, s: &VehicleState, target: [f64; 3], speed: f64) -> [f64; 3] {
    let k = p.position_gain_ps;
    let h = clamp_norm2([(target[0] - s.pos[0]) * k, (target[1] - s.pos[1]) * k], speed.min(p.speed_xy_max_mps));
    [h[0], h[1], (target[2] - s.pos[2]) * k]
}

fn yaw_loop(p: &VehicleParams, yaw: f64, target: f64) -> f64 {
    (wrap_pi(target - yaw) * 2.0).clamp(-p.yaw_rate_max_radps, p.yaw_rate_max_radps)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(v: &mut Vehicle, seconds: f64) {
        for _ in 0..(seconds / 0.01).round() as usize {
            v.step(0.01);
        }
    }

    #[test]
    fn tracks_velocity_with_lag_and_accel_limit() {
        let mut v = Vehicle::new(&VehicleParams::default(), [0.0, 0.0, 10.0], 0.0);
        v.set_target(Target::Velocity { vel: [2.0, 0.0, 0.0], yaw_rate: None, yaw: 0.0 });
        v.step(0.01);
        // never faster than the acceleration limit
        assert!(v.state().vel[0] <= 2.5 * 0.01 + 1e-12);
        run(&mut v, 0.2);
        assert!(v.state().vel[0] < 1.0, "lags: {}", v.state().vel[0]);
        run(&mut v, 3.0);
        assert!((v.state().vel[0] - 2.0).abs() < 0.01);
        assert!(v.state().pitch < 0.0 || v.state().acc[0].abs() < 1e-3);
        assert!((v.state().pos[2] - 10.0).abs() < 1e-6);
    }

    #[test]
    fn climb_and_speed_limits() {
        let mut v = Vehicle::new(&VehicleParams::default(), [0.0, 0.0, 10.0], 0.0);
        v.set_target(Target::Velocity { vel: [30.0, 0.0, 9.0], yaw_rate: Some(5.0), yaw: 0.0 });
        run(&mut v, 10.0);
        let s = v.state();
        assert!((s.vel[0] - 10.0).abs() < 1e-6 && (s.vel[2] - 2.5).abs() < 1e-6);
        assert!((s.yaw_rate - 1.57).abs() < 1e-6);
    }

    #[test]
    fn ground_contact_and_land() {
        let mut v = Vehicle::new(&VehicleParams::default(), [0.0, 0.0, 2.0], 0.0);
        v.set_target(Target::Velocity { vel: [0.0, 0.0, -1.5], yaw_rate: None, yaw: 0.0 });
        run(&mut v, 5.0);
        assert_eq!(v.state().pos[2], 0.0);
        assert!(v.state().on_ground);
        let mut v = Vehicle::new(&VehicleParams::default(), [3.0, 4.0, 5.0], 1.0);
        v.set_target(Target::Land { xy: [3.0, 4.0], yaw: 1.0 });
        run(&mut v, 9.0);
        assert!(!v.state().on_ground);
        run(&mut v, 3.0);
        assert!(v.state().on_ground);
        assert!((v.state().pos[0] - 3.0).abs() < 0.01);
    }

    #[test]
    fn position_target_and_gimbal() {
        let mut v = Vehicle::new(&VehicleParams::default(), [0.0, 0.0, 0.0], 0.0);
        assert!(v.state().on_ground);
        v.set_target(Target::Position { pos: [0.0, 0.0, 5.0], yaw: 0.5, speed: 2.0 });
        v.set_gimbal_pitch(-120.0);
        run(&mut v, 0.5);
        assert!(v.state().gimbal_pitch_deg > -46.0);
        run(&mut v, 15.0);
        assert!((v.state().pos[2] - 5.0).abs() < 0.05);
        assert!((v.state().yaw - 0.5).abs() < 0.01);
        assert_eq!(v.state().gimbal_pitch_deg, -90.0);
    }
}
