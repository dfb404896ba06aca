//! The in-plume tracking task as a gymnasium-style environment (DESIGN §3), in Rust so that
//! training and evaluation step the same physics as the node, with no DDS or sockets. The Python
//! binding (`nodes/sim/python`) wraps it as a `gymnasium.Env`.
//!
//! - Observation: the ground-truth "dense smoke" mask seen by the forward gimbal camera, rendered
//!   square at `render_side` (the camera's 4:3 view resized, as perception resizes `smoke/mask` to
//!   320×320), optionally given perception's errors ([`MaskNoise`]), then reduced to
//!   `obs_size`×`obs_size` by [`reduce_mask`] — the function the DRL controller applies to
//!   `smoke/mask` — 0/255; the last `frame_stack` masks stacked ([`FrameStack`]). While smoke is
//!   lost the last mask with smoke is kept (the authors' behaviour).
//! - Actions ([`plume_tracking::drl`], shared with the DRL controller; plume_msgs/ControllerAction
//!   numbering): 0 none, 1 up, 2 hard left, 3 left, 4 right, 5 hard right, 6 down; body-frame
//!   velocities with a constant forward speed, lateral speed `lateral_mps` (hard = `hard_factor`
//!   times it, clamped to `lateral_max_mps`), vertical `vertical_mps`. While smoke is lost the
//!   vehicle flies slowly forward whatever the action.
//! - Reward: [`reward`], the paper's region table, for the action taken on the observation the
//!   agent saw; 0 while smoke is lost.
//! - Winds: the scenario's, with a random phase when `randomise`; with `randomise_wind` also a
//!   random mean speed, sinusoid amplitudes and frequencies, an extra crosswind sinusoid, a
//!   crosswind step (the wind turns) and gusts (see [`randomise_wind`] for the ranges), so that a
//!   policy meets more winds in training than the four it is scored on.
//! - Termination: smoke lost for more than `lost_timeout_s` (the authors' end condition; in the
//!   graph mission_supervisor's `smoke_lost_timeout_s` alone makes that call), the vehicle
//!   reached the source region, or (only when `outside_timeout_s` > 0, a training option) it has
//!   been outside the plume for more than `outside_timeout_s`; truncation at `max_episode_s`.
//! - The segment (centroid, area) comes from the largest 4-connected region of the mask
//!   ([`plume_tracking::segment::largest_region`], the centroid convention perception uses), counted
//!   when its area is at least `min_area_fraction` of the image (the authors ignore segments under
//!   ~200 px of 320×320).

use crate::camera::Intrinsics;
use crate::mask_noise::MaskNoise;
use crate::render::Renderer;
use crate::rng::Rng;
use crate::vehicle::Target;
use crate::wind;
use crate::world::{World, WorldConfig, WorldError};
use serde::{Deserialize, Serialize};

pub use plume_tracking::drl::{reward, Action, ActionSpeeds};
pub use plume_tracking::observation::{reduce_mask, FrameStack};
pub use plume_tracking::segment::Segment;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvParams {
    /// Side of the policy's input, px.
    pub obs_size: i64,
    /// Side the mask is rendered at before it is reduced to `obs_size`, px: perception's
    /// `smoke/mask` side (320), so the reduction is the controller's.
    pub render_side: i64,
    pub frame_stack: i64,
    /// Perception's errors given to the rendered mask (all zero: exact masks).
    pub noise: MaskNoise,
    /// Decision period, s (the paper's DRL runs at 10 Hz).
    pub dt_s: f64,
    pub forward_mps: f64,
    pub lateral_mps: f64,
    pub hard_factor: f64,
    pub lateral_max_mps: f64,
    pub vertical_mps: f64,
    /// Forward speed while smoke is lost.
    pub lost_forward_mps: f64,
    pub lost_timeout_s: f64,
    pub max_episode_s: f64,
    /// The vehicle never descends below this height above home (DESIGN §3: 0.7 m).
    pub min_height_m: f64,
    pub min_area_fraction: f64,
    /// Column density over which a pixel counts as dense smoke, kg/m².
    pub mask_threshold_kgpm2: f64,
    /// Scenarios drawn from at each reset (names of `wind::scenario`).
    pub scenarios: Vec<String>,
    /// Draw a random start (distance downwind, crosswind offset, height, heading) and wind phase
    /// at reset.
    pub randomise: bool,
    /// Also draw the wind itself around the scenario's ([`randomise_wind`]).
    pub randomise_wind: bool,
    /// The episode ends when the vehicle is this close (horizontally) to the source.
    pub source_reached_m: f64,
    /// The episode also ends when the vehicle has been outside the plume for more than this, s;
    /// 0: never (the authors' ends alone). Outside: the vertical column density at the vehicle's
    /// horizontal position is under `outside_threshold_kgpm2` — the observer's quantity at one
    /// point, which approximates its test (that takes the largest region with its holes filled:
    /// a detached shred counts as inside here, a hole as outside). A training signal the policy
    /// never sees.
    pub outside_timeout_s: f64,
    /// Vertical column density under which the vehicle is outside the plume, kg/m² (the
    /// observer's default, optical depth 1).
    pub outside_threshold_kgpm2: f64,
}

