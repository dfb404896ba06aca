//! The node's behaviour over time, with no DDS in it: what `plume_controller` publishes in
//! answer to each input and each tick of its timer. The runtime calls these handlers; tests call
//! them with scripted event streams.
//!
//! Two controllers, one active ([`crate::switching`]): the PID runs on every segment and the
//! policy's observation is kept from every mask whichever is active, so that a switch finds the
//! other one ready. With the PID active a command goes out as soon as a segment is taken (no wait
//! for a timer), so the command follows perception's rate; with the policy active, on each of its
//! decisions (`drl.rate_hz`, on the newest mask). The timer at `rate_hz` repeats the last decision
//! when nothing went out for a period: it keeps the stream alive at 20 Hz while perception or the
//! policy is slower, and it is where smoke-lost and no-input take effect when no input comes to
//! trigger them. A switch — the operator's (`controller/select`) or `auto`'s — ramps the command
//! from the old controller's to the new one's over `switch_blend_s`.
use plume_interfaces::diagnostic_msgs::DiagnosticStatus;
use plume_interfaces::plume_msgs::{ControllerAction, SelectControllerResponse, SmokeSegment};
use plume_interfaces::sensor_msgs::Image;
use plume_runtime::clock::out_of_date;
use plume_runtime::diagnostics::{kv, RateMonitor};

use crate::drl::{Decision, Drl};
use crate::params::ControllerParams;
use crate::pid::BodyVelocity;
use crate::policy::{Policy, PolicyError};
use crate::switching::{auto_choice, Blend, Kind, LateralMotion, Mode, Unsteadiness};
use crate::tracker::{InputError, Status, Tracker};

/// A repeat is due when the last command is older than this fraction of a period (a command
/// that went out just before the tick is not sent again).
const REPEAT_AFTER: f64 = 0.9;
/// Window of the command rate shown in `/diagnostics`, s.
const RATE_WINDOW_S: f64 = 5.0;

/// One step's decision, by whichever controller is active.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    pub status: Status,
    pub command: BodyVelocity,
    /// The errors the command was made on (the last valid segment's or mask's; 0 before any).
    pub eh: f64,
    pub ev: f64,
    pub controller: Kind,
    /// The policy's decision the command comes from (DRL).
    pub decision: Option<Decision>,
}

/// The policy and its observation, when a policy is loaded.
struct DrlSide {
    drl: Drl,
    policy: Box<dyn Policy + Send>,
}

/// The controller node's state between events.
pub struct ControllerNode {
    params: ControllerParams,
    tracker: Tracker,
    drl: Option<DrlSide>,
    /// Why the policy is not there, when it is not (said when drl or auto is asked for).
    drl_unavailable: String,
    mode: Mode,
    active: Kind,
    /// Why `active` is the active controller (the last switch's reason).
    reason: String,
    switched_ns: Option<i64>,
    blend: Option<Blend>,
    last_command: BodyVelocity,
    unsteadiness: Unsteadiness,
    lateral: LateralMotion,
    period_ns: i64,
    last_sent_ns: Option<i64>,
    last_status: Option<&'static str>,
    rate: RateMonitor,
    segments: u64,
    masks: u64,
    bad_segments: u64,
    bad_masks: u64,
    decisions: u64,
    policy_errors: u64,
    switches: u64,
    inference_ms: Vec<f32>,
    last_error: String,
}

/// Inference times kept for the diagnostics' percentiles.
const INFERENCE_WINDOW: usize = 200;

impl ControllerNode {
    /// `name` is the node's name (for its `/diagnostics` status names). `policy` is the loaded
    /// policy, or why there is none; `controller` = `drl` or `auto` needs one.
    pub fn new(params: ControllerParams, name: &str, policy: Result<Box<dyn Policy + Send>, String>) -> Result<ControllerNode, String> {
        let mode = Mode::parse(&params.controller).ok_or_else(|| format!("controller: expected pid, drl or auto, got '{}'", params.controller))?;
        let (drl, drl_unavailable) = match policy {
            Ok(policy) => {
                let (stack, side) = policy.input();
                (Some(DrlSide { drl: Drl::new(&params.drl, stack, side), policy }), String::new())
            }
            Err(why) => (None, why),
        };
        if mode != Mode::Fixed(Kind::Pid) && drl.is_none() {
            return Err(format!("controller {}: no policy ({drl_unavailable})", params.controller));
        }
        // `auto` from the start flies the policy until the plume has shown itself steady: on the
        // calibration seeds a PID start cost 1.6 points of t_R in UH (docs/results.md)
        let active = if mode == Mode::Fixed(Kind::Pid) { Kind::Pid } else { Kind::Drl };
        let rate_hz = params.rate_hz;
        Ok(ControllerNode {
            tracker: Tracker::new(params.clone()),
            drl,
            drl_unavailable,
            mode,
            active,
            reason: format!("controller parameter: {}", params.controller),
            switched_ns: None,
            blend: None,
            last_command: BodyVelocity::default(),
            unsteadiness: Unsteadiness::default(),
            lateral: LateralMotion::default(),
            period_ns: (1e9 / rate_hz) as i64,
            last_sent_ns: None,
            last_status: None,
            rate: RateMonitor::new(format!("{name}: commands"), 0.8 * rate_hz, f64::INFINITY, RATE_WINDOW_S),
            segments: 0,
            masks: 0,
            bad_segments: 0,
            bad_masks: 0,
            decisions: 0,
            policy_errors: 0,
            switches: 0,
            inference_ms: Vec::new(),
            last_error: String::new(),
            params,
        })
    }

