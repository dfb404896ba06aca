//! Choosing between the PID and the policy: the operator's choice (`pid`, `drl`, `auto`), the
//! `auto` rule, and the ramp that makes every switch bumpless.
//!
//! `auto` watches how hard the plume is to keep in view from what perception sees: the RMS of the
//! segments' eh over the last `auto.window_s`, a segment without smoke counting as the largest
//! error ([`LOST_ERROR`]). A steady plume is tracked well by the PID (the paper's S and UL: PID and
//! DRL within a point of each other): eh stays small. A plume that swings faster than the PID's
//! lateral command follows leaves eh large and the smoke often out of view (UH, U3D, where the
//! paper's DRL is 16 points better). The PID hands over to the policy when the signal rises above
//! `auto.drl_above`, and takes back when it falls below `auto.pid_below`; the gap between them
//! (hysteresis) and a least time between switches (`auto.min_dwell_s`) keep it from chattering.
//!
//! Measured before choosing this signal (docs/results.md): the standard deviation of the valid
//! segments' eh under the PID does not tell S from UH (median 0.05 in S, 0.03 in UH over seeds
//! 101–103), because in UH the smoke is out of view most of the time and the segments that remain
//! are the few the PID still centres.
use std::collections::VecDeque;

use crate::params::AutoParams;
use crate::pid::BodyVelocity;

/// The two controllers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Pid,
    Drl,
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::Pid => "pid",
            Kind::Drl => "drl",
        }
    }
}

/// What the operator chose.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    Fixed(Kind),
    Auto,
}

impl Mode {
    pub fn parse(name: &str) -> Option<Mode> {
        match name {
            "pid" => Some(Mode::Fixed(Kind::Pid)),
            "drl" => Some(Mode::Fixed(Kind::Drl)),
            "auto" => Some(Mode::Auto),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Mode::Fixed(k) => k.name(),
            Mode::Auto => "auto",
        }
    }
}

/// The error a segment without smoke counts as: the plume at the image's edge, |eh| = 0.5.
pub const LOST_ERROR: f64 = 0.5;

/// The RMS of eh over a sliding window of segments, a segment without smoke counting as
/// [`LOST_ERROR`].
#[derive(Debug, Clone, Default)]
pub struct Unsteadiness {
    samples: VecDeque<(i64, f64)>,
}

/// Fewest samples in the window for the signal to be defined (a third of a second of segments at
/// 30 Hz; a 5 s window normally holds 150).
const MIN_SAMPLES: usize = 10;

impl Unsteadiness {
    /// A segment's eh at `t_ns` (`None`: no smoke in it); samples older than `window_s` go.
    pub fn add(&mut self, t_ns: i64, eh: Option<f64>, window_s: f64) {
        self.samples.push_back((t_ns, eh.unwrap_or(LOST_ERROR)));
        let oldest = t_ns - (window_s * 1e9) as i64;
        while self.samples.front().is_some_and(|(t, _)| *t < oldest) {
            self.samples.pop_front();
        }
    }

    /// The signal, once the window holds enough samples.
    pub fn value(&self) -> Option<f64> {
        let n = self.samples.len();
        if n < MIN_SAMPLES {
            return None;
        }
        Some((self.samples.iter().map(|s| s.1 * s.1).sum::<f64>() / n as f64).sqrt())
    }

    pub fn clear(&mut self) {
        self.samples.clear();
    }
}

/// The `auto` rule's verdict: switch to `to`, because `reason`.
#[derive(Debug, Clone, PartialEq)]
pub struct Switch {
    pub to: Kind,
    pub reason: String,
}

/// `auto`: the controller the unsteadiness signal asks for, with hysteresis and a least dwell.
pub fn auto_choice(p: &AutoParams, active: Kind, signal: Option<f64>, since_switch_s: f64) -> Option<Switch> {
    let s = signal?;
    if since_switch_s < p.min_dwell_s {
        return None;
    }
    match active {
        Kind::Pid if s > p.drl_above => Some(Switch { to: Kind::Drl, reason: format!("auto: plume unsteady (RMS of eh {s:.3} > drl_above {})", p.drl_above) }),
        Kind::Drl if s < p.pid_below => Some(Switch { to: Kind::Pid, reason: format!("auto: plume steady (RMS of eh {s:.3} < pid_below {})", p.pid_below) }),
        _ => None,
    }
}

