//! The in-plume tracking task as a gymnasium-style environment (DESIGN §3), in Rust so that
//! training and evaluation step the same physics as the node, with no DDS or sockets. The Python
//! binding (`nodes/sim/python`) wraps it as a `gymnasium.Env`.
//!
//! - Observation: the ground-truth "dense smoke" mask seen by the forward gimbal camera, square
//!   `obs_size`×`obs_size` (the camera's 4:3 view resized, as the paper resizes its mask to
//!   320×320), 0/255, optionally the last `frame_stack` masks stacked. While smoke is lost the last
//!   mask with smoke is kept (the authors' behaviour).
//! - Actions (plume_msgs/ControllerAction numbering): 0 none, 1 up, 2 hard left, 3 left, 4 right,
//!   5 hard right, 6 down; body-frame velocities with a constant forward speed, lateral speed
//!   `lateral_mps` (hard = `hard_factor` times it, clamped to `lateral_max_mps`), vertical
//!   `vertical_mps`. While smoke is lost the vehicle flies slowly forward whatever the action.
//! - Reward: [`reward`], the paper's region table, for the action taken on the observation the
//!   agent saw; 0 while smoke is lost.
//! - Termination: smoke lost for more than `lost_timeout_s` (the authors' end condition), or the
//!   vehicle reached the source region; truncation at `max_episode_s`.
//! - The segment (centroid, area) comes from the largest 4-connected region of the mask, counted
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
            ("hard_factor", self.hard_factor),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(format!("{name} must be finite and > 0, got {v}"));
            }
        }
        for (name, v) in [
            ("forward_mps", self.forward_mps),
            ("lateral_mps", self.lateral_mps),
            ("lateral_max_mps", self.lateral_max_mps),
            ("vertical_mps", self.vertical_mps),
            ("lost_forward_mps", self.lost_forward_mps),
            ("min_height_m", self.min_height_m),
            ("source_reached_m", self.source_reached_m),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!("{name} must be finite and >= 0, got {v}"));
            }
        }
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

/// The 7 discrete actions, numbered as plume_msgs/ControllerAction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    None = 0,
    Up = 1,
    HardLeft = 2,
    Left = 3,
    Right = 4,
    HardRight = 5,
    Down = 6,
}

impl Action {
    pub const ALL: [Action; 7] = [Action::None, Action::Up, Action::HardLeft, Action::Left, Action::Right, Action::HardRight, Action::Down];
    pub fn from_index(i: i64) -> Option<Action> {
        usize::try_from(i).ok().and_then(|i| Action::ALL.get(i).copied())
    }
}

/// Body-frame FLU velocity (forward, left, up) of an action.
pub fn body_velocity(a: Action, p: &EnvParams) -> [f64; 3] {
    let lat = p.lateral_mps.min(p.lateral_max_mps);
    let hard = (p.lateral_mps * p.hard_factor).min(p.lateral_max_mps);
    let f = p.forward_mps;
    match a {
        Action::None => [f, 0.0, 0.0],
        Action::Up => [f, 0.0, p.vertical_mps],
        Action::HardLeft => [f, hard, 0.0],
        Action::Left => [f, lat, 0.0],
        Action::Right => [f, -lat, 0.0],
        Action::HardRight => [f, -hard, 0.0],
        Action::Down => [f, 0.0, -p.vertical_mps],
    }
}

/// Half-width of the horizontal centre region, in image widths (|eh| < 0.25).
pub const EH_OUTER: f64 = 0.25;
/// Half-width of the centre band where "none" is right (|eh| < 0.02).
pub const EH_CENTRE: f64 = 0.02;
/// Half-height of the vertical band (|ev| <= 0.15 counts as level).
pub const EV_BAND: f64 = 0.15;

