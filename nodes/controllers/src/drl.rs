//! The DRL controller's logic with no ONNX Runtime in it: `smoke/mask` reduced to the policy's
//! input by the simulator environment's own function ([`plume_tracking::observation`]), the frame
//! stack, the choice of an action from the policy's probabilities (arg-max, or a draw), and the
//! action's body velocity ([`plume_tracking::drl::ActionSpeeds`], what the policy was trained to fly).
//!
//! As in the training environment: a mask counts as smoke when its reduction's largest region
//! reaches `min_area_fraction` of the input; a mask without smoke is not stacked (the last mask
//! with smoke is kept) and, while the newest mask has none, the vehicle flies slowly forward.
use plume_interfaces::sensor_msgs::Image;
use plume_runtime::clock::{order, Order};
use plume_tracking::drl::{Action, ActionSpeeds};
use plume_tracking::observation::{reduce_mask, FrameStack};
use plume_tracking::segment::{largest_region, Segment};

use crate::params::DrlParams;
use crate::pid::BodyVelocity;
use crate::policy::{timed, Policy, PolicyError, N_ACTIONS};

/// One decision of the policy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    pub action: Action,
    pub probabilities: [f32; N_ACTIONS],
    pub inference_ms: f32,
    /// The segment of the newest mask it was made on (its eh, ev).
    pub segment: Segment,
    /// That mask's stamp.
    pub stamp_ns: i64,
}

/// The newest mask the controller holds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MaskSeen {
    pub stamp_ns: i64,
    pub segment: Segment,
}

/// The DRL controller between events.
#[derive(Debug, Clone)]
pub struct Drl {
    speeds: ActionSpeeds,
    side: usize,
    min_area_px: u32,
    sample: bool,
    rng: u64,
    stack: FrameStack,
    newest: Option<MaskSeen>,
    /// Since when the masks show no smoke: the stamp of the first such mask after one with smoke
    /// (or of the first mask); `None` while they show smoke.
    lost_since_ns: Option<i64>,
    /// The newest mask stamp the last decision saw (a decision waits for a newer one).
    decided_on: Option<i64>,
    last: Option<Decision>,
}

impl Drl {
    /// For a policy taking `frame_stack` masks of `side` × `side`.
    pub fn new(p: &DrlParams, frame_stack: usize, side: usize) -> Drl {
        let min_area_px = (p.min_area_fraction * (side * side) as f64).ceil() as u32;
        Drl {
            speeds: p.speeds(),
            side,
            min_area_px,
            sample: p.sample,
            rng: p.seed as u64 ^ 0x9E37_79B9_7F4A_7C15,
            stack: FrameStack::new(side, frame_stack),
            newest: None,
            lost_since_ns: None,
            decided_on: None,
            last: None,
        }
    }

    /// New speeds at run time (`set_parameters`); the stack and the last decision stay.
    pub fn set_params(&mut self, p: &DrlParams) {
        self.speeds = p.speeds();
        self.sample = p.sample;
    }

    /// A checked `smoke/mask` (mono8, `width × height`, 0/255; `Tracker::check_mask`): reduced,
    /// and stacked when it shows smoke. One older than the newest is dropped, unless older by
    /// more than [`plume_runtime::clock::CLOCK_BACK_S`]: the clock went back, and the stack and
    /// the last decision, the old run's, are forgotten.
    pub fn on_mask(&mut self, m: &Image) {
        let stamp_ns = m.header.stamp.as_nanos();
        match order(self.newest.map(|n| n.stamp_ns), stamp_ns) {
            Order::Newer => {}
            Order::Late => return,
            Order::ClockWentBack => {
                self.stack.clear();
                self.lost_since_ns = None;
                self.decided_on = None;
                self.last = None;
            }
        }
        let reduced = reduce_mask(&m.data, m.width as usize, m.height as usize, self.side);
        let segment = largest_region(&reduced, self.side, self.side, self.min_area_px);
        if segment.valid {
            self.stack.push(reduced);
            self.lost_since_ns = None;
        } else if self.lost_since_ns.is_none() {
            self.lost_since_ns = Some(stamp_ns);
        }
        self.newest = Some(MaskSeen { stamp_ns, segment });
    }

    /// How long the masks have shown no smoke at `now_ns`, s (0 while they show some).
    pub fn lost_for_s(&self, now_ns: i64) -> f64 {
        self.lost_since_ns.map_or(0.0, |t| (now_ns - t) as f64 * 1e-9)
    }

    pub fn newest(&self) -> Option<MaskSeen> {
        self.newest
    }
    pub fn last(&self) -> Option<&Decision> {
        self.last.as_ref()
    }

    /// The observation the policy would see now (empty before the first mask with smoke).
    pub fn observation(&self) -> Vec<u8> {
        self.stack.observation()
    }

    /// A decision on the newest mask, when one came since the last decision (or `force`) and
    /// smoke has been seen at least once; `None` otherwise (the last decision stands).
    pub fn decide(&mut self, policy: &mut dyn Policy, force: bool) -> Result<Option<Decision>, PolicyError> {
        let Some(newest) = self.newest else { return Ok(None) };
        if self.stack.is_empty() || (!force && self.decided_on.is_some_and(|t| t >= newest.stamp_ns)) {
            return Ok(None);
        }
        self.decided_on = Some(newest.stamp_ns);
        let out = timed(policy, &self.stack.observation())?;
        let action = if self.sample { self.draw(&out.probabilities) } else { arg_max(&out.probabilities) };
        let d = Decision { action, probabilities: out.probabilities, inference_ms: out.inference_ms, segment: newest.segment, stamp_ns: newest.stamp_ns };
        self.last = Some(d);
        Ok(Some(d))
    }