/// A bumpless switch: from the old controller's last command to the new one's, linearly over
/// `blend_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Blend {
    from: BodyVelocity,
    start_ns: i64,
    blend_ns: i64,
}

impl Blend {
    pub fn new(from: BodyVelocity, start_ns: i64, blend_s: f64) -> Blend {
        Blend { from, start_ns, blend_ns: (blend_s * 1e9) as i64 }
    }

    /// The command at `now_ns` given the new controller's `target`; `None` once the ramp is over.
    pub fn apply(&self, target: BodyVelocity, now_ns: i64) -> Option<BodyVelocity> {
        let f = if self.blend_ns <= 0 { 1.0 } else { (now_ns - self.start_ns) as f64 / self.blend_ns as f64 };
        if f >= 1.0 {
            return None;
        }
        let f = f.max(0.0);
        let mix = |a: f64, b: f64| a + (b - a) * f;
        Some(BodyVelocity {
            forward_mps: mix(self.from.forward_mps, target.forward_mps),
            left_mps: mix(self.from.left_mps, target.left_mps),
            up_mps: mix(self.from.up_mps, target.up_mps),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: i64 = 1_000_000_000;

    #[test]
    fn the_signal_is_the_rms_of_eh_over_the_window_with_lost_smoke_the_largest_error() {
        let mut u = Unsteadiness::default();
        for i in 0..9 {
            u.add(i * S / 30, Some(0.0), 5.0);
        }
        assert_eq!(u.value(), None, "too few samples");
        u.add(S, Some(0.0), 5.0);
        assert_eq!(u.value(), Some(0.0));
        // alternating ±0.2 for 10 s: the first second's samples leave the 5 s window
        for i in 0..300 {
            u.add(S + (i + 1) * S / 30, Some(if i % 2 == 0 { 0.2 } else { -0.2 }), 5.0);
        }
        assert!((u.value().unwrap() - 0.2).abs() < 1e-9);
        // then smoke lost in every other segment: sqrt((0.2² + 0.5²) / 2)
        for i in 0..300 {
            u.add(11 * S + (i + 1) * S / 30, if i % 2 == 0 { Some(0.2) } else { None }, 5.0);
        }
        assert!((u.value().unwrap() - (0.145f64).sqrt()).abs() < 0.005, "{:?}", u.value());
    }

    #[test]
    fn auto_switches_with_hysteresis_and_dwell() {
        let p = AutoParams { window_s: 5.0, drl_above: 0.1, pid_below: 0.05, min_dwell_s: 5.0 };
        assert_eq!(auto_choice(&p, Kind::Pid, None, 100.0), None, "no signal yet");
        assert_eq!(auto_choice(&p, Kind::Pid, Some(0.08), 100.0), None, "between the thresholds the PID stays");
        assert_eq!(auto_choice(&p, Kind::Drl, Some(0.08), 100.0), None, "and so does the policy");
        assert_eq!(auto_choice(&p, Kind::Pid, Some(0.2), 4.9), None, "too soon after the last switch");
        let s = auto_choice(&p, Kind::Pid, Some(0.2), 5.0).unwrap();
        assert_eq!(s.to, Kind::Drl);
        assert!(s.reason.contains("unsteady") && s.reason.contains("0.200"), "{}", s.reason);
        assert_eq!(auto_choice(&p, Kind::Drl, Some(0.01), 6.0).unwrap().to, Kind::Pid);
    }

    #[test]
    fn a_blend_ramps_from_the_old_command_to_the_new() {
        let from = BodyVelocity { forward_mps: 1.0, left_mps: -1.5, up_mps: 0.0 };
        let to = BodyVelocity { forward_mps: 1.0, left_mps: 2.5, up_mps: 2.0 };
        let b = Blend::new(from, 10 * S, 0.5);
        assert_eq!(b.apply(to, 10 * S), Some(from));
        let mid = b.apply(to, 10 * S + S / 4).unwrap();
        assert!((mid.left_mps - 0.5).abs() < 1e-9 && (mid.up_mps - 1.0).abs() < 1e-9, "{mid:?}");
        assert_eq!(b.apply(to, 10 * S + S / 2), None, "over: the new controller alone");
        assert_eq!(Blend::new(from, 0, 0.0).apply(to, 0), None, "no ramp");
    }
}
