//! The setpoint guard, the bridge's safety layer beyond MAVROS (issue 4, scope 7 and "Bad
//! input"; parameters `safety.*`): a watchdog on the setpoint stream and hard velocity limits, as one plain struct fed with setpoints, the vehicle's mode
//! and a time (STYLE, copper-rs: "Safety cut-offs live in the algorithm and return errors"; the
//! clock is the caller's, nothing here reads wall time).
//!
//! [`SetpointGuard`] sits between `/mavros/setpoint_velocity/cmd_vel` and the FCU link:
//!
//! - [`SetpointGuard::on_setpoint`] takes each incoming twist (ENU, or FLU for the body frames).
//!   NaN/inf or absurd values (|v| > [`ABSURD_SPEED_MPS`], |wz| > [`ABSURD_YAW_RATE_RADPS`]) are
//!   rejected with the field and value named, and a **zero** setpoint replaces the last one, sent
//!   at once ("dropped with a warning, zero sent instead"). Anything else is clamped to the limits
//!   of DESIGN §3: horizontal speed as a vector norm (direction kept), vertical speed and yaw rate
//!   per component; each clamp is counted by axis.
//! - [`SetpointGuard::tick`] says what to send now. While setpoints are fresh (younger than
//!   `timeout_s`) each new one goes out at the next tick (as MAVROS forwards each on arrival), and
//!   the last one is re-sent at `stream_rate_hz` while no newer one comes — the first re-send
//!   1.5 periods after it, later ones every period (no drift, no burst after a time jump) — so a
//!   producer at the stream rate is forwarded one for one and a slower one is filled in. When they go stale while the vehicle is in
//!   GUIDED/OFFBOARD, one zero-velocity setpoint is sent (a watchdog trip) and streaming stops, so
//!   that the autopilot's own loss handling (ArduCopter `GUID_TIMEOUT`, PX4 offboard loss) takes
//!   over from a vehicle already told to stop. A new setpoint resumes streaming.
//!
//! Mode policy (a choice, MAVROS has no watchdog at all):
//!
//! - Fresh setpoints are forwarded **in any mode**, as MAVROS does. PX4 refuses to enter OFFBOARD
//!   unless a setpoint stream (> 2 Hz) is already running, so holding setpoints back outside
//!   OFFBOARD would make OFFBOARD unreachable; ArduCopter ignores velocity targets outside GUIDED,
//!   so forwarding them there is harmless. The pilot's mode switch stays the authority.
//! - The watchdog zero is sent **only in GUIDED/OFFBOARD** (`in_offboard_or_guided`), where the FCU
//!   acts on it. Outside those modes a stale stream just stops (counted as `stale_stops`): a zero
//!   would be ignored by the FCU at best, and the bridge sends nothing the pilot did not ask for.
//!
//! Time: `now_s` is any monotonic-in-normal-operation clock in seconds (ROS time or sim time). If it
//! goes backwards (a sim restart), nothing panics and nothing bursts: stored times are clamped to
//! the new `now_s`, so the last setpoint lives at most `timeout_s` more, and the stream schedule
//! restarts from `now_s`. Non-finite times are refused (setpoint rejected, tick sends nothing).
//!
//! Counters ([`GuardStats`], [`SetpointGuard::diagnostic_values`]) feed `/diagnostics`;
//! [`SetpointGuard::events`] drains human-readable warnings, at most one per [`EventKind`] per
//! [`EVENT_MIN_INTERVAL_S`], with the number suppressed in between.

use std::collections::VecDeque;
use std::fmt;

use plume_frames::Vec3;
use serde::{Deserialize, Serialize};

use crate::frames::{velocity_setpoint, SetpointFrame, SetpointLocalNed};

/// Speeds beyond this (m/s, any component) are not a command but a bug or garbage: rejected, not
/// clamped. Far above anything a multirotor flies (the authors' limits are 2.5 / 4 m/s).
pub const ABSURD_SPEED_MPS: f64 = 50.0;

/// Yaw rates beyond this (rad/s) are rejected, not clamped: ~3 turns a second, far above any
/// multirotor's yaw authority (the authors' limit is 0.3 rad/s).
pub const ABSURD_YAW_RATE_RADPS: f64 = 20.0;

/// Events of one kind are emitted at most once per this interval (s) (STYLE: warnings
/// rate-limited); the ones in between are counted into the next.
pub const EVENT_MIN_INTERVAL_S: f64 = 1.0;

/// Window (s) over which [`SetpointGuard::stream_rate_hz`] counts what was sent.
pub const RATE_WINDOW_S: f64 = 1.0;

/// A tick up to this fraction of a period early still sends (a timer at exactly `stream_rate_hz`
/// jitters around the due time; without this, half its ticks would just miss). The schedule stays
/// anchored, so the average rate is exact.
const EARLY_TOLERANCE: f64 = 0.1;

/// A fresh setpoint is re-sent once (1 + this) periods have passed without a newer one: half a
/// period of slack for the producer's jitter (a 20 Hz controller's messages arrive 50 ± a few
/// ms apart), so that a producer at the stream rate is forwarded one for one.
const RESEND_GRACE: f64 = 0.5;

/// Undrained events kept at most (oldest dropped): bounded memory if nobody reads them.
const MAX_PENDING_EVENTS: usize = 64;

/// The guard's parameters (a nested block of the bridge's parameters).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GuardParams {
    /// Setpoints older than this (s) are stale: the watchdog trips. 0.5 s = 10 missed setpoints
    /// at the controllers' 20 Hz; must be below ArduCopter's GUID_TIMEOUT (3 s) to matter.
    pub timeout_s: f64,
    /// Horizontal speed limit (m/s), on the norm of (x, y). DESIGN §3: |v| ≤ 2.5 m/s.
    pub max_horizontal_mps: f64,
    /// Vertical speed limit (m/s), on |z|. DESIGN §3: ≤ 4 m/s.
    pub max_vertical_mps: f64,
    /// Yaw-rate limit (rad/s), on |wz|. DESIGN §3: ≤ 0.3 rad/s.
    pub max_yaw_rate_radps: f64,
    /// Rate (Hz) at which the last fresh setpoint is re-sent. DESIGN §3: velocity commands at
    /// 20 Hz; PX4 needs more than 2 Hz to enter and keep OFFBOARD.
    pub stream_rate_hz: f64,
}