    /// New parameters at run time: the tracker's gains, speeds, limits and timeouts, the policy's
    /// action speeds and sampling, `auto`'s thresholds, and the repeat period (`rate_hz`).
    pub fn set_params(&mut self, params: ControllerParams, name: &str) {
        let rate_hz = params.rate_hz;
        if (1e9 / rate_hz) as i64 != self.period_ns {
            self.period_ns = (1e9 / rate_hz) as i64;
            self.rate = RateMonitor::new(format!("{name}: commands"), 0.8 * rate_hz, f64::INFINITY, RATE_WINDOW_S);
        }
        if let Some(d) = self.drl.as_mut() {
            d.drl.set_params(&params.drl);
        }
        self.tracker.set_params(params.clone());
        self.params = params;
    }

    pub fn tracker(&self) -> &Tracker {
        &self.tracker
    }

    /// The active controller.
    pub fn active(&self) -> Kind {
        self.active
    }

    /// What the operator chose.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Why the active controller is active.
    pub fn reason(&self) -> &str {
        &self.reason
    }

    /// The active controller as the mission state shows it: `pid`, `drl`, `auto(pid)`, `auto(drl)`.
    pub fn label(&self) -> String {
        match self.mode {
            Mode::Fixed(k) => k.name().to_owned(),
            Mode::Auto => format!("auto({})", self.active.name()),
        }
    }

    /// `auto`'s unsteadiness signal now (the RMS of eh over `auto.window_s`), once defined.
    pub fn unsteadiness(&self) -> Option<f64> {
        self.unsteadiness.value()
    }

    /// `auto`'s lateral motion now (the RMS of the smoothed lateral command over
    /// `auto.lateral_window_s`), m/s, once defined.
    pub fn lateral_motion(&self, now_ns: i64) -> Option<f64> {
        self.lateral.value(now_ns, self.params.auto.lateral_window_s)
    }

    /// The policy's input, `(frame_stack, side)`, when a policy is loaded.
    pub fn policy_input(&self) -> Option<(usize, usize)> {
        self.drl.as_ref().map(|d| d.policy.input())
    }

    /// The observation the policy would be given now (empty without a policy or before smoke).
    pub fn observation(&self) -> Vec<u8> {
        self.drl.as_ref().map_or_else(Vec::new, |d| d.drl.observation())
    }

    fn drl_step(&self, d: &Drl, now_ns: i64) -> Step {
        let max_age_ns = (self.params.max_input_age_s * 1e9) as i64;
        let status = match d.newest() {
            None => Status::NoInput,
            Some(m) if out_of_date(now_ns, m.stamp_ns, max_age_ns) => Status::NoInput,
            Some(m) if m.segment.valid => Status::Tracking,
            Some(_) => Status::Lost { for_s: d.lost_for_s(now_ns) },
        };
        let limits = self.tracker.limits();
        let command = match status {
            Status::Tracking => limits.clamp(d.command()),
            // as in training: slow forward, no lateral or vertical move
            Status::Lost { .. } => limits.clamp(BodyVelocity { forward_mps: self.params.lost.forward_mps, left_mps: 0.0, up_mps: 0.0 }),
            Status::NoInput => BodyVelocity::default(),
        };
        let seg = d.last().map(|x| x.segment).or(d.newest().map(|m| m.segment));
        let (eh, ev) = seg.filter(|s| s.valid).map_or((0.0, 0.0), |s| (s.eh(), s.ev()));
        // a decision is what flies only while tracking: lost or without input, the command is
        // the creep forward or the hover, and `controller/action` names no action for it
        let decision = d.last().copied().filter(|_| status == Status::Tracking);
        Step { status, command, eh, ev, controller: Kind::Drl, decision }
    }

    /// The active controller's decision at `now_ns`, before any blend.
    fn step_now(&self, now_ns: i64) -> Step {
        match (self.active, self.drl.as_ref()) {
            (Kind::Drl, Some(d)) => self.drl_step(&d.drl, now_ns),
            _ => {
                let t = self.tracker.step(now_ns);
                Step { status: t.status, command: t.command, eh: t.eh, ev: t.ev, controller: Kind::Pid, decision: None }
            }
        }
    }

    fn send(&mut self, now_ns: i64) -> Step {
        self.forget_a_switch_ahead(now_ns);
        let mut step = self.step_now(now_ns);
        if let Some(b) = self.blend {
            match b.apply(step.command, now_ns) {
                Some(c) => step.command = c,
                None => self.blend = None,
            }
        }
        self.last_sent_ns = Some(now_ns);
        self.last_command = step.command;
        // only a command made on a plume in view says how fast the plume moves: hovering without
        // input or creeping forward with the smoke lost commands no lateral speed at all
        if step.status == Status::Tracking {
            self.lateral.add(now_ns, step.command.left_mps, self.params.auto.lateral_window_s);
        }
        self.rate.tick(now_ns);
        step
    }

    fn refuse(&mut self, e: InputError) -> InputError {
        match e {
            InputError::Segment(_) => self.bad_segments += 1,
            InputError::Mask(_) => self.bad_masks += 1,
        }
        self.last_error = e.to_string();
        e
    }

    /// Makes `to` the active controller, ramping from the last command. A switch to the policy
    /// decides at once on the newest mask, so the ramp aims at a current action.
    fn switch(&mut self, to: Kind, reason: String, now_ns: i64) {
        self.reason = reason;
        if to == self.active {
            return;
        }
        self.active = to;
        self.switched_ns = Some(now_ns);
        self.switches += 1;
        if self.last_sent_ns.is_some() {
            self.blend = Some(Blend::new(self.last_command, now_ns, self.params.switch_blend_s));
        }
        if to == Kind::Drl {
            if let Err(e) = self.decide(now_ns, true) {
                self.policy_failed(&e, now_ns);
            }
        }
    }