impl Default for EnvParams {
    fn default() -> Self {
        let s = ActionSpeeds::default();
        EnvParams {
            obs_size: 64,
            render_side: 320,
            frame_stack: 1,
            noise: MaskNoise::default(),
            dt_s: 0.1,
            forward_mps: s.forward_mps,
            lateral_mps: s.lateral_mps,
            hard_factor: s.hard_factor,
            lateral_max_mps: s.lateral_max_mps,
            vertical_mps: s.vertical_mps,
            lost_forward_mps: 0.5,
            lost_timeout_s: 2.0,
            max_episode_s: 120.0,
            min_height_m: 0.7,
            min_area_fraction: 200.0 / (320.0 * 320.0),
            mask_threshold_kgpm2: crate::render::DEFAULT_MASK_THRESHOLD_KGPM2,
            scenarios: wind::SCENARIOS.iter().map(|s| s.to_string()).collect(),
            randomise: true,
            randomise_wind: false,
            source_reached_m: 5.0,
            outside_timeout_s: 0.0,
            outside_threshold_kgpm2: crate::observer::DEFAULT_THRESHOLD_KGPM2,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    #[error("env.{0}")]
    Invalid(String),
    #[error(transparent)]
    World(#[from] WorldError),
    #[error("action {0} is not one of 0..=6")]
    Action(i64),
}

impl EnvParams {
    /// The speeds the actions fly at.
    pub fn action_speeds(&self) -> ActionSpeeds {
        ActionSpeeds {
            forward_mps: self.forward_mps,
            lateral_mps: self.lateral_mps,
            hard_factor: self.hard_factor,
            lateral_max_mps: self.lateral_max_mps,
            vertical_mps: self.vertical_mps,
        }
    }

    pub fn validate(&self) -> Result<(), EnvError> {
        let bad = |s: String| Err(EnvError::Invalid(s));
        if !(8..=512).contains(&self.obs_size) {
            return bad(format!("obs_size must be within 8..512, got {}", self.obs_size));
        }
        if !(self.obs_size..=2048).contains(&self.render_side) {
            return bad(format!("render_side must be within obs_size ({})..2048, got {}", self.obs_size, self.render_side));
        }
        self.noise.validate().map_err(EnvError::Invalid)?;
        if self.noise.latency_s >= self.dt_s {
            return bad(format!("noise.latency_s ({}) must be less than dt_s ({})", self.noise.latency_s, self.dt_s));
        }
        if !(1..=16).contains(&self.frame_stack) {
            return bad(format!("frame_stack must be within 1..16, got {}", self.frame_stack));
        }
        for (name, v) in [
            ("dt_s", self.dt_s),
            ("lost_timeout_s", self.lost_timeout_s),
            ("max_episode_s", self.max_episode_s),
            ("mask_threshold_kgpm2", self.mask_threshold_kgpm2),
            ("outside_threshold_kgpm2", self.outside_threshold_kgpm2),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(format!("{name} must be finite and > 0, got {v}"));
            }
        }
        for (name, v) in [
            ("lost_forward_mps", self.lost_forward_mps),
            ("min_height_m", self.min_height_m),
            ("source_reached_m", self.source_reached_m),
            ("outside_timeout_s", self.outside_timeout_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!("{name} must be finite and >= 0, got {v}"));
            }
        }
        self.action_speeds().validate().map_err(EnvError::Invalid)?;
        if !(0.0..1.0).contains(&self.min_area_fraction) {
            return bad(format!("min_area_fraction must be within [0, 1), got {}", self.min_area_fraction));
        }
        if self.scenarios.is_empty() {
            return bad("scenarios must name at least one scenario".into());
        }
        for s in &self.scenarios {
            if wind::scenario(s).is_none() {
                return bad(format!("scenarios: unknown scenario '{s}' (known: {})", wind::SCENARIOS.join(", ")));
            }
        }
        Ok(())
    }
}

/// Why an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EndReason {
    Running,
    SmokeLost,
    /// Outside the plume for more than `outside_timeout_s`.
    OutsidePlume,
    SourceReached,
    TimeLimit,
}