impl Default for GuardParams {
    fn default() -> Self {
        GuardParams { timeout_s: 0.5, max_horizontal_mps: 2.5, max_vertical_mps: 4.0, max_yaw_rate_radps: 0.3, stream_rate_hz: 20.0 }
    }
}

impl GuardParams {
    /// Checks every field; `Err` names the field and what was expected.
    pub fn validate(&self) -> Result<(), String> {
        fn range(name: &str, v: f64, lo_excl: f64, hi_incl: f64, why: &str) -> Result<(), String> {
            if v.is_finite() && v > lo_excl && v <= hi_incl {
                Ok(())
            } else {
                Err(format!("{name} = {v}: must be in ({lo_excl}, {hi_incl}] ({why})"))
            }
        }
        range("timeout_s", self.timeout_s, 0.0, 3.0, "below ArduCopter GUID_TIMEOUT, 3 s")?;
        range("max_horizontal_mps", self.max_horizontal_mps, 0.0, ABSURD_SPEED_MPS, "speeds above it are rejected as absurd")?;
        range("max_vertical_mps", self.max_vertical_mps, 0.0, ABSURD_SPEED_MPS, "speeds above it are rejected as absurd")?;
        range("max_yaw_rate_radps", self.max_yaw_rate_radps, 0.0, ABSURD_YAW_RATE_RADPS, "yaw rates above it are rejected as absurd")?;
        range("stream_rate_hz", self.stream_rate_hz, 2.0, 100.0, "PX4 needs more than 2 Hz")?;
        Ok(())
    }
}

/// Why a setpoint was rejected (the counter key).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RejectKind {
    /// A field is NaN or ±inf.
    NonFinite,
    /// A field is finite but beyond [`ABSURD_SPEED_MPS`] / [`ABSURD_YAW_RATE_RADPS`].
    Absurd,
    /// The caller's time is not finite (a bug upstream; nothing is changed).
    BadTime,
}

/// A rejected setpoint: the field and value named. Except for [`Rejected::BadTime`], the guard
/// has replaced the last setpoint with zero and sends it on the next tick.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum Rejected {
    #[error("setpoint {field} = {value} is not finite: dropped, zero velocity sent instead")]
    NonFinite { field: &'static str, value: f64 },
    #[error("setpoint {field} = {value} beyond the sanity bound ±{bound}: dropped, zero velocity sent instead")]
    Absurd { field: &'static str, value: f64, bound: f64 },
    #[error("setpoint time {0} is not finite: ignored")]
    BadTime(f64),
}

impl Rejected {
    /// The counter key.
    pub fn kind(&self) -> RejectKind {
        match self {
            Rejected::NonFinite { .. } => RejectKind::NonFinite,
            Rejected::Absurd { .. } => RejectKind::Absurd,
            Rejected::BadTime(_) => RejectKind::BadTime,
        }
    }
}

/// Which limits a setpoint was clamped to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Clamped {
    pub horizontal: bool,
    pub vertical: bool,
    pub yaw_rate: bool,
}

impl Clamped {
    /// True if any limit applied.
    pub fn any(&self) -> bool {
        self.horizontal || self.vertical || self.yaw_rate
    }
}

/// An accepted setpoint, after limiting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Accepted {
    /// Linear velocity (m/s) as limited, in the input frame (ENU, or FLU for the body frames).
    pub linear: Vec3,
    /// Yaw rate (rad/s) as limited, about Up.
    pub angular_z: f64,
    /// Which limits applied.
    pub clamped: Clamped,
    /// The MAVLink setpoint that will be streamed.
    pub setpoint: SetpointLocalNed,
}

/// Why an output is sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputKind {
    /// The last fresh setpoint (or the zero that replaced a rejected one), on the stream schedule.
    Stream,
    /// The single zero-velocity setpoint of a watchdog trip; streaming stops after it.
    WatchdogZero,
}

/// What [`SetpointGuard::tick`] asks the bridge to send to the FCU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Output {
    pub setpoint: SetpointLocalNed,
    pub kind: OutputKind,
}

/// What the human-readable events are about (the rate-limit key).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum EventKind {
    Rejected(RejectKind),
    Clamped,
    WatchdogTrip,
    StreamStopped,
    Resumed,
    ClockBackwards,
}

impl EventKind {
    fn index(self) -> usize {
        match self {
            EventKind::Rejected(RejectKind::NonFinite) => 0,
            EventKind::Rejected(RejectKind::Absurd) => 1,
            EventKind::Rejected(RejectKind::BadTime) => 2,
            EventKind::Clamped => 3,
            EventKind::WatchdogTrip => 4,
            EventKind::StreamStopped => 5,
            EventKind::Resumed => 6,
            EventKind::ClockBackwards => 7,
        }
    }

    /// True for the ones an operator should see as warnings (the rest are informational).
    pub fn is_warning(self) -> bool {
        !matches!(self, EventKind::Resumed)
    }
}

/// A human-readable event for the log.
#[derive(Debug, Clone, PartialEq)]
pub struct GuardEvent {
    /// The caller's time (s) when it happened.
    pub t_s: f64,
    pub kind: EventKind,
    /// The message; ends with "(N more since last)" when some of the same kind were suppressed.
    pub text: String,
}

impl fmt::Display for GuardEvent {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.text)
    }
}

/// Counters for `/diagnostics`; all monotonic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct GuardStats {
    pub accepted: u64,
    pub rejected_non_finite: u64,
    pub rejected_absurd: u64,
    pub rejected_bad_time: u64,
    /// Accepted setpoints with at least one clamp.
    pub clamped: u64,
    pub clamped_horizontal: u64,
    pub clamped_vertical: u64,
    pub clamped_yaw_rate: u64,
    /// Zero setpoints sent because setpoints went stale in GUIDED/OFFBOARD.
    pub watchdog_trips: u64,
    /// Streams stopped because setpoints went stale outside GUIDED/OFFBOARD (no zero sent).
    pub stale_stops: u64,
    /// Times `now_s` went backwards.
    pub clock_backwards: u64,
    /// Outputs returned by `tick` (stream and watchdog zeros).
    pub sent: u64,
    /// Events suppressed by the rate limit.
    pub events_suppressed: u64,
}

