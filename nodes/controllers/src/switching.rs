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
//! A small eh under the policy does not mean a steady plume: the policy keeps a swinging plume
//! centred by moving the drone sideways with it, and handing back to the PID then loses it again
//! (measured: under the policy in UH the RMS of eh falls to 0.08–0.17, below `pid_below`, and
//! `auto` switched back and forth every 5–10 s). So the hand-back also needs the drone to have
//! stopped moving sideways: the RMS of its lateral command while the plume is in view, smoothed over
//! [`LATERAL_SMOOTHING_S`] (the policy's left/right dither averages out, following a plume that
//! swings over tens of seconds does not), over `auto.lateral_window_s`, below
//! `auto.pid_below_lateral_mps`. How fast the drone moves sideways to stay in the plume is the
//! plume's own crosswind motion, whichever controller is flying.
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

/// Timestamped samples over a sliding window, and their RMS: what both of `auto`'s signals are.
#[derive(Debug, Clone, Default)]
struct RmsWindow {
    samples: VecDeque<(i64, f64)>,
}

impl RmsWindow {
    /// `v` at `t_ns`; samples older than `window_s` go. A time more than [`LATERAL_MAX_GAP_S`]
    /// before the newest sample's (a restarted simulation) starts the window afresh: the old
    /// run's samples would otherwise stay until the new time passed them; a sample less late
    /// than that (out of order) is dropped.
    fn push(&mut self, t_ns: i64, v: f64, window_s: f64) {
        if let Some(&(newest, _)) = self.samples.back() {
            if t_ns < newest {
                if (newest - t_ns) as f64 * 1e-9 <= LATERAL_MAX_GAP_S {
                    return;
                }
                self.samples.clear();
            }
        }
        self.samples.push_back((t_ns, v));
        let oldest = t_ns - (window_s * 1e9) as i64;
        while self.samples.front().is_some_and(|(t, _)| *t < oldest) {
            self.samples.pop_front();
        }
    }

    fn len(&self) -> usize {
        self.samples.len()
    }

    /// The oldest and the newest sample's times.
    fn span(&self) -> Option<(i64, i64)> {
        Some((self.samples.front()?.0, self.samples.back()?.0))
    }

    fn rms(&self) -> f64 {
        (self.samples.iter().map(|s| s.1 * s.1).sum::<f64>() / self.samples.len().max(1) as f64).sqrt()
    }

    fn clear(&mut self) {
        self.samples.clear();
    }
}

/// The RMS of eh over a sliding window of segments, a segment without smoke counting as
/// [`LOST_ERROR`].
#[derive(Debug, Clone, Default)]
pub struct Unsteadiness {
    window: RmsWindow,
}

/// Fewest samples in the window for the signal to be defined (a third of a second of segments at
/// 30 Hz; a 5 s window normally holds 150).
const MIN_SAMPLES: usize = 10;

impl Unsteadiness {
    /// A segment's eh at `t_ns` (`None`: no smoke in it); samples older than `window_s` go.
    pub fn add(&mut self, t_ns: i64, eh: Option<f64>, window_s: f64) {
        self.window.push(t_ns, eh.unwrap_or(LOST_ERROR), window_s);
    }

    /// The signal, once the window holds enough samples.
    pub fn value(&self) -> Option<f64> {
        (self.window.len() >= MIN_SAMPLES).then(|| self.window.rms())
    }

    pub fn clear(&mut self) {
        self.window.clear();
    }
}

/// Time constant of the first-order smoothing of the lateral command, s.
pub const LATERAL_SMOOTHING_S: f64 = 1.0;

/// The longest time between two samples, s: a longer gap (smoke lost, perception silent)
/// starts the window afresh, and the signal is undefined once its newest sample is older. It is
/// also how far short of the window the samples may span and still define it (the oldest goes
/// once it is older than the window; commands come at `rate_hz`, at least 1 Hz).
pub const LATERAL_MAX_GAP_S: f64 = 1.0;

/// The RMS of the smoothed lateral command over a sliding window: how fast the drone is being
/// moved sideways.
#[derive(Debug, Clone, Default)]
pub struct LateralMotion {
    smoothed: Option<(i64, f64)>,
    window: RmsWindow,
}

impl LateralMotion {
    /// A command's lateral speed (`left_mps`) sent at `t_ns`; samples older than `window_s` go.
    /// A time that goes back (a restarted simulation) or a gap longer than [`LATERAL_MAX_GAP_S`]
    /// starts the signal afresh.
    pub fn add(&mut self, t_ns: i64, left_mps: f64, window_s: f64) {
        let y = match self.smoothed {
            Some((t0, _)) if t_ns < t0 || (t_ns - t0) as f64 * 1e-9 > LATERAL_MAX_GAP_S => {
                self.clear();
                left_mps
            }
            Some((t0, _)) if t_ns == t0 => return,
            Some((t0, y0)) => y0 + (1.0 - (-((t_ns - t0) as f64 * 1e-9) / LATERAL_SMOOTHING_S).exp()) * (left_mps - y0),
            None => left_mps,
        };
        self.smoothed = Some((t_ns, y));
        self.window.push(t_ns, y, window_s);
    }

    /// The signal at `now_ns`, m/s: defined while the samples span the window (less
    /// [`LATERAL_MAX_GAP_S`]) without a longer gap, the newest no older than that gap.
    pub fn value(&self, now_ns: i64, window_s: f64) -> Option<f64> {
        let (first, last) = self.window.span()?;
        let s = |ns: i64| ns as f64 * 1e-9;
        if s(last - first) < window_s - LATERAL_MAX_GAP_S || s(now_ns - last) > LATERAL_MAX_GAP_S {
            return None;
        }
        Some(self.window.rms())
    }

