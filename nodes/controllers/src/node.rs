//! The node's behaviour over time, with no DDS in it: what `plume_controller` publishes in
//! answer to each input and each tick of its timer. The runtime calls these handlers; tests call
//! them with scripted event streams.
//!
//! A command goes out as soon as a segment is taken (no wait for a timer), so the command
//! follows perception's rate. The timer at `rate_hz` only repeats the last decision when nothing
//! went out for a period: it keeps the stream alive while perception is slow or silent, and it
//! is where smoke-lost and no-input take effect when no segment comes to trigger them.
use plume_interfaces::diagnostic_msgs::DiagnosticStatus;
use plume_interfaces::plume_msgs::{SelectControllerResponse, SmokeSegment};
use plume_interfaces::sensor_msgs::Image;
use plume_runtime::diagnostics::{kv, RateMonitor};

use crate::params::ControllerParams;
use crate::tracker::{InputError, Step, Tracker};

/// A repeat is due when the last command is older than this fraction of a period (a command
/// that went out just before the tick is not sent again).
const REPEAT_AFTER: f64 = 0.9;
/// Window of the command rate shown in `/diagnostics`, s.
const RATE_WINDOW_S: f64 = 5.0;

/// The controller node's state between events.
pub struct ControllerNode {
    tracker: Tracker,
    period_ns: i64,
    last_sent_ns: Option<i64>,
    last_status: Option<&'static str>,
    rate: RateMonitor,
    segments: u64,
    masks: u64,
    bad_segments: u64,
    bad_masks: u64,
    last_error: String,
}

impl ControllerNode {
    /// `name` is the node's name (for its `/diagnostics` status names).
    pub fn new(params: ControllerParams, name: &str) -> ControllerNode {
        let rate_hz = params.rate_hz;
        ControllerNode {
            tracker: Tracker::new(params),
            period_ns: (1e9 / rate_hz) as i64,
            last_sent_ns: None,
            last_status: None,
            rate: RateMonitor::new(format!("{name}: commands"), 0.8 * rate_hz, f64::INFINITY, RATE_WINDOW_S),
            segments: 0,
            masks: 0,
            bad_segments: 0,
            bad_masks: 0,
            last_error: String::new(),
        }
    }

    /// New parameters at run time: the tracker's gains, speeds, limits and timeouts, and the
    /// repeat period (`rate_hz`).
    pub fn set_params(&mut self, params: ControllerParams, name: &str) {
        let rate_hz = params.rate_hz;
        if (1e9 / rate_hz) as i64 != self.period_ns {
            self.period_ns = (1e9 / rate_hz) as i64;
            self.rate = RateMonitor::new(format!("{name}: commands"), 0.8 * rate_hz, f64::INFINITY, RATE_WINDOW_S);
        }
        self.tracker.set_params(params);
    }

    pub fn tracker(&self) -> &Tracker {
        &self.tracker
    }

    fn send(&mut self, now_ns: i64) -> Step {
        self.last_sent_ns = Some(now_ns);
        self.rate.tick(now_ns);
        self.tracker.step(now_ns)
    }

    fn refuse(&mut self, e: InputError) -> InputError {
        match e {
            InputError::Segment(_) => self.bad_segments += 1,
            InputError::Mask(_) => self.bad_masks += 1,
        }
        self.last_error = e.to_string();
        e
    }

    /// A `smoke/segment` at `now_ns`: the decision on it, to publish now. A refused segment
    /// changes nothing and publishes nothing.
    pub fn on_segment(&mut self, s: &SmokeSegment, now_ns: i64) -> Result<Step, InputError> {
        self.segments += 1;
        self.tracker.on_segment(s).map_err(|e| self.refuse(e))?;
        Ok(self.send(now_ns))
    }

    /// A `smoke/mask` (checked; the PID does not use it).
    pub fn on_mask(&mut self, m: &Image) -> Result<(), InputError> {
        self.masks += 1;
        self.tracker.check_mask(m).map_err(|e| self.refuse(e))
    }