impl GuardStats {
    /// All rejections.
    pub fn rejected(&self) -> u64 {
        self.rejected_non_finite + self.rejected_absurd + self.rejected_bad_time
    }
}

#[derive(Debug, Clone, Copy)]
struct Stream {
    setpoint: SetpointLocalNed,
    /// When the setpoint (or the rejection that zeroed it) arrived.
    received_s: f64,
    /// When the next stream output is due.
    next_due_s: f64,
    /// The setpoint has not been sent yet (it arrived since the last output).
    fresh: bool,
}

#[derive(Debug, Clone, Copy, Default)]
struct RateLimit {
    last_s: Option<f64>,
    suppressed: u64,
}

/// The setpoint watchdog and limiter. See the module docs.
#[derive(Debug, Clone)]
pub struct SetpointGuard {
    params: GuardParams,
    frame: SetpointFrame,
    period_s: f64,
    stream: Option<Stream>,
    /// The last watchdog trip is still "open" (no setpoint since): for the resume event.
    tripped: bool,
    latest_now_s: Option<f64>,
    stats: GuardStats,
    sent_times: VecDeque<f64>,
    events: VecDeque<GuardEvent>,
    limits: [RateLimit; 8],
}

impl SetpointGuard {
    /// A guard sending in `frame` (MAVROS's `mav_frame`; LOCAL_NED takes ENU input, BODY_NED
    /// takes FLU). Fails with the field named if the parameters do not validate.
    pub fn new(params: GuardParams, frame: SetpointFrame) -> Result<Self, String> {
        params.validate()?;
        Ok(SetpointGuard {
            period_s: 1.0 / params.stream_rate_hz,
            params,
            frame,
            stream: None,
            tripped: false,
            latest_now_s: None,
            stats: GuardStats::default(),
            sent_times: VecDeque::new(),
            events: VecDeque::new(),
            limits: [RateLimit::default(); 8],
        })
    }

    pub fn params(&self) -> &GuardParams {
        &self.params
    }

    /// New limits, timeout or stream rate at run time, from the next setpoint (a new rate from
    /// the next re-send). Fails with the field named, leaving the guard as it was.
    pub fn set_params(&mut self, params: GuardParams) -> Result<(), String> {
        params.validate()?;
        self.period_s = 1.0 / params.stream_rate_hz;
        self.params = params;
        Ok(())
    }

    pub fn frame(&self) -> SetpointFrame {
        self.frame
    }

    pub fn stats(&self) -> &GuardStats {
        &self.stats
    }

    /// True while a fresh setpoint is being streamed (false before the first one and after the
    /// stream stopped).
    pub fn is_streaming(&self) -> bool {
        self.stream.is_some()
    }

    /// One incoming setpoint: `linear` (m/s, ENU or FLU as the frame says) and `angular_z`
    /// (rad/s, about Up). Returns what will be streamed, or why it was rejected (in which case a
    /// zero setpoint is streamed instead, from the next tick on).
    pub fn on_setpoint(&mut self, now_s: f64, linear: Vec3, angular_z: f64) -> Result<Accepted, Rejected> {
        if !now_s.is_finite() {
            let r = Rejected::BadTime(now_s);
            self.stats.rejected_bad_time += 1;
            // No usable time: rate-limit against the last good one.
            let t = self.latest_now_s.unwrap_or(0.0);
            self.event(t, EventKind::Rejected(RejectKind::BadTime), r.to_string());
            return Err(r);
        }
        self.observe_time(now_s);

        match check(linear, angular_z) {
            Err(r) => {
                match r.kind() {
                    RejectKind::NonFinite => self.stats.rejected_non_finite += 1,
                    RejectKind::Absurd => self.stats.rejected_absurd += 1,
                    RejectKind::BadTime => self.stats.rejected_bad_time += 1,
                }
                self.event(now_s, EventKind::Rejected(r.kind()), r.to_string());
                let zero = self.zero();
                self.start_or_refresh(now_s, zero);
                Err(r)
            }
            Ok(()) => {
                let (lim, ang, clamped) = self.limit(linear, angular_z);
                let setpoint = velocity_setpoint(self.frame, lim, ang);
                self.stats.accepted += 1;
                if clamped.any() {
                    self.stats.clamped += 1;
                    self.stats.clamped_horizontal += u64::from(clamped.horizontal);
                    self.stats.clamped_vertical += u64::from(clamped.vertical);
                    self.stats.clamped_yaw_rate += u64::from(clamped.yaw_rate);
                    let mut which = Vec::new();
                    if clamped.horizontal {
                        which.push(format!("horizontal |v| {:.3} > {} m/s", linear[0].hypot(linear[1]), self.params.max_horizontal_mps));
                    }
                    if clamped.vertical {
                        which.push(format!("vertical {} beyond ±{} m/s", linear[2], self.params.max_vertical_mps));
                    }
                    if clamped.yaw_rate {
                        which.push(format!("yaw rate {} beyond ±{} rad/s", angular_z, self.params.max_yaw_rate_radps));
                    }
                    self.event(now_s, EventKind::Clamped, format!("setpoint clamped: {}", which.join(", ")));
                }
                self.start_or_refresh(now_s, setpoint);
                Ok(Accepted { linear: lim, angular_z: ang, clamped, setpoint })
            }
        }
    }