/// The paper's reward (DESIGN §3) for taking `a` when the segment's errors are (eh, ev):
/// eh = cx − 0.5 (right positive), ev = 0.5 − cy (up positive).
///
/// Regions and boundaries (the authors' code has gaps at the boundaries; here every point of the
/// image belongs to exactly one region): horizontal centre |eh| < 0.25, outer left eh <= −0.25,
/// outer right eh >= 0.25; level |ev| <= 0.15, above ev > 0.15, below ev < −0.15; centre band
/// |eh| < 0.02.
/// - centre and level: centre band → "none" +1; left of it (eh <= −0.02) → "left" +1, "hard left"
///   +0.5; right symmetric; anything else −1.
/// - centre, above: "up" +1, else −1; centre, below: "down" +1, else −1.
/// - outer left: "hard left" +1, "left" +0.5, "up" (if above) / "down" (if below) +1, else −1;
///   outer right symmetric.
pub fn reward(eh: f64, ev: f64, a: Action) -> f64 {
    let vertical = if ev > EV_BAND {
        Some(Action::Up)
    } else if ev < -EV_BAND {
        Some(Action::Down)
    } else {
        None
    };
    if eh.abs() < EH_OUTER {
        match vertical {
            Some(v) => {
                if a == v {
                    1.0
                } else {
                    -1.0
                }
            }
            None => {
                if eh.abs() < EH_CENTRE {
                    if a == Action::None {
                        1.0
                    } else {
                        -1.0
                    }
                } else {
                    side_reward(eh < 0.0, false, a)
                }
            }
        }
    } else {
        let r = side_reward(eh < 0.0, true, a);
        if r > 0.0 {
            r
        } else if vertical == Some(a) {
            1.0
        } else {
            -1.0
        }
    }
}

/// Toward the smoke: in the inner region the plain move +1 and the hard one +0.5; in the outer
/// region the hard move +1 and the plain one +0.5; anything else −1.
fn side_reward(left: bool, outer: bool, a: Action) -> f64 {
    let (soft, hard) = if left { (Action::Left, Action::HardLeft) } else { (Action::Right, Action::HardRight) };
    let (best, second) = if outer { (hard, soft) } else { (soft, hard) };
    if a == best {
        1.0
    } else if a == second {
        0.5
    } else {
        -1.0
    }
}

/// The densest-smoke segment of a mask.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    pub valid: bool,
    pub area_px: u32,
    /// Centroid, normalised to [0, 1] (x right, y down).
    pub cx: f64,
    pub cy: f64,
}

impl Segment {
    pub const NONE: Segment = Segment { valid: false, area_px: 0, cx: 0.5, cy: 0.5 };
    pub fn eh(&self) -> f64 {
        self.cx - 0.5
    }
    pub fn ev(&self) -> f64 {
        0.5 - self.cy
    }
}