impl EndReason {
    pub fn as_str(&self) -> &'static str {
        match self {
            EndReason::Running => "running",
            EndReason::SmokeLost => "smoke_lost",
            EndReason::OutsidePlume => "outside_plume",
            EndReason::SourceReached => "source_reached",
            EndReason::TimeLimit => "time_limit",
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct StepInfo {
    pub segment: Segment,
    pub smoke_visible: bool,
    pub lost_s: f64,
    /// Whether the vehicle ended the step inside the plume (the `outside_threshold_kgpm2` test),
    /// and for how long in a row it has been outside, s.
    pub inside_plume: bool,
    pub outside_s: f64,
    pub time_s: f64,
    pub position: [f64; 3],
    pub scenario: String,
    pub end: EndReason,
}

#[derive(Debug, Clone, PartialEq)]
pub struct StepResult {
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
    pub info: StepInfo,
}

/// Vehicle dynamics sub-step inside one decision period, s.
const VEHICLE_DT_S: f64 = 0.02;
/// Downwind start distance from the source drawn at reset, m: wider on both sides than the
/// evaluation's 30–70 m (DESIGN §3), so that no start the harness draws is new to a policy.
const START_DOWNWIND_M: (f64, f64) = (20.0, 75.0);
/// Start height drawn at reset, m (the evaluation's 2–6 m).
const START_HEIGHT_M: (f64, f64) = (2.0, 6.0);
/// Standard deviation of the start's crosswind offset from the plume's centre, m.
const START_CROSSWIND_SD_M: f64 = 1.0;
/// Largest heading error at the start, rad (the evaluation's ±15°).
const START_HEADING_ERROR_RAD: f64 = 15.0 * std::f64::consts::PI / 180.0;

/// [`randomise_wind`]'s ranges. The mean speed is scaled by a factor drawn from this range
/// (2.7–6.3 m/s for the paper's 4.5).
const WIND_MEAN_SCALE: (f64, f64) = (0.6, 1.4);
/// The scenario's sinusoids: amplitude and frequency factors.
const WIND_AMPLITUDE_SCALE: (f64, f64) = (0.5, 1.5);
const WIND_FREQUENCY_SCALE: (f64, f64) = (0.5, 2.0);
/// Probability of an extra crosswind sinusoid (so that S, too, meanders), its amplitude (m/s)
/// and frequency (Hz; the paper's UL and UH are 0.01 and 0.02).
const WIND_EXTRA_SINE_PROB: f64 = 0.5;
const WIND_EXTRA_SINE_MPS: (f64, f64) = (0.3, 2.0);
const WIND_EXTRA_SINE_HZ: (f64, f64) = (0.005, 0.05);
/// Probability of a crosswind step (the wind turns by 6–18° at 4.5 m/s) at a time drawn over the
/// episode, its size either way (m/s) and its ramp (s).
const WIND_STEP_PROB: f64 = 0.3;
const WIND_STEP_MPS: (f64, f64) = (0.5, 1.5);
const WIND_STEP_RAMP_S: f64 = 2.0;
/// Gusts: a Poisson number per minute, each a triangular pulse along a random horizontal
/// direction, its peak (m/s) and its length (s).
const WIND_GUSTS_PER_MIN: f64 = 1.0;
const WIND_GUST_MPS: (f64, f64) = (0.5, 2.0);
const WIND_GUST_S: (f64, f64) = (2.0, 6.0);
/// Spacing of the series that carries the steps and gusts, s.
const WIND_SERIES_DT_S: f64 = 0.25;

/// Draws a wind around `w` for an episode of `duration_s` (the ranges are the `WIND_*`
/// constants): the mean speed scaled, each sinusoid's amplitude and frequency scaled, maybe an
/// extra crosswind sinusoid, maybe a crosswind step, and gusts; everything added to what `w`
/// already has. The mean direction stays `w`'s (the plume's axis and the start follow it).
pub fn randomise_wind(w: &mut wind::WindParams, rng: &mut Rng, duration_s: f64) {
    let scale = rng.range(WIND_MEAN_SCALE.0, WIND_MEAN_SCALE.1);
    w.base_mps.iter_mut().for_each(|v| *v *= scale);
    for sines in [&mut w.sine_x, &mut w.sine_y, &mut w.sine_z] {
        for term in sines.chunks_mut(3) {
            term[0] *= rng.range(WIND_AMPLITUDE_SCALE.0, WIND_AMPLITUDE_SCALE.1);
            term[1] *= rng.range(WIND_FREQUENCY_SCALE.0, WIND_FREQUENCY_SCALE.1);
        }
    }
    // crosswind: perpendicular to the mean, in the horizontal plane
    let (bx, by) = (w.base_mps[0], w.base_mps[1]);
    let norm = bx.hypot(by).max(1e-9);
    let cross = [by / norm, -bx / norm];
    if rng.uniform() < WIND_EXTRA_SINE_PROB {
        let (a, f, phase) = (
            rng.range(WIND_EXTRA_SINE_MPS.0, WIND_EXTRA_SINE_MPS.1),
            rng.range(WIND_EXTRA_SINE_HZ.0, WIND_EXTRA_SINE_HZ.1),
            rng.range(0.0, std::f64::consts::TAU),
        );
        w.sine_x.extend([a * cross[0], f, phase]);
        w.sine_y.extend([a * cross[1], f, phase]);
    }
    let step = (rng.uniform() < WIND_STEP_PROB).then(|| {
        let size = rng.range(WIND_STEP_MPS.0, WIND_STEP_MPS.1) * if rng.uniform() < 0.5 { -1.0 } else { 1.0 };
        (rng.range(0.0, duration_s), size)
    });
    let mut gusts = Vec::new();
    let mut t = 0.0;
    loop {
        // Poisson arrivals: exponential gaps
        t += -(1.0 - rng.uniform()).ln() * 60.0 / WIND_GUSTS_PER_MIN;
        if t >= duration_s {
            break;
        }
        let dir = rng.range(0.0, std::f64::consts::TAU);
        let peak = rng.range(WIND_GUST_MPS.0, WIND_GUST_MPS.1);
        gusts.push((t, rng.range(WIND_GUST_S.0, WIND_GUST_S.1), [peak * dir.cos(), peak * dir.sin()]));
    }
    if step.is_none() && gusts.is_empty() {
        return;
    }
    let n = (duration_s / WIND_SERIES_DT_S).ceil() as usize + 1;
    let s = &mut w.series;
    let had = s.t_s.len();
    let at = |t: f64| -> [f64; 2] {
        let mut v = [0.0; 2];
        if let Some((t0, size)) = step {
            let f = ((t - t0) / WIND_STEP_RAMP_S).clamp(0.0, 1.0);
            v = [size * cross[0] * f, size * cross[1] * f];
        }
        for (t0, len, peak) in &gusts {
            let f = 1.0 - ((t - t0 - len / 2.0).abs() / (len / 2.0));
            if f > 0.0 {
                v = [v[0] + peak[0] * f, v[1] + peak[1] * f];
            }
        }
        v
    };
    if had == 0 {
        s.t_s = (0..n).map(|i| i as f64 * WIND_SERIES_DT_S).collect();
        let v: Vec<[f64; 2]> = s.t_s.iter().map(|&t| at(t)).collect();
        s.x_mps = v.iter().map(|v| v[0]).collect();
        s.y_mps = v.iter().map(|v| v[1]).collect();
        s.z_mps = vec![];
    } else {
        // a scenario with a series of its own keeps its samples; ours is added at them
        let v: Vec<[f64; 2]> = s.t_s.iter().map(|&t| at(t)).collect();
        for (axis, k) in [(&mut s.x_mps, 0), (&mut s.y_mps, 1)] {
            if axis.is_empty() {
                *axis = vec![0.0; had];
            }
            for (a, v) in axis.iter_mut().zip(&v) {
                *a += v[k];
            }
        }
    }
}

pub struct TrackingEnv {
    p: EnvParams,
    base: WorldConfig,
    world: World,
    renderer: Renderer,
    render_k: Intrinsics,
    rng: Rng,
    /// The noise draws' own stream, so that turning noise on leaves the episodes' draws alone.
    noise_rng: Rng,
    scenario: String,
    frames: FrameStack,
    /// The rendered mask (`render_side`², after the noise) and its reduction (`obs_size`²).
    rendered: Vec<u8>,
    mask: Vec<u8>,
    segment: Segment,
    /// Decisions in a row without smoke (the lost time is this × dt, free of summing error).
    lost_steps: u32,
    /// Decisions in a row that ended outside the plume.
    outside_steps: u32,
    episodes: u64,
}

impl TrackingEnv {
    /// `base` gives the plume, vehicle and camera; its wind and start are replaced at each reset.
    pub fn new(p: &EnvParams, base: &WorldConfig, seed: u64) -> Result<TrackingEnv, EnvError> {
        p.validate()?;
        let world = World::new(base, seed)?;
        let n = p.render_side as u32;
        let render_k = world.intrinsics().scaled(n, n);
        let renderer = Renderer::new(render_k);
        let mut env = TrackingEnv {
            p: p.clone(),
            base: base.clone(),
            world,
            renderer,
            render_k,
            rng: Rng::derive(seed, 0x0045_4e56),
            noise_rng: Rng::derive(seed, 0x4e4f_4953),
            scenario: String::new(),
            frames: FrameStack::new(p.obs_size as usize, p.frame_stack as usize),
            rendered: vec![],
            mask: vec![],
            segment: Segment::NONE,
            lost_steps: 0,
            outside_steps: 0,
            episodes: 0,
        };
        env.reset(Some(seed))?;
        Ok(env)
    }

    pub fn params(&self) -> &EnvParams {
        &self.p
    }
    pub fn world(&self) -> &World {
        &self.world
    }
    pub fn scenario(&self) -> &str {
        &self.scenario
    }
    pub fn segment(&self) -> Segment {
        self.segment
    }
    /// Observation length in bytes: frame_stack × obs_size².
    pub fn observation_len(&self) -> usize {
        (self.p.frame_stack * self.p.obs_size * self.p.obs_size) as usize
    }

    /// Starts a new episode (a new world); `seed` makes it reproducible.
    pub fn reset(&mut self, seed: Option<u64>) -> Result<Vec<u8>, EnvError> {
        if let Some(s) = seed {
            self.rng = Rng::derive(s, 0x0045_4e56);
            self.noise_rng = Rng::derive(s, 0x4e4f_4953);
        }
        self.episodes += 1;
        let pick = (self.rng.uniform() * self.p.scenarios.len() as f64) as usize;
        self.scenario = self.p.scenarios[pick.min(self.p.scenarios.len() - 1)].clone();
        let mut c = self.base.clone();
        c.wind = wind::scenario(&self.scenario).ok_or_else(|| EnvError::Invalid(format!("scenarios: unknown '{}'", self.scenario)))?;
        if self.p.randomise {
            let phase = self.rng.range(0.0, std::f64::consts::TAU);
            for sines in [&mut c.wind.sine_x, &mut c.wind.sine_y, &mut c.wind.sine_z] {
                for term in sines.chunks_mut(3) {
                    term[2] = phase;
                }
            }
        }
        if self.p.randomise_wind {
            randomise_wind(&mut c.wind, &mut self.rng, self.p.max_episode_s);
        }
        c.spin_up_s = -1.0;
        let world_seed = self.rng.next_u64();
        let mut world = World::new(&c, world_seed)?;
        let src = world.plume().source();
        let mean = world.wind().mean_velocity();
        let speed = (mean[0] * mean[0] + mean[1] * mean[1]).sqrt().max(1e-6);
        let dir = [mean[0] / speed, mean[1] / speed];
        let (down, height, off, heading_error) = if self.p.randomise {
            (
                self.rng.range(START_DOWNWIND_M.0, START_DOWNWIND_M.1),
                self.rng.range(START_HEIGHT_M.0, START_HEIGHT_M.1),
                START_CROSSWIND_SD_M * self.rng.normal(),
                self.rng.range(-START_HEADING_ERROR_RAD, START_HEADING_ERROR_RAD),
            )
        } else {
            (40.0, 4.0, 0.0, 0.0)
        };
        // Start on the plume's current centre line at that distance, plus the offset.
        let centre = crate::world::crosswind_centre(world.plume(), src, dir, down);
        let cross = [dir[1], -dir[0]];
        let pos = [src[0] + dir[0] * down + cross[0] * (centre + off), src[1] + dir[1] * down + cross[1] * (centre + off), height];
        let yaw = (-dir[1]).atan2(-dir[0]) + heading_error;
        world.vehicle_mut().set_gimbal_pitch(0.0);
        world.vehicle_mut().teleport(pos, yaw);
        world.set_target(Target::Hold { pos, yaw });
        self.world = world;
        self.lost_steps = 0;
        self.outside_steps = 0;
        self.frames.clear();
        self.render();
        self.segment = self.current_segment();
        self.frames.push(self.mask.clone());
        Ok(self.observation())
    }

    /// The mask of what the camera sees now: rendered at `render_side`, given the noise, reduced.
    fn render(&mut self) {
        let pose = self.world.camera_pose();
        self.renderer.render_mask(self.world.plume(), &pose, &self.render_k, self.p.mask_threshold_kgpm2, &mut self.rendered);
        let side = self.p.render_side as usize;
        if !self.p.noise.is_exact() {
            self.p.noise.apply(&mut self.rendered, side, &mut self.noise_rng);
        }
        self.mask = reduce_mask(&self.rendered, side, side, self.p.obs_size as usize);
    }

    /// The newest rendered mask before its reduction, `render_side`², 0/255 (after the noise).
    pub fn rendered_mask(&self) -> &[u8] {
        &self.rendered
    }

    fn current_segment(&self) -> Segment {
        let n = self.p.obs_size as usize;
        let min_area = (self.p.min_area_fraction * (n * n) as f64).ceil() as u32;
        plume_tracking::segment::largest_region(&self.mask, n, n, min_area)
    }

    /// The step info of the state right after `reset`: nothing lost yet, still running, and no
    /// time outside counted yet (as `lost_s`) even where the start is outside the plume.
    pub fn reset_info(&self) -> StepInfo {
        let pos = self.world.vehicle().state().pos;
        StepInfo {
            segment: self.segment,
            smoke_visible: self.segment.valid,
            lost_s: 0.0,
            inside_plume: self.inside_plume(pos),
            outside_s: 0.0,
            time_s: self.world.time_s(),
            position: pos,
            scenario: self.scenario.clone(),
            end: EndReason::Running,
        }
    }

    /// Whether the horizontal position of `pos` is inside the plume (`outside_threshold_kgpm2`).
    fn inside_plume(&self, pos: [f64; 3]) -> bool {
        self.world.plume().vertical_column_density(pos[0], pos[1]) >= self.p.outside_threshold_kgpm2
    }

    /// The stacked observation, oldest frame first.
    pub fn observation(&self) -> Vec<u8> {
        self.frames.observation()
    }

    pub fn step(&mut self, action: i64) -> Result<(Vec<u8>, StepResult), EnvError> {
        let a = Action::from_index(action).ok_or(EnvError::Action(action))?;
        let seen = self.segment;
        let reward = if seen.valid { reward(seen.eh(), seen.ev(), a) } else { 0.0 };
        let body = if seen.valid { self.p.action_speeds().body_velocity(a) } else { [self.p.lost_forward_mps, 0.0, 0.0] };
        let s = *self.world.vehicle().state();
        let (sy, cy) = s.yaw.sin_cos();
        let mut up = body[2];
        if s.pos[2] + up * self.p.dt_s < self.p.min_height_m {
            up = up.max(0.0);
        }
        let vel = [body[0] * cy - body[1] * sy, body[0] * sy + body[1] * cy, up];
        self.world.set_target(Target::Velocity { vel, yaw_rate: Some(0.0), yaw: s.yaw });
        // the camera's view `latency_s` before the next decision: what perception hands over then
        let latency = self.p.noise.latency_s;
        self.world.step_substeps(self.p.dt_s - latency, VEHICLE_DT_S);
        self.render();
        if latency > 0.0 {
            self.world.step_substeps(latency, VEHICLE_DT_S);
        }
        let now = self.current_segment();
        if now.valid {
            self.lost_steps = 0;
            self.segment = now;
            self.frames.push(self.mask.clone());
        } else {
            self.lost_steps += 1;
            self.segment = Segment { valid: false, ..self.segment };
        }
        let pos = self.world.vehicle().state().pos;
        let src = self.world.plume().source();
        let lost_s = self.lost_steps as f64 * self.p.dt_s;
        let inside = self.inside_plume(pos);
        self.outside_steps = if inside { 0 } else { self.outside_steps + 1 };
        let outside_s = self.outside_steps as f64 * self.p.dt_s;
        // "more than lost_timeout_s", robust to the rounding of dt (2 s at 10 Hz: the 21st step)
        let end = if lost_s > self.p.lost_timeout_s + 1e-9 {
            EndReason::SmokeLost
        } else if (pos[0] - src[0]).hypot(pos[1] - src[1]) < self.p.source_reached_m {
            EndReason::SourceReached
        } else if self.p.outside_timeout_s > 0.0 && outside_s > self.p.outside_timeout_s + 1e-9 {
            EndReason::OutsidePlume
        } else if self.world.time_s() >= self.p.max_episode_s - 1e-9 {
            EndReason::TimeLimit
        } else {
            EndReason::Running
        };
        let info = StepInfo {
            segment: self.segment,
            smoke_visible: now.valid,
            lost_s,
            inside_plume: inside,
            outside_s,
            time_s: self.world.time_s(),
            position: pos,
            scenario: self.scenario.clone(),
            end,
        };
        let result = StepResult {
            reward,
            terminated: matches!(end, EndReason::SmokeLost | EndReason::OutsidePlume | EndReason::SourceReached),
            truncated: end == EndReason::TimeLimit,
            info,
        };
        Ok((self.observation(), result))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use Action::*;

    #[test]
    fn the_default_action_speeds_are_the_shared_ones() {
        assert_eq!(EnvParams::default().action_speeds(), ActionSpeeds::default());
        let bad = EnvParams { hard_factor: -1.0, ..EnvParams::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("hard_factor"));
    }

    #[test]
    fn smoke_lost_ends_the_episode_after_more_than_the_timeout() {
        let p = EnvParams { scenarios: vec!["S".into()], randomise: false, ..EnvParams::default() };
        let mut env = TrackingEnv::new(&p, &WorldConfig::default(), 3).unwrap();
        let mut end = Option::None;
        let mut saw_smoke = true;
        for _ in 0..600 {
            let (_, r) = env.step(HardLeft as i64).unwrap();
            if !saw_smoke {
                assert_eq!(r.reward, 0.0, "no reward for acting on a lost view");
            }
            saw_smoke = r.info.smoke_visible;
            if r.terminated || r.truncated {
                end = Some(r.info);
                break;
            }
        }
        let info = end.expect("the episode ends");
        assert_eq!(info.end, EndReason::SmokeLost);
        assert!((info.lost_s - 2.1).abs() < 1e-9, "lost for {} s", info.lost_s);
    }

    #[test]
    fn leaving_the_plume_ends_the_episode_only_when_asked() {
        let run = |outside_timeout_s| {
            let p = EnvParams { scenarios: vec!["S".into()], randomise: false, outside_timeout_s, ..EnvParams::default() };
            let mut env = TrackingEnv::new(&p, &WorldConfig::default(), 3).unwrap();
            let start = env.reset_info();
            assert!(start.inside_plume, "the start is on the plume's centre line");
            let mut infos = vec![];
            for _ in 0..600 {
                let (_, r) = env.step(HardLeft as i64).unwrap();
                let end = r.terminated || r.truncated;
                infos.push(r.info);
                if end {
                    break;
                }
            }
            infos
        };
        let off = run(0.0);
        let last = off.last().unwrap();
        assert_eq!(last.end, EndReason::SmokeLost, "0 never ends it for being outside");
        let first_out = off.iter().position(|i| !i.inside_plume).expect("hard left leaves the plume");
        assert!(off[first_out..].iter().all(|i| !i.inside_plume), "S's plume stays where it is");
        assert!((last.outside_s - (off.len() - first_out) as f64 * 0.1).abs() < 1e-9, "outside for {} s", last.outside_s);
        assert!(off[first_out + 5].smoke_visible, "smoke is still in view 0.5 s after leaving it");

        let on = run(0.5);
        let last = on.last().unwrap();
        assert_eq!(last.end, EndReason::OutsidePlume);
        assert_eq!(on.len(), first_out + 6, "ends on the 6th step outside (more than 0.5 s)");
        assert!((last.outside_s - 0.6).abs() < 1e-9, "outside for {} s", last.outside_s);
        assert_eq!(&on[..first_out], &off[..first_out], "the same episode until then");
    }

    #[test]
    fn time_outside_counts_in_a_row_and_from_each_reset() {
        let p = EnvParams { scenarios: vec!["S".into()], randomise: false, outside_timeout_s: 5.0, ..EnvParams::default() };
        let mut env = TrackingEnv::new(&p, &WorldConfig::default(), 3).unwrap();
        let step = |env: &mut TrackingEnv, a: Action| env.step(a as i64).unwrap().1.info;
        // out for 3 decisions, back in, out again: the count starts afresh
        let mut out = 0;
        while out < 3 {
            let i = step(&mut env, HardLeft);
            out = if i.inside_plume { 0 } else { out + 1 };
            assert!((i.outside_s - out as f64 * 0.1).abs() < 1e-9, "{} s after {out} outside", i.outside_s);
        }
        let back = (0..40).map(|_| step(&mut env, HardRight)).find(|i| i.inside_plume).expect("hard right comes back in");
        assert_eq!(back.outside_s, 0.0);
        let again = (0..40).map(|_| step(&mut env, HardLeft)).find(|i| !i.inside_plume).expect("and out again");
        assert!((again.outside_s - 0.1).abs() < 1e-9, "{} s", again.outside_s);
        // a threshold no plume reaches: outside from the first decision, after every reset
        let p = EnvParams { outside_threshold_kgpm2: 1e9, outside_timeout_s: 0.3, ..p };
        let mut env = TrackingEnv::new(&p, &WorldConfig::default(), 3).unwrap();
        for _ in 0..2 {
            assert!(!env.reset_info().inside_plume);
            let ends: Vec<_> = (0..4).map(|_| step(&mut env, None)).map(|i| (i.end, (i.outside_s * 10.0).round() as i32)).collect();
            let want = [(EndReason::Running, 1), (EndReason::Running, 2), (EndReason::Running, 3), (EndReason::OutsidePlume, 4)];
            assert_eq!(ends, want);
            env.reset(Some(4)).unwrap();
        }
        let bad = EnvParams { outside_threshold_kgpm2: 0.0, ..EnvParams::default() };
        assert!(bad.validate().unwrap_err().to_string().contains("outside_threshold_kgpm2"));
    }

    #[test]
    fn same_seed_same_episode() {
        let run = |seed| {
            let mut env = TrackingEnv::new(&EnvParams::default(), &WorldConfig::default(), seed).unwrap();
            let mut log = vec![env.observation()];
            for k in 0..30 {
                let (obs, r) = env.step(k % 7).unwrap();
                log.push(obs);
                log.push(r.reward.to_le_bytes().to_vec());
            }
            log
        };
        assert_eq!(run(5), run(5));
        assert_ne!(run(5), run(6));
    }
}
