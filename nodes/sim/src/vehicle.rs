//! A multirotor that tracks a velocity (or position) target the way ArduCopter's position
//! controller does at the level that matters here, in a wind that pushes it: the velocity target
//! shaped by the acceleration limit (its rate of change is the feed-forward acceleration), a PID on
//! the velocity error (ArduCopter's `PSC_VELXY_*`; P only vertically, `PSC_VELZ_P`), the commanded
//! acceleration limited by the lean angle, linear aerodynamic drag on the air-relative velocity, a
//! yaw-rate lag and limit, ground contact, and a 2-axis stabilised gimbal.
//!
//! Horizontally, with the wind `w` and drag coefficient `k`:
//! `dv/dt = a_ff + Kp·e + Ki·∫e + Kd·ė − k·(v − w)`, `e = v_target − v`, `|a| ≤ g·tan(lean_max)`.
//! The autopilot does not know the wind: the drag is rejected by the I term, so a gust is a
//! transient velocity error. Linearised about hover, a wind step `Δw` gives
//! `(1 + Kd)·ë + (Kp + k)·ė + Ki·e = −k·Δẇ`: with the defaults (Kp 2, Ki 1, Kd 0.5, k 0.4) the
//! roots are −0.80 ± 0.16i /s, so a 2 m/s gust gives a peak error of ≈ 0.3 m/s that decays with a
//! time constant of ≈ 1.25 s (tested). The I term starts settled in the wind at the start (a
//! vehicle that has been hovering), and is kept across target changes, as ArduCopter keeps it.
//!
//! Frame: local ENU metres from home; yaw is the ENU heading (radians from east, counter-clockwise),
//! as MAVROS reports it. Roll and pitch are derived from the acceleration (a multirotor tilts to
//! accelerate); the gimbal keeps the camera level in roll and at its commanded pitch.
//!
//! | parameter | default | source |
//! |---|---|---|
//! | `velocity_tau_s` | 0.5 | 1 / PSC_VELXY_P: ArduCopter's default horizontal velocity P gain 2.0 (AC_PosControl.h `POSCONTROL_VEL_XY_P`) |
//! | `velocity_i_ps2` | 1.0 | PSC_VELXY_I default 1.0 (`POSCONTROL_VEL_XY_I`) |
//! | `velocity_d` | 0.5 | PSC_VELXY_D default 0.5 (`POSCONTROL_VEL_XY_D`), on the error's rate filtered at `velocity_d_filter_hz` |
//! | `velocity_d_filter_hz` | 5 | PSC_VELXY_FLTD default 5 Hz |
//! | `velocity_imax_mps2` | 10 | PSC_VELXY_IMAX default 1000 cm/s² |
//! | `velocity_z_p_ps` | 5 | PSC_VELZ_P default 5.0 (`POSCONTROL_VEL_Z_P`) |
//! | `lean_max_deg` | 30 | ArduCopter ANGLE_MAX default 3000 cdeg: the horizontal acceleration the airframe can make is g·tan(30°) = 5.7 m/s² |
//! | `drag_xy_ps` | 0.4 | linear rotor drag per unit mass, 1/s: 0.39–0.54 identified on a 0.75 kg quadrotor (Faessler, Franchi, Scaramuzza, "Differential flatness of quadrotor dynamics subject to rotor drag", RA-L 2018); a 4.5 m/s wind then needs 1.8 m/s² (10° of lean) to hold position |
//! | `drag_z_ps` | 0.0 | drag along the thrust axis, 1/s: negligible in the same identification (d_z ≈ 0), so vertical wind does not move the vehicle |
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
    /// 1 / horizontal velocity P gain, s.
    pub velocity_tau_s: f64,
    /// Horizontal velocity I gain, 1/s².
    pub velocity_i_ps2: f64,
    /// Horizontal velocity D gain (s/s: acceleration per rate of velocity error).
    pub velocity_d: f64,
    pub velocity_d_filter_hz: f64,
    /// Bound on the I term's acceleration, m/s².
    pub velocity_imax_mps2: f64,
    /// Vertical velocity P gain, 1/s.
    pub velocity_z_p_ps: f64,
    pub lean_max_deg: f64,
    /// Linear drag on the air-relative velocity per unit mass, 1/s.
    pub drag_xy_ps: f64,
    pub drag_z_ps: f64,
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
            velocity_tau_s: 0.5,
            velocity_i_ps2: 1.0,
            velocity_d: 0.5,
            velocity_d_filter_hz: 5.0,
            velocity_imax_mps2: 10.0,
            velocity_z_p_ps: 5.0,
            lean_max_deg: 30.0,
            drag_xy_ps: 0.4,
            drag_z_ps: 0.0,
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
            ("velocity_d_filter_hz", self.velocity_d_filter_hz),
            ("velocity_z_p_ps", self.velocity_z_p_ps),
        ];
        for (name, v) in all {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("vehicle.{name} must be a finite number > 0, got {v}"));
            }
        }
        for (name, v) in [
            ("velocity_i_ps2", self.velocity_i_ps2),
            ("velocity_d", self.velocity_d),
            ("velocity_imax_mps2", self.velocity_imax_mps2),
            ("drag_xy_ps", self.drag_xy_ps),
            ("drag_z_ps", self.drag_z_ps),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("vehicle.{name} must be a finite number >= 0, got {v}"));
            }
        }
        if !(self.lean_max_deg > 0.0 && self.lean_max_deg < 80.0) {
            return Err(format!("vehicle.lean_max_deg must be within (0, 80), got {}", self.lean_max_deg));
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
    /// The wind at the vehicle, ENU m/s (`set_wind`).
    wind: [f64; 3],
    /// The velocity target after acceleration shaping, ENU m/s.
    shaped: [f64; 3],
    /// The horizontal I term, m/s² (the autopilot's estimate of what holds it against the drag).
    i_term: [f64; 2],
    /// Filtered rate of the horizontal velocity error, and the last error.
    d_rate: [f64; 2],
    last_err: Option<[f64; 2]>,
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
            wind: [0.0; 3],
            shaped: [0.0; 3],
            i_term: [0.0; 2],
            d_rate: [0.0; 2],
            last_err: None,
        }
    }

    /// The wind at the vehicle from now on, ENU m/s (non-finite values are ignored).
    pub fn set_wind(&mut self, w: [f64; 3]) {
        if w.iter().all(|v| v.is_finite()) {
            self.wind = w;
        }
    }

    /// Settle the I term for hovering in the current wind, as after a long hover (the start).
    pub fn settle_in_wind(&mut self) {
        let k = self.p.drag_xy_ps;
        let i = [-k * self.wind[0], -k * self.wind[1]];
        let lim = self.p.velocity_imax_mps2;
        self.i_term = clamp_norm2(i, lim);
    }

    /// The horizontal I term, m/s².
    pub fn i_term(&self) -> [f64; 2] {
        self.i_term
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
    /// Keeps the gimbal target, the wind and the I term (the airframe is the same, only moved).
    pub fn teleport(&mut self, pos: [f64; 3], yaw: f64) {
        *self = Vehicle { gimbal_target_deg: self.gimbal_target_deg, wind: self.wind, i_term: self.i_term, ..Vehicle::new(&self.p, pos, yaw) };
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
        // Acceleration shaping of the target: its rate of change is the feed-forward.
        let prev = self.shaped;
        let dxy = clamp_norm2([want[0] - prev[0], want[1] - prev[1]], p.accel_xy_mps2 * dt);
        let dz = (want[2] - prev[2]).clamp(-p.accel_z_mps2 * dt, p.accel_z_mps2 * dt);
        self.shaped = [prev[0] + dxy[0], prev[1] + dxy[1], prev[2] + dz];
        let ff = [dxy[0] / dt, dxy[1] / dt, dz / dt];
        // PID on the error to the previous target (one loop period of delay), drag on the air-relative velocity.
        let e = [prev[0] - s.vel[0], prev[1] - s.vel[1]];
        let alpha = 1.0 - (-std::f64::consts::TAU * p.velocity_d_filter_hz * dt).exp();
        let kp = 1.0 / p.velocity_tau_s;
        let mut a_cmd = [0.0; 2];
        for i in 0..2 {
            let rate = self.last_err.map_or(0.0, |l| (e[i] - l[i]) / dt);
            self.d_rate[i] += alpha * (rate - self.d_rate[i]);
            self.i_term[i] += p.velocity_i_ps2 * e[i] * dt;
            a_cmd[i] = ff[i] + kp * e[i] + self.i_term[i] + p.velocity_d * self.d_rate[i];
        }
        self.i_term = clamp_norm2(self.i_term, p.velocity_imax_mps2);
        self.last_err = Some(e);
        let lean = GRAVITY * p.lean_max_deg.to_radians().tan();
        let a_xy = clamp_norm2(a_cmd, lean);
        let a_z = ff[2] + p.velocity_z_p_ps * (prev[2] - s.vel[2]);
        let airborne = !(matches!(self.target, Target::Idle) || s.on_ground);
        let w = if airborne { self.wind } else { [0.0; 3] };
        let mut a = [a_xy[0] - p.drag_xy_ps * (s.vel[0] - w[0]), a_xy[1] - p.drag_xy_ps * (s.vel[1] - w[1]), a_z - p.drag_z_ps * (s.vel[2] - w[2])];
        if matches!(self.target, Target::Idle) && s.on_ground {
            a = [0.0; 3];
            self.shaped = [0.0; 3];
        }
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
                self.shaped = [0.0; 3];
            }
        }
        s.on_ground = s.pos[2] <= 1e-3 && s.vel[2] <= 0.0;
        // Yaw rate lag and limit.
        let rate_cmd = yaw_rate_cmd.clamp(-p.yaw_rate_max_radps, p.yaw_rate_max_radps);
        let rate_cmd = if s.on_ground { 0.0 } else { rate_cmd };
        s.yaw_rate += (rate_cmd - s.yaw_rate) * (dt / p.yaw_tau_s).min(1.0);
        s.yaw = wrap_pi(s.yaw + s.yaw_rate * dt);
        // Tilt from the thrust's horizontal acceleration (what the attitude makes; the drag is not
        // thrust), in the body frame (forward along yaw, right 90° clockwise of it).
        let thrust = if airborne { a_xy } else { [s.acc[0], s.acc[1]] };
        let (sy, cy) = s.yaw.sin_cos();
        let a_fwd = thrust[0] * cy + thrust[1] * sy;
        let a_right = thrust[0] * sy - thrust[1] * cy;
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

    /// A 2 m/s crosswind gust on a vehicle holding zero velocity: the error follows the linear
    /// system of the module docs, `(1 + Kd)·ë + (Kp + k)·ė + Ki·e = 0` after the step, started by
    /// the drag's push `ė(0+) = −k·Δw / (1 + Kd)`; its closed-form solution is compared below.
    #[test]
    fn a_gust_is_a_transient_the_velocity_loop_rejects() {
        let p = VehicleParams::default();
        let mut v = Vehicle::new(&p, [0.0, 0.0, 10.0], 0.0);
        v.set_wind([0.0, 4.5, 0.0]);
        v.settle_in_wind();
        v.set_target(Target::Velocity { vel: [0.0; 3], yaw_rate: None, yaw: 0.0 });
        run(&mut v, 5.0);
        assert!(v.state().vel[0].abs() < 1e-9 && v.state().vel[1].abs() < 1e-9, "settled hover holds: {:?}", v.state().vel);
        v.set_wind([2.0, 4.5, 0.0]);
        let (mut peak, mut peak_t, mut at_5s) = (0.0f64, 0.0, 0.0);
        let dt = 0.001;
        let mut t = 0.0;
        while t < 8.0 {
            v.step(dt);
            t += dt;
            let vx = v.state().vel[0];
            if vx > peak {
                peak = vx;
                peak_t = t;
            }
            if (t - 5.0).abs() < dt / 2.0 {
                at_5s = vx;
            }
        }
        // Linear model, e = −v: (1 + Kd) v'' + (Kp + k) v' + Ki v = 0 with v(0) = 0, the drag's
        // impulse v'(0+) = k·Δw / (1 + Kd) (the D term's filter lets the first push through
        // partly; the figures below are that of the unfiltered law, within 15 %).
        let (kp, ki, kd, k) = (1.0 / p.velocity_tau_s, p.velocity_i_ps2, p.velocity_d, p.drag_xy_ps);
        let (a2, a1, a0) = (1.0 + kd, kp + k, ki);
        let re = -a1 / (2.0 * a2);
        let im = (4.0 * a2 * a0 - a1 * a1).sqrt() / (2.0 * a2);
        let v0 = k * 2.0 / a2;
        let model = |t: f64| v0 / im * (re * t).exp() * (im * t).sin();
        let t_peak = (im / -re).atan() / im;
        assert!((peak - model(t_peak)).abs() < 0.15 * model(t_peak), "peak {peak:.3} m/s at {peak_t:.2} s; model {:.3} at {t_peak:.2}", model(t_peak));
        assert!(peak > 0.1 && peak < 0.6, "a 2 m/s gust pushes the vehicle a few tenths of a m/s: {peak:.3}");
        assert!(at_5s.abs() < 0.2 * peak, "mostly rejected within 5 s (time constant {:.2} s): {at_5s:.4} m/s left", -1.0 / re);
        assert!(v.state().vel[0].abs() < 0.05 * peak, "rejected within 8 s: {:.4} m/s left", v.state().vel[0]);
        assert!((v.i_term()[0] + k * 2.0).abs() < 0.02, "the I term has learned the gust's drag: {:?}", v.i_term());
        assert!(v.state().roll.abs() > 0.0, "leaning into the wind");
    }

    #[test]
    fn wind_does_not_move_a_vehicle_on_the_ground_and_vertical_wind_has_no_drag_by_default() {
        let mut v = Vehicle::new(&VehicleParams::default(), [0.0, 0.0, 0.0], 0.0);
        v.set_wind([5.0, 5.0, 1.0]);
        run(&mut v, 2.0);
        assert_eq!(v.state().pos, [0.0; 3]);
        let mut v = Vehicle::new(&VehicleParams::default(), [0.0, 0.0, 5.0], 0.0);
        v.set_wind([0.0, 0.0, 0.3]);
        v.set_target(Target::Velocity { vel: [0.0; 3], yaw_rate: None, yaw: 0.0 });
        run(&mut v, 5.0);
        assert!((v.state().pos[2] - 5.0).abs() < 1e-9);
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
        run(&mut v, 1.0);
        assert!(v.state().pitch < 0.0, "nose down to accelerate forward and to hold speed against the drag");
        // the drag at 2 m/s is a disturbance the I term learns: close after 3 s, exact after 10
        run(&mut v, 2.0);
        assert!((v.state().vel[0] - 2.0).abs() < 0.2, "{}", v.state().vel[0]);
        run(&mut v, 10.0);
        assert!((v.state().vel[0] - 2.0).abs() < 0.01, "{}", v.state().vel[0]);
        assert!((v.state().pos[2] - 10.0).abs() < 1e-6);
    }

    #[test]
    fn climb_and_speed_limits() {
        let mut v = Vehicle::new(&VehicleParams::default(), [0.0, 0.0, 10.0], 0.0);
        v.set_target(Target::Velocity { vel: [30.0, 0.0, 9.0], yaw_rate: Some(5.0), yaw: 0.0 });
        run(&mut v, 30.0);
        let s = v.state();
        assert!((s.vel[0] - 10.0).abs() < 1e-3 && (s.vel[2] - 2.5).abs() < 1e-6, "{:?}", s.vel);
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