    /// The PID takes over from a failed policy; a fixed `drl` becomes `pid` (what flies), `auto`
    /// stays `auto`, on the PID.
    fn policy_failed(&mut self, e: &PolicyError, now_ns: i64) {
        self.policy_errors += 1;
        self.last_error = e.to_string();
        if self.mode == Mode::Fixed(Kind::Drl) {
            self.mode = Mode::Fixed(Kind::Pid);
        }
        self.switch(Kind::Pid, format!("policy failed ({e}): the PID took over"), now_ns);
    }

    fn decide(&mut self, _now_ns: i64, force: bool) -> Result<Option<Decision>, PolicyError> {
        let Some(d) = self.drl.as_mut() else { return Ok(None) };
        let out = d.drl.decide(d.policy.as_mut(), force)?;
        if let Some(x) = &out {
            self.decisions += 1;
            if self.inference_ms.len() == INFERENCE_WINDOW {
                self.inference_ms.remove(0);
            }
            self.inference_ms.push(x.inference_ms);
        }
        Ok(out)
    }

    fn since_switch_s(&self, now_ns: i64) -> f64 {
        self.switched_ns.map_or(f64::INFINITY, |t| (now_ns - t) as f64 * 1e-9)
    }

    /// A last switch ahead of `now_ns` means time went back (a restarted simulation): it, and the
    /// ramp it began, belong to the old run and are forgotten, as the signals start afresh then.
    fn forget_a_switch_ahead(&mut self, now_ns: i64) {
        if self.switched_ns.is_some_and(|t| t > now_ns) {
            self.switched_ns = None;
            self.blend = None;
        }
    }

    /// A `smoke/segment` at `now_ns`: the PID's decision on it, to publish now, when the PID is
    /// active. A refused segment changes nothing and publishes nothing.
    pub fn on_segment(&mut self, s: &SmokeSegment, now_ns: i64) -> Result<Option<Step>, InputError> {
        self.segments += 1;
        self.tracker.on_segment(s).map_err(|e| self.refuse(e))?;
        self.forget_a_switch_ahead(now_ns);
        self.unsteadiness.add(s.header.stamp.as_nanos(), s.valid.then_some(f64::from(s.eh)), self.params.auto.window_s);
        if self.mode == Mode::Auto {
            if let Some(sw) = auto_choice(&self.params.auto, self.active, self.unsteadiness.value(), self.lateral_motion(now_ns), self.since_switch_s(now_ns)) {
                self.switch(sw.to, sw.reason, now_ns);
            }
        }
        Ok((self.active == Kind::Pid).then(|| self.send(now_ns)))
    }

    /// A `smoke/mask`: checked, and reduced into the policy's observation (whichever controller
    /// is active).
    pub fn on_mask(&mut self, m: &Image) -> Result<(), InputError> {
        self.masks += 1;
        self.tracker.check_mask(m).map_err(|e| self.refuse(e))?;
        if let Some(d) = self.drl.as_mut() {
            d.drl.on_mask(m);
        }
        Ok(())
    }

    /// The policy's timer (`drl.rate_hz`): with the policy active, its decision on the newest
    /// mask, to publish now (`None` when no mask came since the last). A failing policy hands
    /// over to the PID and the error comes back for the log.
    pub fn on_decision_timer(&mut self, now_ns: i64) -> Result<Option<Step>, PolicyError> {
        if self.active != Kind::Drl {
            return Ok(None);
        }
        match self.decide(now_ns, false) {
            Ok(Some(_)) => Ok(Some(self.send(now_ns))),
            Ok(None) => Ok(None),
            Err(e) => {
                self.policy_failed(&e, now_ns);
                Err(e)
            }
        }
    }

    /// The timer at `rate_hz`: the decision to repeat, if nothing went out for a period (or the
    /// last went out at a time ahead: time went back).
    pub fn on_timer(&mut self, now_ns: i64) -> Option<Step> {
        let quiet = self.last_sent_ns.is_none_or(|t| now_ns < t || (now_ns - t) as f64 >= REPEAT_AFTER * self.period_ns as f64);
        quiet.then(|| self.send(now_ns))
    }