    pub fn clear(&mut self) {
        self.smoothed = None;
        self.window.clear();
    }
}

/// The `auto` rule's verdict: switch to `to`, because `reason`.
#[derive(Debug, Clone, PartialEq)]
pub struct Switch {
    pub to: Kind,
    pub reason: String,
}

/// `auto`: the controller the signals ask for, with hysteresis and a least dwell. `signal` is the
/// RMS of eh ([`Unsteadiness`]), `lateral_mps` the drone's sideways motion ([`LateralMotion`]);
/// the hand-back to the PID needs both defined and low.
pub fn auto_choice(p: &AutoParams, active: Kind, signal: Option<f64>, lateral_mps: Option<f64>, since_switch_s: f64) -> Option<Switch> {
    let s = signal?;
    if since_switch_s < p.min_dwell_s {
        return None;
    }
    match (active, lateral_mps) {
        (Kind::Pid, _) if s > p.drl_above => {
            Some(Switch { to: Kind::Drl, reason: format!("auto: plume unsteady (RMS of eh {s:.3} > drl_above {})", p.drl_above) })
        }
        (Kind::Drl, Some(l)) if s < p.pid_below && l < p.pid_below_lateral_mps => Some(Switch {
            to: Kind::Pid,
            reason: format!(
                "auto: plume steady (RMS of eh {s:.3} < pid_below {}, lateral {l:.2} m/s < pid_below_lateral_mps {})",
                p.pid_below, p.pid_below_lateral_mps
            ),
        }),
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
        // a segment a little late (out of order) is dropped, not a restart
        let before = u.value();
        u.add(21 * S - S / 2, Some(0.5), 5.0);
        assert_eq!(u.value(), before);
        // a time that goes back (the simulation restarted) starts afresh: 10 centred segments
        // from 0 read 0, not 21 s of the old run's errors
        for i in 0..10 {
            u.add(i * S / 30, Some(0.0), 5.0);
        }
        assert_eq!(u.value(), Some(0.0));
    }

    #[test]
    fn auto_switches_with_hysteresis_and_dwell() {
        let p = AutoParams { window_s: 5.0, drl_above: 0.1, pid_below: 0.05, min_dwell_s: 5.0, lateral_window_s: 15.0, pid_below_lateral_mps: 0.4 };
        let still = Some(0.1);
        assert_eq!(auto_choice(&p, Kind::Pid, None, still, 100.0), None, "no signal yet");
        assert_eq!(auto_choice(&p, Kind::Pid, Some(0.08), still, 100.0), None, "between the thresholds the PID stays");
        assert_eq!(auto_choice(&p, Kind::Drl, Some(0.08), still, 100.0), None, "and so does the policy");
        assert_eq!(auto_choice(&p, Kind::Pid, Some(0.2), still, 4.9), None, "too soon after the last switch");
        assert_eq!(auto_choice(&p, Kind::Drl, Some(0.01), still, 4.9), None, "either way");
        let s = auto_choice(&p, Kind::Pid, Some(0.2), None, 5.0).unwrap();
        assert_eq!(s.to, Kind::Drl, "the hand-over needs only the error");
        assert!(s.reason.contains("unsteady") && s.reason.contains("0.200"), "{}", s.reason);
        let back = auto_choice(&p, Kind::Drl, Some(0.01), still, 6.0).unwrap();
        assert_eq!(back.to, Kind::Pid);
        assert!(back.reason.contains("lateral 0.10 m/s"), "{}", back.reason);
        // the policy holding a swinging plume centred: small eh, the drone moving sideways
        assert_eq!(auto_choice(&p, Kind::Drl, Some(0.01), Some(0.5), 100.0), None, "still following a moving plume");
        assert_eq!(auto_choice(&p, Kind::Drl, Some(0.01), None, 100.0), None, "no lateral signal yet");
    }

    #[test]
    fn the_lateral_motion_is_the_rms_of_the_smoothed_lateral_command() {
        let mut l = LateralMotion::default();
        let at = |i: i64| i * S / 20;
        // 20 Hz commands alternating ±1.5 m/s (a policy dithering about a steady plume)
        for i in 0..400 {
            l.add(at(i), if i % 2 == 0 { 1.5 } else { -1.5 }, 10.0);
            if i < 180 {
                assert_eq!(l.value(at(i), 10.0), None, "the samples span less than the window");
            }
        }
        let dither = l.value(at(399), 10.0).unwrap();
        assert!(dither < 0.1, "dither averages out: {dither}");
        // then 1.5 m/s to the left, held for 20 s (following a plume that swings): the window fills with it
        for i in 400..800 {
            l.add(at(i), 1.5, 10.0);
        }
        let follow = l.value(at(799), 10.0).unwrap();
        assert!((follow - 1.5).abs() < 0.01, "{follow}");
        // a repeated stamp adds nothing; a newest sample older than the longest gap is stale
        l.add(at(799), -2.5, 10.0);
        assert_eq!(l.value(at(799), 10.0), Some(follow));
        assert_eq!(l.value(at(799 + 21), 10.0), None, "stale");
        // a gap of 3 s (the smoke lost) starts the window afresh: 5 s of still commands are not a window
        for i in 860..960 {
            l.add(at(i), 0.0, 10.0);
        }
        assert_eq!(l.value(at(959), 10.0), None, "5 s since the gap");
        // a time that goes back starts afresh too: 10 s of still commands from 0 read 0, not the old motion
        for i in 0..=200 {
            l.add(at(i), 0.0, 10.0);
        }
        assert_eq!(l.value(at(200), 10.0), Some(0.0));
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