    /// The body velocity of the last decision (zero before any).
    pub fn command(&self) -> BodyVelocity {
        self.last.map_or(BodyVelocity::default(), |d| {
            let [f, l, u] = self.speeds.body_velocity(d.action);
            BodyVelocity { forward_mps: f, left_mps: l, up_mps: u }
        })
    }

    /// A draw from `p` (splitmix64, seeded by `drl.seed`).
    fn draw(&mut self, p: &[f32; N_ACTIONS]) -> Action {
        self.rng = self.rng.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.rng;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        let u = (z >> 11) as f64 / (1u64 << 53) as f64;
        let total: f64 = p.iter().map(|&v| f64::from(v.max(0.0))).sum();
        let mut acc = 0.0;
        for (i, &v) in p.iter().enumerate() {
            acc += f64::from(v.max(0.0)) / total;
            if u < acc {
                return Action::ALL[i];
            }
        }
        arg_max(p)
    }
}

/// The most probable action (the first of equals).
pub fn arg_max(p: &[f32; N_ACTIONS]) -> Action {
    let mut best = 0;
    for i in 1..N_ACTIONS {
        if p[i] > p[best] {
            best = i;
        }
    }
    Action::ALL[best]
}

#[cfg(test)]
mod tests {
    use super::*;
    use plume_interfaces::builtin_interfaces::Time;
    use plume_interfaces::std_msgs::Header;

    /// A policy that says what it is told and records what it saw.
    pub struct Scripted {
        pub probs: [f32; N_ACTIONS],
        pub seen: Vec<Vec<u8>>,
        pub input: (usize, usize),
    }

    impl Policy for Scripted {
        fn input(&self) -> (usize, usize) {
            self.input
        }
        fn probabilities(&mut self, obs: &[u8]) -> Result<[f32; N_ACTIONS], PolicyError> {
            self.seen.push(obs.to_vec());
            Ok(self.probs)
        }
    }

    fn mask(t_ns: i64, side: u32, x0: u32, w: u32) -> Image {
        let data = (0..side * side).map(|i| if (x0..x0 + w).contains(&(i % side)) { 255 } else { 0 }).collect();
        Image { header: Header::new(Time::from_nanos(t_ns), "camera"), height: side, width: side, encoding: "mono8".into(), is_bigendian: 0, step: side, data }
    }

    #[test]
    fn the_policy_sees_the_reduced_stack_and_flies_the_arg_max() {
        let p = DrlParams::default();
        let mut drl = Drl::new(&p, 2, 8);
        let mut pol = Scripted { probs: [0.1, 0.0, 0.0, 0.7, 0.2, 0.0, 0.0], seen: vec![], input: (2, 8) };
        assert_eq!(drl.decide(&mut pol, false).unwrap(), None, "no mask yet");
        drl.on_mask(&mask(0, 320, 0, 160)); // left half
        let d = drl.decide(&mut pol, false).unwrap().expect("a decision");
        assert_eq!(d.action, Action::Left);
        let left_half: Vec<u8> = (0..64).map(|i| if i % 8 < 4 { 255 } else { 0 }).collect();
        assert_eq!(pol.seen[0], [left_half.clone(), left_half.clone()].concat(), "reduced to 8 x 8, the stack filled with it");
        assert!(d.segment.valid && d.segment.eh() < 0.0);
        assert_eq!(drl.decide(&mut pol, false).unwrap(), None, "no new mask, no new decision");
        assert_eq!(drl.command(), BodyVelocity { forward_mps: 1.0, left_mps: 1.5, up_mps: 0.0 });
        // a mask without smoke is not stacked
        drl.on_mask(&mask(100, 320, 0, 0));
        let d = drl.decide(&mut pol, false).unwrap().expect("a decision on the new mask");
        assert!(!d.segment.valid);
        assert_eq!(pol.seen[1], pol.seen[0], "the last mask with smoke is kept");
        // an older mask than the newest is ignored
        drl.on_mask(&mask(50, 320, 160, 160));
        assert_eq!(drl.newest().unwrap().stamp_ns, 100);
    }

    #[test]
    fn sampling_follows_the_probabilities_and_its_seed() {
        let p = DrlParams { sample: true, ..DrlParams::default() };
        let probs = [0.5, 0.0, 0.0, 0.25, 0.25, 0.0, 0.0];
        let run = |seed: i64| {
            let mut drl = Drl::new(&DrlParams { seed, ..p.clone() }, 1, 8);
            (0..4000).map(|_| drl.draw(&probs)).collect::<Vec<_>>()
        };
        let a = run(3);
        assert_eq!(a, run(3), "same seed, same draws");
        assert_ne!(a, run(4));
        let none = a.iter().filter(|&&x| x == Action::None).count();
        assert!((1850..2150).contains(&none), "{none} of 4000 at p = 0.5");
        assert!(a.iter().all(|x| [Action::None, Action::Left, Action::Right].contains(x)));
        assert_eq!(arg_max(&[0.2, 0.2, 0.1, 0.1, 0.1, 0.1, 0.2]), Action::None, "ties go to the first");
    }
}
