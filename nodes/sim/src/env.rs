//! The in-plume tracking task as a gymnasium-style environment (DESIGN §3), in Rust so that
//! training and evaluation step the same physics as the node, with no DDS or sockets. The Python
//! binding (`nodes/sim/python`) wraps it as a `gymnasium.Env`.
//!
//! - Observation: the ground-truth "dense smoke" mask seen by the forward gimbal camera, square
//!   `obs_size`×`obs_size` (the camera's 4:3 view resized, as the paper resizes its mask to
//!   320×320), 0/255, optionally the last `frame_stack` masks stacked. While smoke is lost the last
//!   mask with smoke is kept (the authors' behaviour).
//! - Actions ([`plume_tracking::drl`], shared with the DRL controller; plume_msgs/ControllerAction
//!   numbering): 0 none, 1 up, 2 hard left, 3 left, 4 right, 5 hard right, 6 down; body-frame
//!   velocities with a constant forward speed, lateral speed `lateral_mps` (hard = `hard_factor`
//!   times it, clamped to `lateral_max_mps`), vertical `vertical_mps`. While smoke is lost the
//!   vehicle flies slowly forward whatever the action.
//! - Reward: [`reward`], the paper's region table, for the action taken on the observation the
//!   agent saw; 0 while smoke is lost.
//! - Termination: smoke lost for more than `lost_timeout_s` (the authors' end condition; in the
//!   graph mission_supervisor's `smoke_lost_timeout_s` alone makes that call), or the
//!   vehicle reached the source region; truncation at `max_episode_s`.
//! - The segment (centroid, area) comes from the largest 4-connected region of the mask
//!   ([`plume_tracking::segment::largest_region`], the centroid convention perception uses), counted
//!   when its area is at least `min_area_fraction` of the image (the authors ignore segments under
//!   ~200 px of 320×320).

use crate::camera::Intrinsics;
use crate::render::Renderer;
use crate::rng::Rng;
use crate::vehicle::Target;
use crate::wind;
use crate::world::{World, WorldConfig, WorldError};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

pub use plume_tracking::drl::{reward, Action, ActionSpeeds};
pub use plume_tracking::segment::Segment;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvParams {
    pub obs_size: i64,
    pub frame_stack: i64,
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
    /// Draw a random start (distance downwind, crosswind offset, height) and wind phase at reset.
    pub randomise: bool,
    /// The episode ends when the vehicle is this close (horizontally) to the source.
    pub source_reached_m: f64,
}

