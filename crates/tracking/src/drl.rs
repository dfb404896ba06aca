//! The DRL task's action set, action velocities and reward (DESIGN §3), shared by the simulator's
//! tracking environment (training, evaluation) and the DRL controller (flight), so that the policy
//! flies the actions it was trained on.

/// The 7 discrete actions, numbered as `plume_msgs/ControllerAction`'s `ACTION_*` constants.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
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
    /// Names, indexed by action number.
    pub const NAMES: [&'static str; 7] = ["none", "up", "hard_left", "left", "right", "hard_right", "down"];

    /// The action numbered `i` (a policy's arg-max, a `ControllerAction.action`), if any.
    pub fn from_index(i: i64) -> Option<Action> {
        usize::try_from(i).ok().and_then(|i| Action::ALL.get(i).copied())
    }

    pub fn name(self) -> &'static str {
        Action::NAMES[self as usize]
    }
}

/// The speeds the actions fly at: a constant forward speed, a lateral speed (the hard moves
/// `hard_factor` times it, both clamped to `lateral_max_mps`) and a vertical speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActionSpeeds {
    pub forward_mps: f64,
    pub lateral_mps: f64,
    pub hard_factor: f64,
    pub lateral_max_mps: f64,
    pub vertical_mps: f64,
}

impl Default for ActionSpeeds {
    /// DESIGN §3's action speeds.
    fn default() -> Self {
        ActionSpeeds { forward_mps: 1.0, lateral_mps: 1.5, hard_factor: 2.0, lateral_max_mps: 2.5, vertical_mps: 2.0 }
    }
}

impl ActionSpeeds {
    /// Names the first speed that is not finite and ≥ 0 (`hard_factor` must be > 0).
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [
            ("forward_mps", self.forward_mps),
            ("lateral_mps", self.lateral_mps),
            ("lateral_max_mps", self.lateral_max_mps),
            ("vertical_mps", self.vertical_mps),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{name} must be finite and >= 0, got {v}"));
            }
        }
        if !(self.hard_factor.is_finite() && self.hard_factor > 0.0) {
            return Err(format!("hard_factor must be finite and > 0, got {}", self.hard_factor));
        }
        Ok(())
    }

    /// Body-frame FLU velocity (forward, left, up) of an action, m/s.
    pub fn body_velocity(&self, a: Action) -> [f64; 3] {
        let lat = self.lateral_mps.min(self.lateral_max_mps);
        let hard = (self.lateral_mps * self.hard_factor).min(self.lateral_max_mps);
        let f = self.forward_mps;
        match a {
            Action::None => [f, 0.0, 0.0],
            Action::Up => [f, 0.0, self.vertical_mps],
            Action::HardLeft => [f, hard, 0.0],
            Action::Left => [f, lat, 0.0],
            Action::Right => [f, -lat, 0.0],
            Action::HardRight => [f, -hard, 0.0],
            Action::Down => [f, 0.0, -self.vertical_mps],
        }
    }
}

/// Half-width of the horizontal centre region, in image widths (|eh| < 0.25).
pub const EH_OUTER: f64 = 0.25;
/// Half-width of the centre band where "none" is right (|eh| < 0.02).
pub const EH_CENTRE: f64 = 0.02;
/// Half-height of the vertical band (|ev| <= 0.15 counts as level).
pub const EV_BAND: f64 = 0.15;

/// The paper's reward (DESIGN §3) for taking `a` when the segment's errors are (eh, ev):
/// eh = cx − 0.5 (right positive), ev = 0.5 − cy (up positive), as [`crate::segment::Segment`].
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
    let score = |right: bool| if right { 1.0 } else { -1.0 };
    if eh.abs() < EH_OUTER {
        match vertical {
            Some(v) => score(a == v),
            None if eh.abs() < EH_CENTRE => score(a == Action::None),
            None => side_reward(eh < 0.0, false, a),
        }
    } else {
        let r = side_reward(eh < 0.0, true, a);
        if r > 0.0 {
            r
        } else {
            score(vertical == Some(a))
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

#[cfg(test)]
mod tests {
    use super::*;
    use plume_interfaces::plume_msgs::ControllerAction as Msg;
    use Action::*;

    #[test]
    fn actions_are_numbered_as_the_message() {
        let numbers = [Msg::ACTION_NONE, Msg::ACTION_UP, Msg::ACTION_HARD_LEFT, Msg::ACTION_LEFT, Msg::ACTION_RIGHT, Msg::ACTION_HARD_RIGHT, Msg::ACTION_DOWN];
        for (i, (a, n)) in Action::ALL.iter().zip(numbers).enumerate() {
            assert_eq!((*a as usize, *a as u8), (i, n));
            assert_eq!(Action::from_index(i as i64), Some(*a));
        }
        assert_eq!((HardLeft.name(), Down.name()), ("hard_left", "down"));
        assert_eq!(Action::from_index(7), Option::None);
        assert_eq!(Action::from_index(-1), Option::None);
    }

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
        let s = ActionSpeeds::default();
        assert_eq!(s.body_velocity(None), [1.0, 0.0, 0.0]);
        assert_eq!(s.body_velocity(HardLeft), [1.0, 2.5, 0.0], "2 x 1.5 clamped to 2.5");
        assert_eq!(s.body_velocity(Left), [1.0, 1.5, 0.0]);
        assert_eq!(s.body_velocity(Right), [1.0, -1.5, 0.0]);
        assert_eq!(s.body_velocity(Up), [1.0, 0.0, 2.0]);
        assert_eq!(s.body_velocity(Down), [1.0, 0.0, -2.0]);
        assert!(s.validate().is_ok());
        assert!(ActionSpeeds { hard_factor: 0.0, ..s }.validate().unwrap_err().contains("hard_factor"));
        assert!(ActionSpeeds { vertical_mps: f64::NAN, ..s }.validate().unwrap_err().contains("vertical_mps"));
    }
}