    /// The timer at `rate_hz`: the decision to repeat, if nothing went out for a period.
    pub fn on_timer(&mut self, now_ns: i64) -> Option<Step> {
        let quiet = self.last_sent_ns.is_none_or(|t| (now_ns - t) as f64 >= REPEAT_AFTER * self.period_ns as f64);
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

    /// `controller/select`.
    pub fn select(&mut self, name: &str) -> SelectControllerResponse {
        self.tracker.select(name)
    }

    /// The node's `/diagnostics` statuses at `now_ns`.
    pub fn diagnostics(&mut self, now_ns: i64, name: &str, hardware_id: &str) -> Vec<DiagnosticStatus> {
        let step = self.tracker.step(now_ns);
        let controller = self.tracker.controller().to_owned();
        let bad = self.bad_segments + self.bad_masks;
        let inputs = DiagnosticStatus {
            level: if bad > 0 { DiagnosticStatus::WARN } else { DiagnosticStatus::OK },
            name: format!("{name}: inputs"),
            message: format!("{controller}: {}", step.status.name()),
            hardware_id: hardware_id.to_owned(),
            values: vec![
                kv("controller", controller),
                kv("status", step.status.name()),
                kv("segments received", self.segments.to_string()),
                kv("masks received", self.masks.to_string()),
                kv("malformed segments", self.bad_segments.to_string()),
                kv("malformed masks", self.bad_masks.to_string()),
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
                Ev::Segment(s) => node.on_segment(&s, t).ok(),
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
        let mut n = ControllerNode::new(ControllerParams::default(), "c");
        let out = run(&mut n, stream(0, 1000, true, 0.7, true));
        // 30 segments in the second, each answered when it came; no timer repeats between them
        // (they are at most 34 ms apart, under a 50 ms period).
        assert_eq!(out.len(), 30, "{:?}", out.iter().map(|o| o.0 / MS).collect::<Vec<_>>());
        assert!(out.iter().all(|(_, s)| s.status == Status::Tracking));
        assert!((out[5].1.command.left_mps + 3.0 * 0.2).abs() < 1e-6, "{:?}", out[5].1);
    }

    #[test]
    fn the_timer_repeats_when_perception_is_slow_then_hovers_when_it_stops() {
        let mut n = ControllerNode::new(ControllerParams::default(), "c");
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
        let mut n = ControllerNode::new(ControllerParams::default(), "c");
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
        let mut n = ControllerNode::new(ControllerParams::default(), "c");
        let before = n.on_segment(&segment(0, 0.7, true), 0).unwrap();
        assert!((before.command.left_mps + 3.0 * 0.2).abs() < 1e-6, "{before:?}");
        let mut p = ControllerParams::default();
        p.pid.kh = 6.0;
        p.rate_hz = 10.0;
        n.set_params(p, "c");
        let after = n.on_segment(&segment(40 * MS, 0.7, true), 40 * MS).unwrap();
        assert!((after.command.left_mps + 6.0 * 0.2).abs() < 1e-6, "{after:?}");
        // 10 Hz now: no repeat 60 ms after the last command, one at 100 ms.
        assert!(n.on_timer(100 * MS).is_none());
        assert!(n.on_timer(140 * MS).is_some());
    }

    #[test]
    fn a_refused_segment_publishes_nothing_and_is_counted() {
        let mut n = ControllerNode::new(ControllerParams::default(), "c");
        assert!(n.on_segment(&segment(0, f32::NAN, true), 0).is_err());
        assert!(n.on_timer(10 * MS).is_some_and(|s| s.status == Status::NoInput));
        let d = n.diagnostics(20 * MS, "c", "/c");
        let get = |k: &str| d[0].values.iter().find(|v| v.key == k).map(|v| v.value.clone());
        assert_eq!(get("malformed segments").as_deref(), Some("1"));
        assert!(get("last error").is_some_and(|e| e.starts_with("smoke/segment: centroid_x NaN")));
    }
}