impl Default for EnvParams {
    fn default() -> Self {
        EnvParams {
            obs_size: 64,
            frame_stack: 1,
            dt_s: 0.1,
            forward_mps: 1.0,
            lateral_mps: 1.5,
            hard_factor: 2.0,
            lateral_max_mps: 2.5,
            vertical_mps: 2.0,
            lost_forward_mps: 0.5,
            lost_timeout_s: 2.0,
            max_episode_s: 120.0,
            min_height_m: 0.7,
            min_area_fraction: 200.0 / (320.0 * 320.0),
            mask_threshold_kgpm2: crate::render::DEFAULT_MASK_THRESHOLD_KGPM2,
            scenarios: wind::SCENARIOS.iter().map(|s| s.to_string()).collect(),
            randomise: true,
            source_reached_m: 5.0,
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
        if !(1..=16).contains(&self.frame_stack) {
            return bad(format!("frame_stack must be within 1..16, got {}", self.frame_stack));
        }
        for (name, v) in [
            ("dt_s", self.dt_s),
            ("lost_timeout_s", self.lost_timeout_s),
            ("max_episode_s", self.max_episode_s),
            ("mask_threshold_kgpm2", self.mask_threshold_kgpm2),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(format!("{name} must be finite and > 0, got {v}"));
            }
        }
        for (name, v) in [("lost_forward_mps", self.lost_forward_mps), ("min_height_m", self.min_height_m), ("source_reached_m", self.source_reached_m)] {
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
    SourceReached,
    TimeLimit,
}

impl EndReason {
    pub fn as_str(&self) -> &'static str {
        match self {
            EndReason::Running => "running",
            EndReason::SmokeLost => "smoke_lost",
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
/// Downwind start distance from the source drawn at reset, m ("tens of metres downwind").
const START_DOWNWIND_M: (f64, f64) = (25.0, 60.0);
/// Start height drawn at reset, m ("a few metres up").
const START_HEIGHT_M: (f64, f64) = (2.5, 5.0);
/// Standard deviation of the start's crosswind offset from the plume's centre, m.
const START_CROSSWIND_SD_M: f64 = 1.0;

pub struct TrackingEnv {
    p: EnvParams,
    base: WorldConfig,
    world: World,
    renderer: Renderer,
    obs_k: Intrinsics,
    rng: Rng,
    scenario: String,
    frames: VecDeque<Vec<u8>>,
    mask: Vec<u8>,
    segment: Segment,
    /// Decisions in a row without smoke (the lost time is this × dt, free of summing error).
    lost_steps: u32,
    episodes: u64,
}

impl TrackingEnv {
    /// `base` gives the plume, vehicle and camera; its wind and start are replaced at each reset.
    pub fn new(p: &EnvParams, base: &WorldConfig, seed: u64) -> Result<TrackingEnv, EnvError> {
        p.validate()?;
        let world = World::new(base, seed)?;
        let n = p.obs_size as u32;
        let obs_k = world.intrinsics().scaled(n, n);
        let renderer = Renderer::new(obs_k);
        let mut env = TrackingEnv {
            p: p.clone(),
            base: base.clone(),
            world,
            renderer,
            obs_k,
            rng: Rng::derive(seed, 0x0045_4e56),
            scenario: String::new(),
            frames: VecDeque::new(),
            mask: vec![],
            segment: Segment::NONE,
            lost_steps: 0,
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
        c.spin_up_s = -1.0;
        let world_seed = self.rng.next_u64();
        let mut world = World::new(&c, world_seed)?;
        let src = world.plume().source();
        let mean = world.wind().mean_velocity();
        let speed = (mean[0] * mean[0] + mean[1] * mean[1]).sqrt().max(1e-6);
        let dir = [mean[0] / speed, mean[1] / speed];
        let (down, height, off) = if self.p.randomise {
            (
                self.rng.range(START_DOWNWIND_M.0, START_DOWNWIND_M.1),
                self.rng.range(START_HEIGHT_M.0, START_HEIGHT_M.1),
                START_CROSSWIND_SD_M * self.rng.normal(),
            )
        } else {
            (40.0, 4.0, 0.0)
        };
        // Start on the plume's current centre line at that distance, plus the offset.
        let centre = crate::world::crosswind_centre(world.plume(), src, dir, down);
        let cross = [dir[1], -dir[0]];
        let pos = [src[0] + dir[0] * down + cross[0] * (centre + off), src[1] + dir[1] * down + cross[1] * (centre + off), height];
        let yaw = (-dir[1]).atan2(-dir[0]);
        world.vehicle_mut().set_gimbal_pitch(0.0);
        world.vehicle_mut().teleport(pos, yaw);
        world.set_target(Target::Hold { pos, yaw });
        self.world = world;
        self.lost_steps = 0;
        self.frames.clear();
        self.render();
        self.segment = self.current_segment();
        for _ in 0..self.p.frame_stack {
            self.frames.push_back(self.mask.clone());
        }
        Ok(self.observation())
    }

    fn render(&mut self) {
        let pose = self.world.camera_pose();
        self.renderer.render_mask(self.world.plume(), &pose, &self.obs_k, self.p.mask_threshold_kgpm2, &mut self.mask);
    }

    fn current_segment(&self) -> Segment {
        let n = self.p.obs_size as usize;
        let min_area = (self.p.min_area_fraction * (n * n) as f64).ceil() as u32;
        plume_tracking::segment::largest_region(&self.mask, n, n, min_area)
    }

    /// The stacked observation, oldest frame first.
    pub fn observation(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.observation_len());
        for f in &self.frames {
            out.extend_from_slice(f);
        }
        out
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
        self.world.step_substeps(self.p.dt_s, VEHICLE_DT_S);
        self.render();
        let now = self.current_segment();
        if now.valid {
            self.lost_steps = 0;
            self.segment = now;
            self.frames.push_back(self.mask.clone());
            if self.frames.len() > self.p.frame_stack as usize {
                self.frames.pop_front();
            }
        } else {
            self.lost_steps += 1;
            self.segment = Segment { valid: false, ..self.segment };
        }
        let pos = self.world.vehicle().state().pos;
        let src = self.world.plume().source();
        let lost_s = self.lost_steps as f64 * self.p.dt_s;
        // "more than lost_timeout_s", robust to the rounding of dt (2 s at 10 Hz: the 21st step)
        let end = if lost_s > self.p.lost_timeout_s + 1e-9 {
            EndReason::SmokeLost
        } else if (pos[0] - src[0]).hypot(pos[1] - src[1]) < self.p.source_reached_m {
            EndReason::SourceReached
        } else if self.world.time_s() >= self.p.max_episode_s - 1e-9 {
            EndReason::TimeLimit
        } else {
            EndReason::Running
        };
        let info = StepInfo {
            segment: self.segment,
            smoke_visible: now.valid,
            lost_s,
            time_s: self.world.time_s(),
            position: pos,
            scenario: self.scenario.clone(),
            end,
        };
        let result =
            StepResult { reward, terminated: matches!(end, EndReason::SmokeLost | EndReason::SourceReached), truncated: end == EndReason::TimeLimit, info };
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