    /// What to send to the FCU at `now_s`, given whether the vehicle is in GUIDED (ArduPilot) or
    /// OFFBOARD (PX4). Call it often (at least at `stream_rate_hz`); it returns at most one output
    /// per call and at most `stream_rate_hz` outputs per second on average.
    pub fn tick(&mut self, now_s: f64, in_offboard_or_guided: bool) -> Option<Output> {
        if !now_s.is_finite() {
            return None;
        }
        self.observe_time(now_s);
        let stream = self.stream?;

        let age_s = now_s - stream.received_s;
        if age_s >= self.params.timeout_s {
            self.stream = None;
            if in_offboard_or_guided {
                self.stats.watchdog_trips += 1;
                self.tripped = true;
                self.event(
                    now_s,
                    EventKind::WatchdogTrip,
                    format!(
                        "watchdog: no setpoint for {age_s:.3} s (timeout {} s) in GUIDED/OFFBOARD: \
                         zero velocity sent once, streaming stopped",
                        self.params.timeout_s
                    ),
                );
                return Some(self.send(now_s, Output { setpoint: self.zero(), kind: OutputKind::WatchdogZero }));
            }
            self.stats.stale_stops += 1;
            self.event(
                now_s,
                EventKind::StreamStopped,
                format!(
                    "no setpoint for {age_s:.3} s (timeout {} s), not in GUIDED/OFFBOARD: \
                     streaming stopped, no zero sent",
                    self.params.timeout_s
                ),
            );
            return None;
        }

        if now_s < stream.next_due_s - EARLY_TOLERANCE * self.period_s {
            return None;
        }
        let mut next = if stream.fresh {
            // A new setpoint goes out now; it is re-sent only if the next one is late by more
            // than RESEND_GRACE of a period, so a producer at the stream rate (whose messages
            // jitter around the due time) is forwarded one for one, without duplicates.
            now_s + self.period_s * (1.0 + RESEND_GRACE)
        } else {
            stream.next_due_s + self.period_s
        };
        if next <= now_s {
            // Behind by more than a period (a forward time jump, or slow ticks): restart the
            // schedule from now rather than catching up in a burst.
            next = now_s + self.period_s;
        }
        if let Some(s) = self.stream.as_mut() {
            s.next_due_s = next;
            s.fresh = false;
        }
        Some(self.send(now_s, Output { setpoint: stream.setpoint, kind: OutputKind::Stream }))
    }

    /// When [`SetpointGuard::tick`] next has something to do (a send or the watchdog), s on the
    /// clock it is given; `None` while not streaming.
    pub fn next_deadline_s(&self) -> Option<f64> {
        let s = self.stream?;
        Some((s.next_due_s - EARLY_TOLERANCE * self.period_s).min(s.received_s + self.params.timeout_s))
    }

    /// Outputs per second actually sent over the last [`RATE_WINDOW_S`] before `now_s`.
    pub fn stream_rate_hz(&mut self, now_s: f64) -> f64 {
        if now_s.is_finite() {
            self.trim_rate_window(now_s);
        }
        self.sent_times.len() as f64 / RATE_WINDOW_S
    }

    /// Drain the pending events (oldest first).
    pub fn events(&mut self) -> Vec<GuardEvent> {
        self.events.drain(..).collect()
    }

    /// Key/value pairs for a `diagnostic_msgs/DiagnosticStatus`.
    pub fn diagnostic_values(&mut self, now_s: f64) -> Vec<(&'static str, String)> {
        let rate = self.stream_rate_hz(now_s);
        let s = self.stats;
        vec![
            ("setpoints accepted", s.accepted.to_string()),
            ("setpoints rejected", s.rejected().to_string()),
            ("rejected non-finite", s.rejected_non_finite.to_string()),
            ("rejected absurd", s.rejected_absurd.to_string()),
            ("rejected bad time", s.rejected_bad_time.to_string()),
            ("setpoints clamped", s.clamped.to_string()),
            ("clamped horizontal", s.clamped_horizontal.to_string()),
            ("clamped vertical", s.clamped_vertical.to_string()),
            ("clamped yaw rate", s.clamped_yaw_rate.to_string()),
            ("watchdog trips", s.watchdog_trips.to_string()),
            ("stale stream stops", s.stale_stops.to_string()),
            ("clock went backwards", s.clock_backwards.to_string()),
            ("setpoints sent", s.sent.to_string()),
            ("streaming", self.is_streaming().to_string()),
            ("stream rate (Hz)", format!("{rate:.1}")),
        ]
    }

    // -----------------------------------------------------------------------------------------

    fn zero(&self) -> SetpointLocalNed {
        // velocity_setpoint negates z and the yaw rate; write plain +0.0 on the wire.
        let mut z = velocity_setpoint(self.frame, [0.0; 3], 0.0);
        z.vx = 0.0;
        z.vy = 0.0;
        z.vz = 0.0;
        z.yaw_rate = 0.0;
        z
    }

    fn limit(&self, linear: Vec3, angular_z: f64) -> (Vec3, f64, Clamped) {
        let p = &self.params;
        let mut out = linear;
        let mut c = Clamped::default();
        let h = linear[0].hypot(linear[1]);
        if h > p.max_horizontal_mps {
            let k = p.max_horizontal_mps / h;
            out[0] = linear[0] * k;
            out[1] = linear[1] * k;
            c.horizontal = true;
        }
        if linear[2].abs() > p.max_vertical_mps {
            out[2] = p.max_vertical_mps.copysign(linear[2]);
            c.vertical = true;
        }
        let mut ang = angular_z;
        if angular_z.abs() > p.max_yaw_rate_radps {
            ang = p.max_yaw_rate_radps.copysign(angular_z);
            c.yaw_rate = true;
        }
        (out, ang, c)
    }

    /// Store `setpoint` as the one to stream. A stream that was idle starts at once; a running one
    /// keeps its schedule, except that a zero replacing a rejected setpoint goes out at once.
    fn start_or_refresh(&mut self, now_s: f64, setpoint: SetpointLocalNed) {
        match self.stream.as_mut() {
            Some(s) => {
                s.setpoint = setpoint;
                s.received_s = now_s;
                // A fresh setpoint goes out at the next tick, as MAVROS sends each one on
                // arrival; the schedule then re-sends it only if no newer one comes.
                s.next_due_s = s.next_due_s.min(now_s);
                s.fresh = true;
            }
            None => {
                self.stream = Some(Stream { setpoint, received_s: now_s, next_due_s: now_s, fresh: true });
                if self.tripped {
                    self.tripped = false;
                    self.event(now_s, EventKind::Resumed, "setpoints again after a watchdog trip: streaming resumed".to_string());
                }
            }
        }
    }