    /// The status name when it differs from the last one reported (for a log line).
    pub fn status_change(&mut self, step: &Step) -> Option<&'static str> {
        let name = step.status.name();
        (self.last_status != Some(name)).then(|| {
            self.last_status = Some(name);
            name
        })
    }

    /// `controller/action` for a step.
    pub fn action(&self, step: &Step) -> ControllerAction {
        let d = step.decision.filter(|_| step.controller == Kind::Drl);
        ControllerAction {
            header: Default::default(),
            controller: step.controller.name().to_owned(),
            action: d.map_or(ControllerAction::ACTION_CONTINUOUS, |d| d.action as u8),
            forward_mps: step.command.forward_mps as f32,
            left_mps: step.command.left_mps as f32,
            up_mps: step.command.up_mps as f32,
            eh: step.eh as f32,
            ev: step.ev as f32,
            smoke_visible: step.status == Status::Tracking,
            inference_ms: d.map_or(0.0, |d| d.inference_ms),
            mode: self.mode.name().to_owned(),
            probabilities: d.map_or_else(Vec::new, |d| d.probabilities.to_vec()),
            switch_reason: self.reason.clone(),
        }
    }

    /// `controller/select` at `now_ns`: `pid` always; `drl` and `auto` when a policy is loaded.
    pub fn select(&mut self, name: &str, now_ns: i64) -> SelectControllerResponse {
        let Some(mode) = Mode::parse(name) else {
            return SelectControllerResponse {
                success: false,
                message: format!("unknown controller '{name}': expected pid, drl or auto"),
                active: self.label(),
            };
        };
        if mode != Mode::Fixed(Kind::Pid) && self.drl.is_none() {
            return SelectControllerResponse {
                success: false,
                message: format!("{name}: not available — no policy ({}); {} stays active", self.drl_unavailable, self.label()),
                active: self.label(),
            };
        }
        self.mode = mode;
        match mode {
            Mode::Fixed(k) => self.switch(k, format!("operator selected {name}"), now_ns),
            Mode::Auto => {
                // auto starts from what is active, and waits a dwell before its first switch
                self.reason = format!("operator selected auto ({} active)", self.active.name());
                self.switched_ns = Some(now_ns);
            }
        }
        if self.mode != mode {
            // the policy failed on the switch's first decision
            return SelectControllerResponse { success: false, message: format!("{name}: {}", self.reason), active: self.label() };
        }
        SelectControllerResponse { success: true, message: format!("{} active", self.label()), active: self.label() }
    }

    /// The node's `/diagnostics` statuses at `now_ns`.
    pub fn diagnostics(&mut self, now_ns: i64, name: &str, hardware_id: &str) -> Vec<DiagnosticStatus> {
        let step = self.step_now(now_ns);
        let bad = self.bad_segments + self.bad_masks + self.policy_errors;
        let mut sorted = self.inference_ms.clone();
        sorted.sort_by(f32::total_cmp);
        let pct = |q: f64| sorted.get(((sorted.len().max(1) - 1) as f64 * q).round() as usize).map_or("—".to_owned(), |v| format!("{v:.2}"));
        let inputs = DiagnosticStatus {
            level: if bad > 0 { DiagnosticStatus::WARN } else { DiagnosticStatus::OK },
            name: format!("{name}: inputs"),
            message: format!("{}: {}", self.label(), step.status.name()),
            hardware_id: hardware_id.to_owned(),
            values: vec![
                kv("controller", self.label()),
                kv("switch reason", self.reason.clone()),
                kv("status", step.status.name()),
                kv("unsteadiness (RMS of eh)", self.unsteadiness.value().map_or("—".into(), |v| format!("{v:.3}"))),
                kv("lateral motion m/s", self.lateral_motion(now_ns).map_or("—".into(), |v| format!("{v:.2}"))),
                kv("policy", if self.drl.is_some() { self.params.drl.model.clone() } else { format!("none ({})", self.drl_unavailable) }),
                kv("policy decisions", self.decisions.to_string()),
                kv("policy inference ms p50", pct(0.5)),
                kv("policy inference ms p99", pct(0.99)),
                kv("switches", self.switches.to_string()),
                kv("segments received", self.segments.to_string()),
                kv("masks received", self.masks.to_string()),
                kv("malformed segments", self.bad_segments.to_string()),
                kv("malformed masks", self.bad_masks.to_string()),
                kv("policy errors", self.policy_errors.to_string()),
                kv("last error", self.last_error.clone()),
            ],
        };
        vec![inputs, self.rate.status(now_ns, hardware_id)]
    }
}

#[cfg(test)]
mod tests {
    use plume_interfaces::builtin_interfaces::Time;
    use plume_interfaces::std_msgs::Header;

    use super::*;
    use crate::tracker::Status;

    const MS: i64 = 1_000_000;

    fn segment(t_ns: i64, cx: f32, valid: bool) -> SmokeSegment {
        SmokeSegment {
            header: Header::new(Time::from_nanos(t_ns), "camera"),
            valid,
            area_fraction: if valid { 0.1 } else { 0.0 },
            centroid_x: cx,
            centroid_y: 0.5,
            eh: cx - 0.5,
            ev: 0.0,
            image_width: 640,
            image_height: 480,
            ..Default::default()
        }
    }

    /// What the node publishes, in order, for a scripted stream of events.
    enum Ev {
        Segment(SmokeSegment),
        Tick,
    }

    fn run(node: &mut ControllerNode, events: Vec<(i64, Ev)>) -> Vec<(i64, Step)> {
        let mut out = Vec::new();
        for (t, e) in events {
            let step = match e {
                Ev::Segment(s) => node.on_segment(&s, t).ok().flatten(),
                Ev::Tick => node.on_timer(t),
            };
            out.extend(step.map(|s| (t, s)));
        }
        out
    }

    /// Segments at 30 Hz and the 20 Hz timer interleaved as a clock would, for `ms` ms from `t0`.
    fn stream(t0: i64, ms: i64, valid: bool, cx: f32, with_segments: bool) -> Vec<(i64, Ev)> {
        let mut ev = Vec::new();
        for t in (t0..t0 + ms * MS).step_by(MS as usize) {
            if with_segments && (t - t0) % (100 * MS / 3) < MS {
                ev.push((t, Ev::Segment(segment(t, cx, valid))));
            }
            if (t - t0) % (50 * MS) == 0 {
                ev.push((t, Ev::Tick));
            }
        }
        ev
    }

    #[test]
    fn each_segment_is_answered_at_once_and_the_timer_stays_quiet_meanwhile() {
        let mut n = ControllerNode::new(ControllerParams::default(), "c", Err("none in this test".into())).unwrap();
        let out = run(&mut n, stream(0, 1000, true, 0.7, true));
        // 30 segments in the second, each answered when it came; no timer repeats between them
        // (they are at most 34 ms apart, under a 50 ms period).
        assert_eq!(out.len(), 30, "{:?}", out.iter().map(|o| o.0 / MS).collect::<Vec<_>>());
        assert!(out.iter().all(|(_, s)| s.status == Status::Tracking));
        assert!((out[5].1.command.left_mps + 3.0 * 0.2).abs() < 1e-6, "{:?}", out[5].1);
    }