/// The largest 4-connected region of non-zero pixels; valid when it has at least `min_area_px`.
/// The centroid is the mean pixel coordinate (pixel centres), normalised by the image size.
pub fn segment_of_mask(mask: &[u8], width: usize, height: usize, min_area_px: u32) -> Segment {
    let mut label = vec![0u32; width * height];
    let mut stack = Vec::new();
    let mut best = (0u32, 0.0, 0.0);
    let mut next = 0u32;
    for start in 0..width * height {
        if mask[start] == 0 || label[start] != 0 {
            continue;
        }
        next += 1;
        label[start] = next;
        stack.push(start);
        let (mut n, mut sx, mut sy) = (0u32, 0.0f64, 0.0f64);
        while let Some(i) = stack.pop() {
            let (x, y) = (i % width, i / width);
            n += 1;
            sx += x as f64 + 0.5;
            sy += y as f64 + 0.5;
            let mut visit = |j: usize| {
                if mask[j] != 0 && label[j] == 0 {
                    label[j] = next;
                    stack.push(j);
                }
            };
            if x > 0 {
                visit(i - 1);
            }
            if x + 1 < width {
                visit(i + 1);
            }
            if y > 0 {
                visit(i - width);
            }
            if y + 1 < height {
                visit(i + width);
            }
        }
        if n > best.0 {
            best = (n, sx, sy);
        }
    }
    let (n, sx, sy) = best;
    if n == 0 {
        return Segment::NONE;
    }
    Segment { valid: n >= min_area_px.max(1), area_px: n, cx: sx / n as f64 / width as f64, cy: sy / n as f64 / height as f64 }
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
        segment_of_mask(&self.mask, n, n, min_area)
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
        let body = if seen.valid { body_velocity(a, &self.p) } else { [self.p.lost_forward_mps, 0.0, 0.0] };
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
    fn reward_regions() {
        // centre band
        assert_eq!(reward(0.0, 0.0, None), 1.0);
        assert_eq!(reward(0.01, -0.1, Left), -1.0);
        // inner left / right, level
        assert_eq!(reward(-0.1, 0.0, Left), 1.0);
        assert_eq!(reward(-0.1, 0.0, HardLeft), 0.5);
        assert_eq!(reward(-0.1, 0.0, None), -1.0);
        assert_eq!(reward(0.1, 0.0, Right), 1.0);
        assert_eq!(reward(0.1, 0.0, HardRight), 0.5);
        assert_eq!(reward(0.1, 0.0, Left), -1.0);
        // inner, above / below
        assert_eq!(reward(0.1, 0.3, Up), 1.0);
        assert_eq!(reward(0.1, 0.3, Right), -1.0);
        assert_eq!(reward(-0.1, -0.3, Down), 1.0);
        assert_eq!(reward(-0.1, -0.3, Up), -1.0);
        // outer left / right
        assert_eq!(reward(-0.4, 0.0, HardLeft), 1.0);
        assert_eq!(reward(-0.4, 0.0, Left), 0.5);
        assert_eq!(reward(-0.4, 0.0, Up), -1.0);
        assert_eq!(reward(-0.4, 0.3, Up), 1.0);
        assert_eq!(reward(0.4, -0.3, Down), 1.0);
        assert_eq!(reward(0.4, -0.3, HardRight), 1.0);
        assert_eq!(reward(0.4, -0.3, Right), 0.5);
        assert_eq!(reward(0.4, 0.0, Down), -1.0);
    }

    #[test]
    fn reward_boundaries_belong_to_one_region() {
        assert_eq!(reward(0.25, 0.0, HardRight), 1.0, "eh = 0.25 is outer");
        assert_eq!(reward(-0.25, 0.0, HardLeft), 1.0, "eh = -0.25 is outer");
        assert_eq!(reward(0.0, 0.15, None), 1.0, "ev = 0.15 is level");
        assert_eq!(reward(0.0, -0.15, None), 1.0, "ev = -0.15 is level");
        assert_eq!(reward(0.02, 0.0, Right), 1.0, "eh = 0.02 is right of the centre band");
        assert_eq!(reward(-0.02, 0.0, Left), 1.0);
        assert_eq!(reward(-0.5, -0.5, HardLeft), 1.0, "the image corner");
        for eh in [-0.5, -0.25, -0.02, 0.0, 0.02, 0.25, 0.5] {
            for ev in [-0.5, -0.15, 0.0, 0.15, 0.5] {
                let best = Action::ALL.iter().map(|a| reward(eh, ev, *a)).fold(f64::MIN, f64::max);
                assert_eq!(best, 1.0, "({eh}, {ev}) has a right answer");
            }
        }
    }

    #[test]
    fn actions_map_to_body_velocities() {
        let p = EnvParams::default();
        assert_eq!(body_velocity(None, &p), [1.0, 0.0, 0.0]);
        assert_eq!(body_velocity(HardLeft, &p), [1.0, 2.5, 0.0], "2 x 1.5 clamped to 2.5");
        assert_eq!(body_velocity(Right, &p), [1.0, -1.5, 0.0]);
        assert_eq!(body_velocity(Down, &p), [1.0, 0.0, -2.0]);
        assert_eq!(Action::from_index(7), Option::None);
        assert_eq!(Action::from_index(5), Some(HardRight));
    }

    #[test]
    fn segment_picks_the_largest_region() {
        let (w, h) = (10, 8);
        let mut m = vec![0u8; w * h];
        for y in 1..3 {
            m[y * w + 8] = 255;
        }
        for y in 4..7 {
            for x in 1..4 {
                m[y * w + x] = 255;
            }
        }
        let s = segment_of_mask(&m, w, h, 5);
        assert!(s.valid);
        assert_eq!(s.area_px, 9);
        assert!((s.cx - 2.5 / 10.0).abs() < 1e-12 && (s.cy - 5.5 / 8.0).abs() < 1e-12);
        assert!(!segment_of_mask(&m, w, h, 10).valid);
        assert!(!segment_of_mask(&vec![0; w * h], w, h, 1).valid);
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