    fn observe_time(&mut self, now_s: f64) {
        if let Some(prev) = self.latest_now_s {
            if now_s < prev {
                self.stats.clock_backwards += 1;
                if let Some(s) = self.stream.as_mut() {
                    s.received_s = s.received_s.min(now_s);
                    s.next_due_s = s.next_due_s.min(now_s);
                }
                self.sent_times.retain(|&t| t <= now_s);
                for l in self.limits.iter_mut() {
                    if let Some(t) = l.last_s.as_mut() {
                        *t = t.min(now_s - EVENT_MIN_INTERVAL_S);
                    }
                }
                self.latest_now_s = Some(now_s);
                self.event(now_s, EventKind::ClockBackwards, format!("clock went backwards by {:.3} s: stream schedule restarted", prev - now_s));
                return;
            }
        }
        self.latest_now_s = Some(now_s);
    }

    fn send(&mut self, now_s: f64, out: Output) -> Output {
        self.stats.sent += 1;
        self.sent_times.push_back(now_s);
        self.trim_rate_window(now_s);
        out
    }

    fn trim_rate_window(&mut self, now_s: f64) {
        while let Some(&t) = self.sent_times.front() {
            if t <= now_s - RATE_WINDOW_S {
                self.sent_times.pop_front();
            } else {
                break;
            }
        }
    }

    fn event(&mut self, now_s: f64, kind: EventKind, text: String) {
        let l = &mut self.limits[kind.index()];
        if let Some(last) = l.last_s {
            if now_s - last < EVENT_MIN_INTERVAL_S && now_s >= last {
                l.suppressed += 1;
                self.stats.events_suppressed += 1;
                return;
            }
        }
        let text = if l.suppressed > 0 { format!("{text} ({} more since last)", l.suppressed) } else { text };
        l.last_s = Some(now_s);
        l.suppressed = 0;
        if self.events.len() >= MAX_PENDING_EVENTS {
            self.events.pop_front();
        }
        self.events.push_back(GuardEvent { t_s: now_s, kind, text });
    }
}