    #[test]
    fn the_timer_repeats_when_perception_is_slow_then_hovers_when_it_stops() {
        let mut n = ControllerNode::new(ControllerParams::default(), "c", Err("none in this test".into())).unwrap();
        let mut ev = stream(0, 200, true, 0.5, true);
        let last_segment_ns = ev.iter().filter(|(_, e)| matches!(e, Ev::Segment(_))).map(|(t, _)| *t).max().unwrap();
        ev.extend(stream(200 * MS, 1000, true, 0.5, false));
        let out = run(&mut n, ev);
        let after: Vec<_> = out.iter().filter(|(t, _)| *t > 200 * MS).collect();
        // Silent perception: the timer keeps the stream at 20 Hz (ticks at 250..=1150 ms)...
        assert_eq!(after.len(), 19, "{:?}", after.iter().map(|o| o.0 / MS).collect::<Vec<_>>());
        // ...tracking on the last segment until it is older than max_input_age_s (0.5 s), then hover.
        for (t, s) in after {
            let want = if t - last_segment_ns > 500 * MS { Status::NoInput } else { Status::Tracking };
            assert_eq!(s.status, want, "at {} ms", t / MS);
        }
    }

    #[test]
    fn smoke_lost_is_published_on_the_lost_segment_and_kept_however_long_it_lasts() {
        let mut n = ControllerNode::new(ControllerParams::default(), "c", Err("none in this test".into())).unwrap();
        let mut ev = stream(0, 300, true, 0.5, true);
        ev.extend(stream(300 * MS, 2600, false, 0.5, true));
        let out = run(&mut n, ev);
        let first_lost = out.iter().find(|(_, s)| s.status != Status::Tracking).unwrap();
        assert!(matches!(first_lost.1.status, Status::Lost { .. }), "{first_lost:?}");
        assert!(first_lost.0 <= 334 * MS, "lost answered at {} ms", first_lost.0 / MS);
        assert_eq!(first_lost.1.command.forward_mps, 0.5);
        let last = out.last().unwrap();
        assert!(matches!(last.1.status, Status::Lost { for_s } if for_s > 2.0), "{last:?}: the supervisor, not the controller, ends a long loss");
        assert_eq!(last.1.command.forward_mps, 0.5);
    }

    #[test]
    fn a_gain_set_at_run_time_acts_on_the_next_segment_and_the_rate_on_the_next_repeat() {
        let mut n = ControllerNode::new(ControllerParams::default(), "c", Err("none in this test".into())).unwrap();
        let before = n.on_segment(&segment(0, 0.7, true), 0).unwrap().unwrap();
        assert!((before.command.left_mps + 3.0 * 0.2).abs() < 1e-6, "{before:?}");
        let mut p = ControllerParams::default();
        p.pid.kh = 6.0;
        p.rate_hz = 10.0;
        n.set_params(p, "c");
        let after = n.on_segment(&segment(40 * MS, 0.7, true), 40 * MS).unwrap().unwrap();
        assert!((after.command.left_mps + 6.0 * 0.2).abs() < 1e-6, "{after:?}");
        // 10 Hz now: no repeat 60 ms after the last command, one at 100 ms.
        assert!(n.on_timer(100 * MS).is_none());
        assert!(n.on_timer(140 * MS).is_some());
    }

    #[test]
    fn a_refused_segment_publishes_nothing_and_is_counted() {
        let mut n = ControllerNode::new(ControllerParams::default(), "c", Err("none in this test".into())).unwrap();
        assert!(n.on_segment(&segment(0, f32::NAN, true), 0).is_err());
        assert!(n.on_timer(10 * MS).is_some_and(|s| s.status == Status::NoInput));
        let d = n.diagnostics(20 * MS, "c", "/c");
        let get = |k: &str| d[0].values.iter().find(|v| v.key == k).map(|v| v.value.clone());
        assert_eq!(get("malformed segments").as_deref(), Some("1"));
        assert!(get("last error").is_some_and(|e| e.starts_with("smoke/segment: centroid_x NaN")));
    }

    /// A policy that answers what it is told (`probs`, changeable), or fails when told to.
    struct Scripted {
        probs: std::sync::Arc<std::sync::Mutex<Option<[f32; 7]>>>,
    }

    impl Policy for Scripted {
        fn input(&self) -> (usize, usize) {
            (2, 16)
        }
        fn probabilities(&mut self, _obs: &[u8]) -> Result<[f32; 7], PolicyError> {
            self.probs.lock().unwrap().ok_or_else(|| PolicyError::Run("scripted failure".into()))
        }
    }

    type Probs = std::sync::Arc<std::sync::Mutex<Option<[f32; 7]>>>;

    fn with_policy(p: ControllerParams, first: [f32; 7]) -> (ControllerNode, Probs) {
        let probs = std::sync::Arc::new(std::sync::Mutex::new(Some(first)));
        let n = ControllerNode::new(p, "c", Ok(Box::new(Scripted { probs: probs.clone() }))).unwrap();
        (n, probs)
    }

    fn mask(t_ns: i64, cx: f64) -> Image {
        // a band of smoke 64 px wide centred at cx of a 320 x 320 mask
        let c = (cx * 320.0) as i64;
        let data = (0..320 * 320).map(|i| if ((i % 320) as i64 - c).abs() < 32 { 255 } else { 0 }).collect();
        Image { header: Header::new(Time::from_nanos(t_ns), "camera"), height: 320, width: 320, encoding: "mono8".into(), is_bigendian: 0, step: 320, data }
    }

    const HARD_LEFT: [f32; 7] = [0.0, 0.0, 0.9, 0.1, 0.0, 0.0, 0.0];
    const RIGHT: [f32; 7] = [0.1, 0.0, 0.0, 0.0, 0.8, 0.1, 0.0];

    /// Flies `n` from `t` to `until` on a plume centred at `cx`: masks and segments at 30 Hz, the
    /// policy's decisions at 10 Hz, the command timer at 20 Hz; the commands into `cmds`.
    fn fly(n: &mut ControllerNode, until: i64, cx: f32, t: &mut i64, cmds: &mut Vec<(i64, Step)>) {
        while *t < until {
            if *t % (100 * MS / 3) < MS {
                n.on_mask(&mask(*t, f64::from(cx))).unwrap();
                cmds.extend(n.on_segment(&segment(*t, cx, true), *t).unwrap().map(|s| (*t, s)));
            }
            if *t % (100 * MS) == 0 {
                // a failing policy's error is for the log; the PID takes over
                cmds.extend(n.on_decision_timer(*t).ok().flatten().map(|s| (*t, s)));
            }
            if *t % (50 * MS) == 0 {
                cmds.extend(n.on_timer(*t).map(|s| (*t, s)));
            }
            *t += MS;
        }
    }

    #[test]
    fn auto_from_the_parameter_starts_on_the_policy_and_selected_later_keeps_the_active_one() {
        let p = ControllerParams { controller: "auto".into(), ..ControllerParams::default() };
        let (n, _) = with_policy(p, RIGHT);
        assert_eq!((n.label().as_str(), n.reason()), ("auto(drl)", "controller parameter: auto"));
        let (mut n, _) = with_policy(ControllerParams::default(), RIGHT);
        assert!(n.select("auto", 0).success);
        assert_eq!(n.label(), "auto(pid)", "auto selected at run time starts from what is active");
    }