/// NaN/inf first (any field), then absurd values; the first bad field is named.
fn check(linear: Vec3, angular_z: f64) -> Result<(), Rejected> {
    const NAMES: [&str; 3] = ["linear.x", "linear.y", "linear.z"];
    let fields = [
        (NAMES[0], linear[0], ABSURD_SPEED_MPS),
        (NAMES[1], linear[1], ABSURD_SPEED_MPS),
        (NAMES[2], linear[2], ABSURD_SPEED_MPS),
        ("angular.z", angular_z, ABSURD_YAW_RATE_RADPS),
    ];
    if let Some(&(field, value, _)) = fields.iter().find(|f| !f.1.is_finite()) {
        return Err(Rejected::NonFinite { field, value });
    }
    if let Some(&(field, value, bound)) = fields.iter().find(|f| f.1.abs() > f.2) {
        return Err(Rejected::Absurd { field, value, bound });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const EPS: f64 = 1e-12;

    fn guard() -> SetpointGuard {
        SetpointGuard::new(GuardParams::default(), SetpointFrame::LocalNed).expect("defaults valid")
    }

    /// Ticks at 100 Hz over [from_ms, to_ms), integer milliseconds so the times are exact enough.
    /// `feed_every_ms` > 0 also feeds `sp` at that interval (before the tick of the same time).
    fn run(g: &mut SetpointGuard, from_ms: u32, to_ms: u32, guided: bool, feed: Option<(u32, Vec3, f64)>) -> Vec<(f64, Output)> {
        let mut out = Vec::new();
        let mut ms = from_ms;
        while ms < to_ms {
            let t = f64::from(ms) / 1000.0;
            if let Some((every, lin, wz)) = feed {
                if (ms - from_ms).is_multiple_of(every) {
                    assert!(g.on_setpoint(t, lin, wz).is_ok());
                }
            }
            if let Some(o) = g.tick(t, guided) {
                out.push((t, o));
            }
            ms += 10;
        }
        out
    }

    fn is_zero(sp: &SetpointLocalNed) -> bool {
        sp.vx == 0.0 && sp.vy == 0.0 && sp.vz == 0.0 && sp.yaw_rate == 0.0
    }

    #[test]
    fn watchdog_params_defaults_validate_and_deny_unknown() {
        let p = GuardParams::default();
        assert_eq!((p.timeout_s, p.max_horizontal_mps, p.max_vertical_mps), (0.5, 2.5, 4.0));
        assert_eq!((p.max_yaw_rate_radps, p.stream_rate_hz), (0.3, 20.0));
        assert_eq!(p.validate(), Ok(()));
        let bad = GuardParams { max_vertical_mps: f64::NAN, ..p.clone() };
        assert!(bad.validate().is_err_and(|e| e.contains("max_vertical_mps")));
        let slow = GuardParams { stream_rate_hz: 1.0, ..p.clone() };
        assert!(slow.validate().is_err_and(|e| e.contains("stream_rate_hz")));
        let zero_timeout = GuardParams { timeout_s: 0.0, ..p.clone() };
        assert!(SetpointGuard::new(zero_timeout, SetpointFrame::LocalNed).is_err());
        let parsed: GuardParams = serde_json::from_str(r#"{"timeout_s": 0.3}"#).expect("known field");
        assert_eq!(parsed.timeout_s, 0.3);
        assert_eq!(parsed.stream_rate_hz, 20.0);
        let typo = serde_json::from_str::<GuardParams>(r#"{"timeout": 0.3}"#);
        assert!(typo.is_err_and(|e| e.to_string().contains("timeout")));
    }

    #[test]
    fn watchdog_fresh_setpoint_streamed_at_20_hz() {
        let mut g = guard();
        // Setpoints at 20 Hz, ticks at 100 Hz, 2 s: exactly 40 outputs, 50 ms apart.
        let out = run(&mut g, 0, 2000, true, Some((50, [1.0, 0.5, 0.2], 0.1)));
        assert_eq!(out.len(), 40);
        for w in out.windows(2) {
            assert!((w[1].0 - w[0].0 - 0.05).abs() < 1e-9, "{} {}", w[0].0, w[1].0);
        }
        assert!(out.iter().all(|(_, o)| o.kind == OutputKind::Stream));
        let sp = out[0].1.setpoint;
        assert_eq!(sp, velocity_setpoint(SetpointFrame::LocalNed, [1.0, 0.5, 0.2], 0.1));
        assert_eq!((sp.vx, sp.vy, sp.vz, sp.yaw_rate), (0.5, 1.0, -0.2, -0.1));
        assert_eq!(out[0].0, 0.0); // the first setpoint goes out at once
        assert_eq!(g.stream_rate_hz(1.99), 20.0);
        assert_eq!(g.stats().accepted, 40);
        assert_eq!(g.stats().sent, 40);
        assert_eq!(g.stats().watchdog_trips, 0);

        // A timer at exactly 20 Hz that jitters up to 2 ms early still sends on every tick.
        let mut g = guard();
        let mut sent = 0;
        for k in 0..40u32 {
            let t = f64::from(k) * 0.05 - if k % 2 == 1 { 0.002 } else { 0.0 };
            assert!(g.on_setpoint(t, [1.0, 0.0, 0.0], 0.0).is_ok());
            sent += usize::from(g.tick(t, true).is_some());
        }
        assert_eq!(sent, 40);
    }

    #[test]
    fn watchdog_one_setpoint_streams_until_timeout() {
        let mut g = guard();
        assert!(g.on_setpoint(1.0, [0.5, 0.0, 0.0], 0.0).is_ok());
        let out = run(&mut g, 1000, 3000, true, None);
        let stream: Vec<f64> = out.iter().filter(|(_, o)| o.kind == OutputKind::Stream).map(|(t, _)| *t).collect();
        // 1.00, 1.05, …, 1.45: ten re-sends of the last setpoint while it is fresh.
        assert_eq!(stream.len(), 10);
        assert!(stream.iter().all(|&t| t < 1.5));
        let zeros: Vec<&(f64, Output)> = out.iter().filter(|(_, o)| o.kind == OutputKind::WatchdogZero).collect();
        assert_eq!(zeros.len(), 1, "exactly one zero");
        let (tz, z) = zeros[0];
        assert!(*tz >= 1.5 - EPS && *tz < 1.5 + 0.011, "zero at {tz}");
        assert!(is_zero(&z.setpoint));
        assert_eq!(z.setpoint.type_mask, 0x5C7);
        assert_eq!(z.setpoint.frame, 1);
        // Nothing after the zero.
        assert_eq!(out.last().map(|(t, _)| *t), Some(*tz));
        assert!(!g.is_streaming());
        assert_eq!(g.stats().watchdog_trips, 1);
        let ev = g.events();
        assert!(ev.iter().any(|e| e.kind == EventKind::WatchdogTrip && e.text.contains("watchdog") && e.kind.is_warning()));

        // A new setpoint resumes streaming at once; the trip count stays.
        assert!(g.on_setpoint(4.0, [0.0, 1.0, 0.0], 0.0).is_ok());
        assert!(g.is_streaming());
        let out = run(&mut g, 4000, 4200, true, None);
        assert_eq!(out.len(), 4);
        assert_eq!(out[0].0, 4.0);
        assert_eq!(out[0].1.setpoint.vx, 1.0); // ENU y → NED x
        assert_eq!(g.stats().watchdog_trips, 1);
        assert!(g.events().iter().any(|e| e.kind == EventKind::Resumed));
    }

    #[test]
    fn watchdog_not_in_guided_forwards_fresh_but_sends_no_zero() {
        let mut g = guard();
        // Fresh setpoints are forwarded outside GUIDED/OFFBOARD too (MAVROS does; PX4 needs the
        // stream before it accepts OFFBOARD).
        let out = run(&mut g, 0, 1000, false, Some((50, [1.0, 0.0, 0.0], 0.0)));
        assert_eq!(out.len(), 20);
        // Then they stop: no zero, streaming stops after the timeout.
        let out = run(&mut g, 1000, 3000, false, None);
        assert!(out.iter().all(|(t, o)| o.kind == OutputKind::Stream && *t < 0.95 + 0.5));
        assert!(!g.is_streaming());
        assert_eq!(g.stats().watchdog_trips, 0);
        assert_eq!(g.stats().stale_stops, 1);
        assert!(g.events().iter().any(|e| e.kind == EventKind::StreamStopped));
        // Switching to GUIDED later does not produce a late zero.
        assert!(run(&mut g, 3000, 4000, true, None).is_empty());
    }

    #[test]
    fn watchdog_limits() {
        let mut g = guard();
        // (3, 4, 0) ENU: norm 5 → 2.5 along the same direction.
        let a = g.on_setpoint(0.0, [3.0, 4.0, 0.0], 0.0).expect("accepted");
        assert!((a.linear[0] - 1.5).abs() < EPS && (a.linear[1] - 2.0).abs() < EPS);
        assert!((a.linear[0].hypot(a.linear[1]) - 2.5).abs() < EPS);
        assert_eq!(a.linear[2], 0.0);
        assert_eq!(a.clamped, Clamped { horizontal: true, vertical: false, yaw_rate: false });
        assert!((a.setpoint.vx - 2.0).abs() < EPS && (a.setpoint.vy - 1.5).abs() < EPS);
        // Vertical and yaw rate per component, sign kept.
        let b = g.on_setpoint(0.01, [0.0, 0.0, 6.0], -1.0).expect("accepted");
        assert_eq!(b.linear, [0.0, 0.0, 4.0]);
        assert_eq!(b.angular_z, -0.3);
        assert_eq!((b.setpoint.vz, b.setpoint.yaw_rate), (-4.0, 0.3));
        assert!(b.clamped.vertical && b.clamped.yaw_rate && !b.clamped.horizontal);
        let c = g.on_setpoint(0.02, [0.0, 0.0, -6.0], 1.0).expect("accepted");
        assert_eq!((c.linear[2], c.angular_z), (-4.0, 0.3));
        // Within limits: untouched, not counted.
        let d = g.on_setpoint(0.03, [1.0, -2.0, 3.9], 0.29).expect("accepted");
        assert_eq!((d.linear, d.angular_z), ([1.0, -2.0, 3.9], 0.29));
        assert!(!d.clamped.any());
        let s = g.stats();
        assert_eq!((s.accepted, s.clamped), (4, 3));
        assert_eq!((s.clamped_horizontal, s.clamped_vertical, s.clamped_yaw_rate), (1, 2, 2));
        // What is streamed is the limited setpoint.
        assert_eq!(g.tick(0.03, true).map(|o| o.setpoint), Some(d.setpoint));
        // One clamp event for the three clamps within 1 s, naming the limit.
        let ev: Vec<GuardEvent> = g.events().into_iter().filter(|e| e.kind == EventKind::Clamped).collect();
        assert_eq!(ev.len(), 1);
        assert!(ev[0].text.contains("horizontal"), "{}", ev[0].text);
    }

    #[test]
    fn limits_and_rate_set_at_run_time_apply_to_the_next_setpoint() {
        let mut g = guard();
        assert_eq!(g.on_setpoint(0.0, [3.0, 0.0, 0.0], 0.0).expect("accepted").linear, [2.5, 0.0, 0.0]);
        let lower = GuardParams { max_horizontal_mps: 1.0, stream_rate_hz: 10.0, ..GuardParams::default() };
        g.set_params(lower.clone()).unwrap();
        assert_eq!(g.on_setpoint(0.01, [3.0, 0.0, 0.0], 0.0).expect("accepted").linear, [1.0, 0.0, 0.0]);
        // Re-sent every 100 ms now: 10 in the second after the setpoint (which is renewed).
        let mut sent = 0;
        for ms in 10..1010 {
            let t = ms as f64 / 1000.0;
            if ms % 200 == 0 {
                g.on_setpoint(t, [3.0, 0.0, 0.0], 0.0).expect("accepted");
            }
            if let Some(o) = g.tick(t, true) {
                assert_eq!((o.setpoint.vx, o.setpoint.vy), (0.0, 1.0), "ENU x 1 m/s is NED east");
                sent += 1;
            }
        }
        assert!((9..=11).contains(&sent), "{sent} sent in 1 s at 10 Hz");
        let e = g.set_params(GuardParams { timeout_s: 5.0, ..lower.clone() }).unwrap_err();
        assert!(e.starts_with("timeout_s"), "{e}");
        assert_eq!(g.params(), &lower, "a refused set leaves the guard as it was");
    }

    #[test]
    fn producer_at_stream_rate_is_forwarded_one_for_one() {
        // 20 Hz with ±8 ms jitter, ticked every 1 ms (as the node's loop): one output per input.
        let mut g = guard();
        let (mut inputs, mut outputs) = (0, 0);
        let arrivals: Vec<i64> = (0..40).map(|k| 50 * k + if k % 2 == 0 { 8 } else { -8 }).map(|t: i64| t.max(0)).collect();
        for ms in 0..2000i64 {
            let t = ms as f64 / 1000.0;
            if arrivals.contains(&ms) {
                g.on_setpoint(t, [1.0, 0.0, 0.0], 0.0).expect("valid");
                inputs += 1;
            }
            if g.tick(t, true).is_some() {
                outputs += 1;
            }
        }
        assert_eq!(inputs, 40);
        assert_eq!(outputs, 40, "no duplicates");
        // 10 Hz input: filled in to 20 Hz on average.
        let mut g = guard();
        let mut outputs = 0;
        for ms in 0..2000i64 {
            let t = ms as f64 / 1000.0;
            if ms % 100 == 0 {
                g.on_setpoint(t, [1.0, 0.0, 0.0], 0.0).expect("valid");
            }
            if g.tick(t, true).is_some() {
                outputs += 1;
            }
        }
        assert_eq!(outputs, 40);
    }

    #[test]
    fn watchdog_bad_values_rejected_zero_streamed() {
        let fields = ["linear.x", "linear.y", "linear.z", "angular.z"];
        for (i, field) in fields.iter().enumerate() {
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let mut g = guard();
                assert!(g.on_setpoint(0.0, [1.0, 1.0, 1.0], 0.1).is_ok());
                assert!(g.tick(0.0, true).is_some()); // next due at 0.05
                let mut lin = [1.0, 1.0, 1.0];
                let mut wz = 0.1;
                if i < 3 {
                    lin[i] = bad;
                } else {
                    wz = bad;
                }
                let r = g.on_setpoint(0.02, lin, wz).expect_err("rejected");
                assert_eq!(r.kind(), RejectKind::NonFinite);
                assert!(matches!(r, Rejected::NonFinite { field: f, .. } if f == *field));
                assert!(r.to_string().contains(field), "{r}");
                // Zero goes out at once, not at the next slot; and keeps streaming while the bad
                // input counts as alive.
                let o = g.tick(0.02, true).expect("zero sent at once");
                assert_eq!(o.kind, OutputKind::Stream);
                assert!(is_zero(&o.setpoint));
                assert!(g.tick(0.03, true).is_none());
                assert!(g.tick(0.07, true).is_none(), "first re-send 1.5 periods after");
                assert!(g.tick(0.1, true).is_some_and(|o| is_zero(&o.setpoint)));
                assert_eq!(g.stats().rejected_non_finite, 1);
                assert_eq!(g.stats().rejected(), 1);
                assert_eq!(g.stats().accepted, 1);
            }
        }
        // Absurd but finite.
        let mut g = guard();
        let r = g.on_setpoint(0.0, [0.0, 60.0, 0.0], 0.0).expect_err("absurd");
        assert_eq!(r, Rejected::Absurd { field: "linear.y", value: 60.0, bound: ABSURD_SPEED_MPS });
        assert!(r.to_string().contains("linear.y") && r.to_string().contains("60"));
        let r = g.on_setpoint(0.01, [0.0, 0.0, 0.0], -25.0).expect_err("absurd");
        assert!(matches!(r, Rejected::Absurd { field: "angular.z", .. }));
        assert_eq!(g.stats().rejected_absurd, 2);
        assert!(g.tick(0.01, true).is_some_and(|o| is_zero(&o.setpoint)));
        // 50 m/s exactly is not absurd (clamped instead).
        assert!(g.on_setpoint(0.02, [50.0, 0.0, 0.0], 0.0).is_ok());
        // A rejected setpoint with nothing after it still ends in a watchdog trip.
        let mut g = guard();
        assert!(g.on_setpoint(0.0, [f64::NAN, 0.0, 0.0], 0.0).is_err());
        let out = run(&mut g, 0, 1000, true, None);
        assert!(out.iter().all(|(_, o)| is_zero(&o.setpoint)));
        assert_eq!(out.iter().filter(|(_, o)| o.kind == OutputKind::WatchdogZero).count(), 1);
    }

    #[test]
    fn watchdog_time_jumps() {
        // Backwards: no panic, no burst, the stale setpoint does not live longer than timeout_s.
        let mut g = guard();
        let out = run(&mut g, 10_000, 10_200, true, Some((50, [1.0, 0.0, 0.0], 0.0)));
        assert_eq!(out.len(), 4);
        let out = run(&mut g, 5_000, 7_000, true, None);
        assert!(!out.is_empty() && out[0].0 == 5.0, "schedule restarted at once");
        for w in out.windows(2) {
            assert!(w[1].0 - w[0].0 >= 0.05 - 1e-9, "no burst");
        }
        let zero_at: Vec<f64> = out.iter().filter(|(_, o)| o.kind == OutputKind::WatchdogZero).map(|(t, _)| *t).collect();
        assert_eq!(zero_at.len(), 1);
        assert!(zero_at[0] <= 5.5 + 1e-9, "{zero_at:?}");
        assert_eq!(g.stats().clock_backwards, 1);
        assert!(g.events().iter().any(|e| e.kind == EventKind::ClockBackwards));

        // Forward jump within the timeout: one output, then the schedule goes on from there.
        let mut g = guard();
        assert!(g.on_setpoint(0.0, [1.0, 0.0, 0.0], 0.0).is_ok());
        assert!(g.tick(0.0, true).is_some());
        assert!(g.tick(0.3, true).is_some());
        assert!(g.tick(0.3, true).is_none());
        assert!(g.tick(0.33, true).is_none());
        assert!(g.tick(0.35, true).is_some());
        // Forward jump past the timeout: a single zero, no catch-up.
        let out = run(&mut g, 5_000, 6_000, true, None);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].1.kind, OutputKind::WatchdogZero);

        // Non-finite times: refused, nothing changes, no panic.
        let mut g = guard();
        assert_eq!(g.on_setpoint(f64::NAN, [0.0; 3], 0.0).map_err(|r| r.kind()), Err(RejectKind::BadTime));
        assert!(g.tick(f64::INFINITY, true).is_none());
        assert!(!g.is_streaming());
        assert_eq!(g.stats().rejected_bad_time, 1);
        assert_eq!(g.stream_rate_hz(f64::NAN), 0.0);
    }

    #[test]
    fn watchdog_events_rate_limited() {
        let mut g = guard();
        for k in 0..10u32 {
            let t = f64::from(k) * 0.05;
            assert!(g.on_setpoint(t, [f64::NAN, 0.0, 0.0], 0.0).is_err());
            assert!(g.on_setpoint(t, [0.0, 0.0, 99.0], 0.0).is_err());
        }
        let ev = g.events();
        assert_eq!(ev.len(), 2, "one per reason per second: {ev:?}");
        assert!(g.events().is_empty(), "drained");
        assert_eq!(g.stats().events_suppressed, 18);
        assert_eq!(g.stats().rejected_non_finite, 10);
        assert_eq!(g.stats().rejected_absurd, 10);
        // 1 s after the first, the next one carries the count of those suppressed.
        assert!(g.on_setpoint(0.99, [f64::NAN, 0.0, 0.0], 0.0).is_err());
        assert!(g.events().is_empty());
        assert!(g.on_setpoint(1.0, [f64::NAN, 0.0, 0.0], 0.0).is_err());
        let ev = g.events();
        assert_eq!(ev.len(), 1);
        assert_eq!(ev[0].kind, EventKind::Rejected(RejectKind::NonFinite));
        assert!(ev[0].text.contains("(10 more since last)"), "{}", ev[0].text);
        assert!(ev[0].text.contains("linear.x") && ev[0].text.contains("NaN"));
        assert_eq!(ev[0].t_s, 1.0);
    }

    #[test]
    fn watchdog_body_ned_frame_and_diagnostics() {
        let mut g = SetpointGuard::new(GuardParams::default(), SetpointFrame::BodyNed).expect("valid");
        assert_eq!(g.frame(), SetpointFrame::BodyNed);
        // FLU forward 3, left 4 → norm-clamped (1.5, 2.0), FRD (1.5, −2.0), frame 8.
        let a = g.on_setpoint(0.0, [3.0, 4.0, 1.0], 0.2).expect("accepted");
        assert!((a.setpoint.vx - 1.5).abs() < EPS && (a.setpoint.vy + 2.0).abs() < EPS);
        assert_eq!((a.setpoint.vz, a.setpoint.yaw_rate, a.setpoint.frame), (-1.0, -0.2, 8));
        let out = run(&mut g, 0, 1000, true, None);
        let z = out.last().expect("zero").1;
        assert_eq!(z.kind, OutputKind::WatchdogZero);
        assert_eq!(z.setpoint.frame, 8);
        assert!(is_zero(&z.setpoint));
        let d = g.diagnostic_values(0.9);
        let get = |k: &str| d.iter().find(|(n, _)| *n == k).map(|(_, v)| v.clone());
        assert_eq!(get("watchdog trips").as_deref(), Some("1"));
        assert_eq!(get("setpoints accepted").as_deref(), Some("1"));
        assert_eq!(get("clamped horizontal").as_deref(), Some("1"));
        assert_eq!(get("streaming").as_deref(), Some("false"));
        assert_eq!(get("stream rate (Hz)").as_deref(), Some("11.0")); // 10 streamed + the zero
    }

    #[test]
    fn watchdog_deterministic() {
        let script = |g: &mut SetpointGuard| {
            let mut log = Vec::new();
            for k in 0..300u32 {
                let t = f64::from(k) * 0.01;
                if k % 7 == 0 && k < 150 {
                    let v = f64::from(k) * 0.1 - 5.0;
                    let _ = g.on_setpoint(t, [v, -v, v * 0.5], v * 0.1);
                }
                if let Some(o) = g.tick(t, k > 20) {
                    log.push(format!("{t:.2} {o:?}"));
                }
            }
            log.extend(g.events().into_iter().map(|e| e.text));
            log
        };
        assert_eq!(script(&mut guard()), script(&mut guard()));
    }
}