    #[test]
    fn hovering_without_input_does_not_count_as_a_plume_that_stopped_moving() {
        // auto from the parameter, on the policy; perception silent for 20 s (a full mission's
        // descent, in detect mode): the repeats hover, with no lateral speed
        let p = ControllerParams { controller: "auto".into(), ..ControllerParams::default() };
        let (mut n, _) = with_policy(p, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let mut t = 0;
        while t < 20_000 * MS {
            n.on_timer(t);
            t += 50 * MS;
        }
        assert_eq!(n.lateral_motion(t), None, "no tracking command yet");
        // then a steady plume in the centre, the policy holding still: the PID only once the
        // lateral motion has a window of tracking commands
        let (start, mut cmds) = (t, Vec::new());
        fly(&mut n, start + 13_500 * MS, 0.5, &mut t, &mut cmds);
        assert_eq!(n.label(), "auto(drl)", "less than a window of tracking is not enough: {:?}", n.lateral_motion(t));
        fly(&mut n, start + 30_000 * MS, 0.5, &mut t, &mut cmds);
        assert_eq!(n.label(), "auto(pid)", "{}", n.reason());
    }

    #[test]
    fn a_time_that_goes_back_does_not_hold_auto_to_the_old_runs_dwell() {
        // auto selected 60 s into a run (its dwell counts from then); the simulation restarts at
        // 0 with the plume far to the left: the hand-over comes on the new run's own signal,
        // not once the clock has passed 65 s again
        let (mut n, _) = with_policy(ControllerParams::default(), HARD_LEFT);
        assert!(n.select("auto", 60_000 * MS).success);
        let (mut t, mut cmds) = (0, Vec::new());
        fly(&mut n, 2_000 * MS, 0.1, &mut t, &mut cmds);
        assert_eq!(n.label(), "auto(drl)", "{}", n.reason());
        // nor later in the new run, when its clock passes the old switch: steady until 60.5 s,
        // then far to the left, the hand-over within 2 s (the old dwell would hold it to 65 s)
        let (mut n, _) = with_policy(ControllerParams::default(), HARD_LEFT);
        assert!(n.select("auto", 60_000 * MS).success);
        let mut t = 0;
        fly(&mut n, 60_500 * MS, 0.5, &mut t, &mut cmds);
        assert_eq!(n.label(), "auto(pid)", "a steady plume keeps the PID: {}", n.reason());
        fly(&mut n, 62_500 * MS, 0.1, &mut t, &mut cmds);
        assert_eq!(n.label(), "auto(drl)", "{}", n.reason());
    }

    #[test]
    fn the_timer_repeats_after_a_time_that_goes_back() {
        // the last command went out at 30 s; the simulation restarts at 0 with no input: the
        // timer keeps commanding (the hover), not silent until the clock passes 30 s again
        let mut n = ControllerNode::new(ControllerParams::default(), "c", Err("no policy".into())).unwrap();
        assert!(n.on_timer(30_000 * MS).is_some());
        let repeats = (0..20).filter_map(|i| n.on_timer(i * 50 * MS)).count();
        assert!(repeats >= 9, "{repeats} commands in the first second after the restart");
    }

    #[test]
    fn without_a_policy_drl_and_auto_are_refused_with_the_reason() {
        let mut n = ControllerNode::new(ControllerParams::default(), "c", Err("policy file models/x.onnx does not exist".into())).unwrap();
        for name in ["drl", "auto"] {
            let r = n.select(name, 0);
            assert!(!r.success && r.active == "pid" && r.message.contains("models/x.onnx"), "{r:?}");
        }
        let r = n.select("ppo", 0);
        assert!(!r.success && r.message.contains("unknown controller 'ppo'"), "{r:?}");
        assert!(n.select("pid", 0).success);
        let p = ControllerParams { controller: "drl".into(), ..ControllerParams::default() };
        let e = ControllerNode::new(p, "c", Err("no file".into())).err().unwrap();
        assert!(e.contains("controller drl: no policy (no file)"), "{e}");
    }

    #[test]
    fn the_policy_decides_at_its_rate_on_the_newest_mask_and_the_timer_keeps_20_hz() {
        let p = ControllerParams { controller: "drl".into(), ..ControllerParams::default() };
        let (mut n, _) = with_policy(p, HARD_LEFT);
        let mut out = Vec::new();
        for t in (0..1000 * MS).step_by(MS as usize) {
            if t % (100 * MS / 3) < MS {
                n.on_mask(&mask(t, 0.3)).unwrap();
                assert!(n.on_segment(&segment(t, 0.3, true), t).unwrap().is_none(), "the PID is not active");
            }
            if t % (100 * MS) == 0 {
                out.extend(n.on_decision_timer(t).unwrap().map(|s| (t, s)));
            }
            if t % (50 * MS) == 0 {
                out.extend(n.on_timer(t).map(|s| (t, s)));
            }
        }
        assert_eq!(out.len(), 20, "10 decisions and 10 repeats: {:?}", out.iter().map(|o| o.0 / MS).collect::<Vec<_>>());
        let (_, s) = out[4];
        assert_eq!((s.controller, s.status), (Kind::Drl, Status::Tracking));
        assert_eq!(s.command, BodyVelocity { forward_mps: 1.0, left_mps: 2.5, up_mps: 0.0 }, "hard left: 2 x 1.5 clamped to 2.5");
        let a = n.action(&s);
        assert_eq!((a.controller.as_str(), a.mode.as_str(), a.action), ("drl", "drl", 2));
        assert_eq!(a.probabilities, HARD_LEFT.to_vec());
        assert!(a.eh < 0.0 && a.smoke_visible);
        assert!(a.switch_reason.contains("controller parameter: drl"), "{}", a.switch_reason);
    }

    #[test]
    fn switching_pid_drl_auto_pid_is_bumpless_and_says_why() {
        let p = ControllerParams { switch_blend_s: 0.5, ..ControllerParams::default() };
        let (mut n, probs) = with_policy(p, RIGHT);
        let mut cmds: Vec<(i64, Step)> = Vec::new();
        let mut t = 0;
        // PID on a plume to the left: it commands left (eh = -0.3 -> left 0.9)
        fly(&mut n, 2000 * MS, 0.2, &mut t, &mut cmds);
        assert!(cmds.iter().all(|(_, s)| s.controller == Kind::Pid));
        let pid_cmd = cmds.last().unwrap().1.command;
        assert!((pid_cmd.left_mps - 0.9).abs() < 1e-6, "{pid_cmd:?}");
        // to the policy, which says right (-1.5): the command ramps over 0.5 s
        let r = n.select("drl", t);
        assert!(r.success && r.active == "drl", "{r:?}");
        let from = cmds.len();
        fly(&mut n, 3000 * MS, 0.2, &mut t, &mut cmds);
        let ramp: Vec<f64> = cmds[from..].iter().map(|(_, s)| s.command.left_mps).collect();
        assert!(cmds[from..].iter().all(|(_, s)| s.controller == Kind::Drl));
        assert!((ramp.last().unwrap() + 1.5).abs() < 1e-9, "the policy's right at the end: {ramp:?}");
        let steps = std::iter::once(pid_cmd.left_mps).chain(ramp.iter().copied()).collect::<Vec<_>>();
        let biggest = steps.windows(2).map(|w| (w[1] - w[0]).abs()).fold(0.0, f64::max);
        // 2.4 m/s over 0.5 s in commands 50 ms apart or less: at most a tenth of it per command
        assert!(biggest <= 0.241, "a step of {biggest} m/s in {steps:?}");
        assert_eq!(n.action(&cmds.last().unwrap().1).switch_reason, "operator selected drl");
        // auto from the policy, on a plume held in the centre (eh 0) while the policy moves the
        // drone right at 1.5 m/s: a plume it follows, so the policy keeps it
        assert!(n.select("auto", t).success);
        assert_eq!(n.label(), "auto(drl)");
        fly(&mut n, 18_000 * MS, 0.5, &mut t, &mut cmds);
        let moving = n.lateral_motion(t);
        assert!(moving.is_some_and(|v| v > 1.0), "a full window of the policy's 1.5 m/s: {moving:?}");
        assert_eq!(n.label(), "auto(drl)", "eh small but the drone moving sideways");
        // the policy then holds still ("none"): back to the PID once the lateral motion has died down
        *probs.lock().unwrap() = Some([1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        fly(&mut n, 26_000 * MS, 0.5, &mut t, &mut cmds);
        assert_eq!(n.label(), "auto(drl)", "the 15 s window still holds the motion: {:?}", n.lateral_motion(t));
        fly(&mut n, 36_000 * MS, 0.5, &mut t, &mut cmds);
        assert_eq!(n.label(), "auto(pid)", "lateral motion {:?}", n.lateral_motion(t));
        assert!(n.reason().starts_with("auto: plume steady") && n.reason().contains("lateral"), "{}", n.reason());
        let a = n.action(&cmds.last().unwrap().1);
        assert_eq!((a.controller.as_str(), a.mode.as_str()), ("pid", "auto"));
        assert!(a.probabilities.is_empty());
        // a plume swinging ±0.25 of the image: auto hands over to the policy again
        let mut k = 0;
        let until = t + 8000 * MS;
        while t < until {
            let cx = if (k / 15) % 2 == 0 { 0.25 } else { 0.75 };
            fly(&mut n, t + 34 * MS, cx, &mut t, &mut cmds);
            k += 1;
        }
        assert_eq!(n.label(), "auto(drl)", "{}", n.reason());
        // the operator takes it back to the PID
        assert!(n.select("pid", t).success);
        assert_eq!((n.label().as_str(), n.reason()), ("pid", "operator selected pid"));
        // a policy that fails hands over to the PID
        assert!(n.select("drl", t).success);
        *probs.lock().unwrap() = None;
        fly(&mut n, t + 200 * MS, 0.2, &mut t, &mut cmds);
        assert_eq!(n.active(), Kind::Pid);
        assert!(n.reason().contains("policy failed (policy inference failed: scripted failure)"), "{}", n.reason());
        // and says so: what flies is the PID, not the drl the operator chose
        assert_eq!(n.label(), "pid");
        let a = n.action(&cmds.last().unwrap().1);
        assert_eq!((a.controller.as_str(), a.mode.as_str()), ("pid", "pid"));
    }

    #[test]
    fn a_policy_that_fails_when_selected_is_refused_and_the_pid_named() {
        let (mut n, probs) = with_policy(ControllerParams::default(), RIGHT);
        let (mut t, mut cmds) = (0, Vec::new());
        fly(&mut n, 1_000 * MS, 0.5, &mut t, &mut cmds);
        assert_eq!(n.label(), "pid");
        *probs.lock().unwrap() = None;
        let r = n.select("drl", t);
        assert!(!r.success && r.active == "pid", "{r:?}");
        assert!(r.message.contains("scripted failure") && r.message.contains("the PID took over"), "{}", r.message);
        assert_eq!((n.label().as_str(), n.active()), ("pid", Kind::Pid));
    }

    #[test]
    fn probabilities_that_are_not_a_distribution_are_not_flown() {
        for bad in [[f32::NAN; 7], [0.0; 7], [2.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0], [3.0, 1.0, 0.5, 0.2, 0.1, 0.0, 0.0]] {
            let (mut n, probs) = with_policy(ControllerParams::default(), RIGHT);
            assert!(n.select("drl", 0).success);
            let (mut t, mut cmds) = (0, Vec::new());
            fly(&mut n, 1_000 * MS, 0.5, &mut t, &mut cmds);
            assert_eq!(n.label(), "drl");
            *probs.lock().unwrap() = Some(bad);
            fly(&mut n, 1_200 * MS, 0.5, &mut t, &mut cmds);
            assert_eq!(n.active(), Kind::Pid, "{bad:?}");
            assert!(n.reason().contains("not a distribution"), "{bad:?}: {}", n.reason());
            assert!(cmds.iter().all(|(_, s)| s.decision.is_none_or(|d| d.probabilities != bad)), "{bad:?} flown");
        }
    }

    #[test]
    fn with_the_smoke_lost_the_policy_names_no_action() {
        let (mut n, _) = with_policy(ControllerParams::default(), RIGHT);
        assert!(n.select("drl", 0).success);
        let (mut t, mut cmds) = (0, Vec::new());
        fly(&mut n, 1_000 * MS, 0.5, &mut t, &mut cmds);
        let a = n.action(&cmds.last().unwrap().1);
        assert_eq!((a.action, a.probabilities.len()), (ControllerAction::ACTION_RIGHT, 7));
        // masks and segments without smoke: the creep forward, which is no action of the policy's
        let mut lost = Vec::new();
        while t < 2_000 * MS {
            if t % (100 * MS / 3) < MS {
                n.on_mask(&mask(t, 5.0)).unwrap();
                n.on_segment(&segment(t, 0.0, false), t).unwrap();
            }
            if t % (100 * MS) == 0 {
                lost.extend(n.on_decision_timer(t).unwrap());
            }
            lost.extend(n.on_timer(t));
            t += MS;
        }
        let last = lost.last().unwrap();
        assert!(matches!(last.status, Status::Lost { .. }), "{last:?}");
        let a = n.action(last);
        assert_eq!((a.action, a.probabilities.len(), a.smoke_visible), (ControllerAction::ACTION_CONTINUOUS, 0, false));
        assert_eq!((a.forward_mps, a.left_mps), (ControllerParams::default().lost.forward_mps as f32, 0.0));
    }

    #[test]
    fn a_restarted_simulation_hovers_then_tracks_the_new_runs_input() {
        // under use_sim_time the clock goes from 31 s back to 0.5 s: the old run's last input is
        // now ahead of the clock. Both controllers hover on it (not repeat its command until the
        // clock catches up), and take the new run's input (not refuse it as older)
        for drl in [false, true] {
            let (mut n, _) = with_policy(ControllerParams::default(), RIGHT);
            assert!(n.select(if drl { "drl" } else { "pid" }, 30_000 * MS).success);
            let (mut t, mut cmds) = (30_000 * MS, Vec::new());
            fly(&mut n, 31_000 * MS, 0.2, &mut t, &mut cmds);
            assert_eq!(cmds.last().unwrap().1.status, Status::Tracking);
            let step = n.on_timer(500 * MS).unwrap();
            assert_eq!((step.status, step.command), (Status::NoInput, BodyVelocity::default()), "drl {drl}");
            let (mut t, mut cmds) = (500 * MS, Vec::new());
            fly(&mut n, 1_500 * MS, 0.8, &mut t, &mut cmds);
            let (_, last) = cmds.last().unwrap();
            assert_eq!(last.status, Status::Tracking, "drl {drl}");
            assert!(last.eh > 0.2 && last.command.left_mps < 0.0, "drl {drl}: the new run's plume, to the right: {last:?}");
        }
    }
}
