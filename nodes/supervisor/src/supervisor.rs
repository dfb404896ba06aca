//! The supervisor's logic with no DDS in it: fed `/mavros/state`, the local pose, segments,
//! the controller's commands, the operator's start/abort and — for the full mission — plume
//! boxes, `camera_info` and the smoke flow, it steps the state machine ([`crate::machine`]) at
//! 20 Hz and gives the ENU velocity setpoint to send, if any, the gimbal command and the mode
//! perception should be in. It is the only part of plumetrack that commands the vehicle, and it
//! never does unless the vehicle is in a guided mode with the link up.
use plume_interfaces::geometry_msgs::{PoseStamped, Twist, TwistStamped, Vector3};
use plume_interfaces::mavros_msgs::{MountControl, State as FcuState};
use plume_interfaces::plume_msgs::{ControllerAction, MissionState, SmokeFlow, SmokeSegment};
use plume_interfaces::sensor_msgs::CameraInfo;
use plume_interfaces::std_srvs::TriggerResponse;
use plume_interfaces::vision_msgs::Detection2DArray;

use crate::descent::{self, PlumeBox, Survey};
use crate::machine::{fire, next, Event, State};
use crate::params::SupervisorParams;
use plume_frames::vector_level_flu_to_enu;
use plume_runtime::clock::{order, out_of_date, Order};

const NS: f64 = 1e9;

#[derive(Debug, Clone, PartialEq)]
struct Vehicle {
    connected: bool,
    mode: String,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Pose {
    x: f64,
    y: f64,
    z: f64,
    yaw: f64,
    received_ns: i64,
}

/// A state change: what fired and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Transition {
    pub from: State,
    pub to: State,
    pub event: Event,
    pub reason: String,
}

/// One step's output.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Output {
    pub transition: Option<Transition>,
    /// The ENU velocity setpoint to send now (`/mavros/setpoint_velocity/cmd_vel`), if any.
    pub setpoint: Option<Twist>,
    /// A gimbal command to send now (`/mavros/mount_control/command`), if any.
    pub mount: Option<MountControl>,
    /// Perception's `mode` to set now (`<perception.node>/set_parameters`), if a request is due.
    pub perception_mode: Option<&'static str>,
}

/// Perception's mode as the full mission wants it, and whether perception said yes.
#[derive(Debug, Clone, Default, PartialEq)]
struct ModeRequest {
    wanted: Option<&'static str>,
    answered: bool,
    sent_ns: Option<i64>,
    last_refusal: String,
}

/// The mission supervisor.
#[derive(Debug, Clone)]
pub struct Supervisor {
    p: SupervisorParams,
    state: State,
    entered_ns: i64,
    reason: String,
    run_started_ns: Option<i64>,
    /// A start asked for, and by whom (`supervisor/start` or `autostart`).
    start_requested: Option<&'static str>,
    abort_requested: bool,
    vehicle: Option<Vehicle>,
    pose: Option<Pose>,
    /// Newest segment: stamp and `valid`.
    segment: Option<(i64, bool)>,
    /// Segments are aged from here at the latest: entering TRACKING from the descent, when
    /// perception has only just been asked to segment.
    segments_from_ns: i64,
    lost_since_ns: Option<i64>,
    /// Newest controller command: when received, and the body-frame twist.
    command: Option<(i64, Twist)>,
    controller: String,
    controller_reason: String,
    /// The descending phase: the image size (`camera_info`), the newest box, where SEARCH began,
    /// the survey, the upwind heading, the height REACQUIRE began at and its returns so far.
    image_size: Option<(u32, u32)>,
    plume_box: Option<PlumeBox>,
    /// The vehicle's yaw when `plume_box` arrived (NaN without a pose then), rad.
    plume_box_yaw: f64,
    search_centre: [f64; 2],
    survey: Survey,
    upwind: Option<f64>,
    reacquire_from_m: f64,
    retries: u32,
    mode: ModeRequest,
}

impl Supervisor {
    pub fn new(p: SupervisorParams, now_ns: i64) -> Supervisor {
        let start_requested = p.autostart.then_some("autostart");
        Supervisor {
            p,
            state: State::Idle,
            entered_ns: now_ns,
            reason: "started up".into(),
            run_started_ns: None,
            start_requested,
            abort_requested: false,
            vehicle: None,
            pose: None,
            segment: None,
            segments_from_ns: i64::MIN,
            lost_since_ns: None,
            command: None,
            controller: String::new(),
            controller_reason: String::new(),
            image_size: None,
            plume_box: None,
            plume_box_yaw: f64::NAN,
            search_centre: [0.0; 2],
            survey: Survey::default(),
            upwind: None,
            reacquire_from_m: 0.0,
            retries: 0,
            mode: ModeRequest::default(),
        }
    }

    /// New parameters at run time: they apply from the next event (timeouts, limits, the
    /// minimum height, the geofence). `autostart` and `guided_modes` are read-only, so unchanged.
    pub fn set_params(&mut self, p: SupervisorParams) {
        self.p = p;
    }

    pub fn params(&self) -> &SupervisorParams {
        &self.p
    }

    pub fn state(&self) -> State {
        self.state
    }

    pub fn reason(&self) -> &str {
        &self.reason
    }

    pub fn on_fcu_state(&mut self, s: &FcuState) {
        self.vehicle = Some(Vehicle { connected: s.connected, mode: s.mode.clone() });
    }

    /// `/mavros/local_position/pose`, ENU relative to home. A pose with non-finite values is
    /// refused (the last good one stays, and ages).
    pub fn on_pose(&mut self, m: &PoseStamped, now_ns: i64) -> Result<(), String> {
        let (p, q) = (m.pose.position, m.pose.orientation);
        if ![p.x, p.y, p.z, q.x, q.y, q.z, q.w].iter().all(|v| v.is_finite()) {
            return Err(format!("/mavros/local_position/pose: non-finite value in {m:?}"));
        }
        self.pose = Some(Pose { x: p.x, y: p.y, z: p.z, yaw: q.yaw(), received_ns: now_ns });
        Ok(())
    }

    /// `smoke/segment` (the controller checks its contents; here only its stamp and `valid` count).
    /// One from before the clock went back (a restarted simulation) replaces the old run's
    /// segment, and its smoke-lost time and handover are dropped.
    pub fn on_segment(&mut self, s: &SmokeSegment) {
        let stamp_ns = s.header.stamp.as_nanos();
        match order(self.segment.map(|(t, _)| t), stamp_ns) {
            Order::Newer => {}
            Order::Late => return,
            Order::ClockWentBack => {
                self.lost_since_ns = None;
                self.segments_from_ns = i64::MIN;
            }
        }
        // older than the handover to segmentation (of the top-down view)
        if stamp_ns < self.segments_from_ns {
            return;
        }
        self.segment = Some((stamp_ns, s.valid));
        if s.valid {
            self.lost_since_ns = None;
        } else if self.lost_since_ns.is_none() {
            self.lost_since_ns = Some(stamp_ns);
        }
    }

    /// `controller/cmd_vel` (body FLU). A command with non-finite values is refused.
    pub fn on_command(&mut self, c: &TwistStamped, now_ns: i64) -> Result<(), String> {
        let (l, a) = (c.twist.linear, c.twist.angular);
        if ![l.x, l.y, l.z, a.x, a.y, a.z].iter().all(|v| v.is_finite()) {
            return Err(format!("controller/cmd_vel: non-finite value in {:?}", c.twist));
        }
        self.command = Some((now_ns, c.twist));
        Ok(())
    }

    /// `smoke/detections`: the best box of at least `search.min_box_score` becomes the newest
    /// (none is kept before `camera_info` gave the image size).
    pub fn on_detections(&mut self, d: &Detection2DArray) {
        let Some((w, h)) = self.image_size else { return };
        if let Some(b) = descent::best_box(d, w, h, self.p.search.min_box_score) {
            // the newest box, or the first after the clock went back (a restarted simulation)
            if order(self.plume_box.map(|o| o.stamp_ns), b.stamp_ns) != Order::Late {
                self.plume_box = Some(b);
                self.plume_box_yaw = self.pose.map_or(f64::NAN, |p| p.yaw);
            }
        }
    }

    /// `camera/camera_info`: the image size boxes are measured against.
    pub fn on_camera_info(&mut self, c: &CameraInfo) {
        if c.width > 0 && c.height > 0 {
            self.image_size = Some((c.width, c.height));
        }
    }

    /// `smoke/flow`: a sample for the survey while it runs. True when it was counted.
    pub fn on_flow(&mut self, f: &SmokeFlow) -> bool {
        self.state == State::FlowSurvey && self.survey.add(f.header.stamp.as_nanos(), f64::from(f.direction_enu_rad))
    }

    /// Perception's answer to a mode request: `ok` false keeps the request going (it is resent).
    pub fn on_mode_reply(&mut self, mode: &str, ok: bool, reason: &str) {
        if self.mode.wanted == Some(mode) {
            self.mode.answered = ok;
            if !ok {
                self.mode.last_refusal = format!("perception refused mode {mode}: {reason}");
            }
        }
    }

    /// The mode wanted of perception, and whether it was granted.
    pub fn perception_mode(&self) -> (Option<&'static str>, bool) {
        (self.mode.wanted, self.mode.answered)
    }

    fn want_mode(&mut self, mode: &'static str) {
        if self.mode.wanted != Some(mode) {
            self.mode = ModeRequest { wanted: Some(mode), ..ModeRequest::default() };
        }
    }

    /// The active controller as `controller/action` gives it: `pid` or `drl`, `auto(pid)` or
    /// `auto(drl)` when the operator chose `auto`, and why it is the active one. True when either
    /// changed.
    pub fn on_controller(&mut self, a: &ControllerAction) -> bool {
        let label = if a.mode == "auto" { format!("auto({})", a.controller) } else { a.controller.clone() };
        let changed = label != self.controller || a.switch_reason != self.controller_reason;
        self.controller = label;
        a.switch_reason.clone_into(&mut self.controller_reason);
        changed
    }

    /// `supervisor/start`: begins a run from IDLE or DONE (on the next step).
    pub fn start(&mut self) -> TriggerResponse {
        if next(self.state, Event::Start).is_some() {
            self.start_requested = Some("the operator (supervisor/start)");
            TriggerResponse { success: true, message: format!("starting from {}: waiting for a guided mode", self.state.name()) }
        } else {
            TriggerResponse { success: false, message: format!("cannot start in {}: abort first", self.state.name()) }
        }
    }

    /// `supervisor/abort`: ends the run (DONE) or resets to IDLE (from WAIT_FOR_GUIDED, DONE, FAILSAFE).
    pub fn abort(&mut self) -> TriggerResponse {
        match next(self.state, Event::Abort) {
            Some(to) => {
                self.abort_requested = true;
                TriggerResponse { success: true, message: format!("aborting: {} -> {}", self.state.name(), to.name()) }
            }
            None => TriggerResponse { success: false, message: format!("nothing to abort in {}", self.state.name()) },
        }
    }

    fn link_ok(&self, now_ns: i64) -> bool {
        let pose_fresh = self.pose.is_some_and(|p| (now_ns - p.received_ns) as f64 / NS <= self.p.link_timeout_s);
        self.vehicle.as_ref().is_some_and(|v| v.connected) && pose_fresh
    }

    fn guided(&self) -> bool {
        self.vehicle.as_ref().is_some_and(|v| self.p.guided_modes.contains(&v.mode))
    }

    /// The time segments are judged by: the newest one's stamp, or the handover to segmentation
    /// when that is later.
    fn segment_time_ns(&self) -> Option<i64> {
        let from = self.segment.map_or(self.segments_from_ns, |(t, _)| t.max(self.segments_from_ns));
        (from > i64::MIN).then_some(from)
    }

    fn segment_age_s(&self, now_ns: i64) -> Option<f64> {
        self.segment_time_ns().map(|t| (now_ns - t) as f64 / NS)
    }

    fn command_age_s(&self, now_ns: i64) -> Option<f64> {
        self.command.map(|(t, _)| (now_ns - t) as f64 / NS)
    }

    /// A segment or command older than `perception_timeout_s`, or stamped that far ahead of the
    /// clock (a bad stamp, a clock that went back since), is stale.
    fn stale(&self, now_ns: i64) -> bool {
        let limit_ns = (self.p.perception_timeout_s * NS) as i64;
        let old = |t: Option<i64>| t.is_none_or(|t| out_of_date(now_ns, t, limit_ns));
        old(self.segment_time_ns()) || old(self.command.map(|(t, _)| t))
    }

    fn box_age_s(&self, now_ns: i64) -> Option<f64> {
        self.plume_box.map(|b| (now_ns - b.stamp_ns) as f64 / NS)
    }

    fn fresh_box(&self, now_ns: i64, limit_s: f64) -> Option<PlumeBox> {
        self.plume_box.filter(|b| !out_of_date(now_ns, b.stamp_ns, (limit_s * NS) as i64))
    }

    fn full(&self) -> bool {
        self.p.mission_full() == Some(true)
    }

    /// The events that hold at `now_ns`.
    pub fn events(&self, now_ns: i64) -> Vec<Event> {
        let link = self.link_ok(now_ns);
        let since = |t: i64| (now_ns - t) as f64 / NS;
        let mut e = Vec::new();
        let mut add = |cond: bool, ev: Event| {
            if cond {
                e.push(ev)
            }
        };
        add(self.abort_requested, Event::Abort);
        add(self.start_requested.is_some(), Event::Start);
        add(link && !self.guided(), Event::NotGuided);
        add(!link, Event::LinkLost);
        add(self.pose.is_some_and(|p| p.z < self.p.min_height_m), Event::BelowMinHeight);
        add(self.p.geofence_radius_m > 0.0 && self.pose.is_some_and(|p| p.x.hypot(p.y) > self.p.geofence_radius_m), Event::OutsideGeofence);
        add(self.p.duration_s > 0.0 && self.run_started_ns.is_some_and(|t| since(t) >= self.p.duration_s), Event::DurationOver);
        add(self.state == State::Hold && since(self.entered_ns) > self.p.hold_timeout_s, Event::HoldTooLong);
        add(self.state == State::Search && since(self.entered_ns) > self.p.search.max_time_s, Event::SearchTooLong);
        let climbed = self.pose.map_or(0.0, |p| p.z - self.reacquire_from_m);
        add(
            self.state == State::Reacquire && (self.retries >= self.p.reacquire.max_retries || climbed >= self.p.reacquire.max_climb_m),
            Event::ReacquireFailed,
        );
        add(self.stale(now_ns), Event::PerceptionStale);
        add(self.lost_since_ns.is_some_and(|t| since(t) > self.p.smoke_lost_timeout_s), Event::LostTooLong);
        let height = self.pose.map_or(f64::NAN, |p| p.z);
        add(link && self.guided() && self.full() && height > self.p.descend.tracking_height_m, Event::GuidedAbove);
        add(link && self.guided(), Event::Guided);
        add(link && self.guided() && !self.stale(now_ns), Event::AllClear);
        add(height <= self.p.descend.tracking_height_m, Event::AtTrackingHeight);
        // Low, a box lost while it lay under the vehicle is the plume filling the view (the
        // detector then finds no box), not the plume gone: the descent goes on straight down.
        let low_loss = self.p.descend.steer_when_low && !self.plume_box.is_some_and(|b| descent::under(&b));
        add((height > self.p.descend.guided_above_m || low_loss) && self.fresh_box(now_ns, self.p.descend.box_lost_s).is_none(), Event::BoxLost);
        add(self.state == State::FlowSurvey && self.survey.elapsed_s(now_ns) > self.p.survey.max_time_s, Event::SurveyTooLong);
        add(self.state == State::FlowSurvey && self.survey.stable(&self.p.survey).is_some(), Event::FlowStable);
        add(self.upwind.zip(self.pose).is_some_and(|(u, p)| descent::aligned(p.yaw, u, &self.p.align)), Event::Aligned);
        add(self.fresh_box(now_ns, self.p.search.box_timeout_s).is_some(), Event::BoxSeen);
        add(self.segment.is_some_and(|(_, v)| !v), Event::SmokeLost);
        add(self.segment.is_some_and(|(_, v)| v), Event::SmokeSeen);
        e
    }

    /// What WAIT_FOR_GUIDED sends, for its reasons.
    fn waiting_stream(&self) -> &'static str {
        if self.p.hold_stream_while_waiting {
            "; zero-velocity setpoints stream for the handover"
        } else {
            ""
        }
    }

    fn explain(&self, e: Event, now_ns: i64) -> String {
        let age = |a: Option<f64>| a.map_or("never".to_owned(), |a| format!("{a:.2} s ago"));
        let pose = self.pose;
        match e {
            Event::Abort => "aborted by the operator (supervisor/abort)".into(),
            Event::Start => format!("started by {}{}", self.start_requested.unwrap_or("the operator"), self.waiting_stream()),
            Event::NotGuided => {
                format!(
                    "vehicle in {}, not in a guided mode ({}): the pilot has it, commands stop{}",
                    self.vehicle.as_ref().map_or("?", |v| &v.mode),
                    self.p.guided_modes.join(", "),
                    self.waiting_stream()
                )
            }
            Event::LinkLost => match (&self.vehicle, pose) {
                (Some(v), _) if !v.connected => "link lost: /mavros/state says disconnected".into(),
                (None, _) => "link lost: no /mavros/state yet".into(),
                (_, p) => format!("link lost: last local pose {}", age(p.map(|p| (now_ns - p.received_ns) as f64 / NS))),
            },
            Event::BelowMinHeight => format!("below the minimum height: {:.2} m above home < {:.2} m", pose.map_or(f64::NAN, |p| p.z), self.p.min_height_m),
            Event::OutsideGeofence => {
                format!("outside the geofence: {:.1} m from home > {:.1} m", pose.map_or(f64::NAN, |p| p.x.hypot(p.y)), self.p.geofence_radius_m)
            }
            Event::DurationOver => format!("duration of {:.1} s reached", self.p.duration_s),
            Event::HoldTooLong => format!("held for more than {:.1} s", self.p.hold_timeout_s),
            Event::PerceptionStale => format!(
                "perception stale: last smoke/segment stamp {}, last controller/cmd_vel {} (limit {:.2} s)",
                age(self.segment_age_s(now_ns)),
                age(self.command_age_s(now_ns)),
                self.p.perception_timeout_s
            ),
            Event::LostTooLong => format!("smoke lost for more than {:.1} s", self.p.smoke_lost_timeout_s),
            Event::SearchTooLong => format!("no plume box seen in {:.0} s of search", self.p.search.max_time_s),
            Event::ReacquireFailed => {
                if self.retries >= self.p.reacquire.max_retries {
                    format!("plume box lost again after {} returns to the descent: holding", self.retries)
                } else {
                    format!("climbed {:.1} m without seeing the plume box again: holding", self.p.reacquire.max_climb_m)
                }
            }
            Event::GuidedAbove => format!(
                "vehicle in {} at {:.1} m, above the tracking height ({:.1} m): searching for the plume, gimbal down",
                self.vehicle.as_ref().map_or("?", |v| &v.mode),
                pose.map_or(f64::NAN, |p| p.z),
                self.p.descend.tracking_height_m
            ),
            Event::Guided => format!("vehicle in {}: tracking", self.vehicle.as_ref().map_or("?", |v| &v.mode)),
            Event::AtTrackingHeight => {
                format!(
                    "at {:.1} m (tracking height {:.1} m): gimbal forward, perception segmenting",
                    pose.map_or(f64::NAN, |p| p.z),
                    self.p.descend.tracking_height_m
                )
            }
            Event::BoxLost => {
                format!("plume box lost: last seen {} (limit {:.1} s); climbing to find it", age(self.box_age_s(now_ns)), self.p.descend.box_lost_s)
            }
            Event::SurveyTooLong => {
                let f = self.survey.figures();
                format!(
                    "no stable flow in {:.0} s ({} samples over {:.1} s, stability {:.2}): descending with the heading kept",
                    self.p.survey.max_time_s, f.samples, f.span_s, f.stability
                )
            }
            Event::FlowStable => {
                let f = self.survey.figures();
                format!(
                    "smoke flows toward {:.0}° ENU ({} samples over {:.1} s, stability {:.2}): turning upwind to {:.0}°",
                    f.mean_rad.to_degrees(),
                    f.samples,
                    f.span_s,
                    f.stability,
                    descent::upwind_of(f.mean_rad).to_degrees()
                )
            }
            Event::Aligned => format!("facing upwind ({:.0}° ENU): descending", self.upwind.unwrap_or(f64::NAN).to_degrees()),
            Event::BoxSeen => match self.plume_box {
                Some(b) => format!("plume box at ({:.2}, {:.2}) of the image, {:.0} x {:.0} %, score {:.2}", b.cx, b.cy, 100.0 * b.w, 100.0 * b.h, b.score),
                None => "plume box seen".into(),
            },
            Event::AllClear => "link, perception and controller back: tracking".into(),
            Event::SmokeLost => "smoke lost: no valid segment".into(),
            Event::SmokeSeen => "smoke regained".into(),
        }
    }

    /// One step at `now_ns`: at most one transition, then the setpoint for the (new) state.
    pub fn tick(&mut self, now_ns: i64) -> Output {
        let mut out = Output::default();
        let events = self.events(now_ns);
        let fired = fire(self.state, &events).map(|(event, to)| (event, to, self.explain(event, now_ns)));
        self.start_requested = None;
        self.abort_requested = false;
        if let Some((event, to, reason)) = fired {
            let from = self.state;
            let gimbal = |pitch_deg: f64| MountControl { mode: MountControl::MAV_MOUNT_MODE_MAVLINK_TARGETING, pitch: pitch_deg as f32, ..Default::default() };
            if to == State::Tracking && matches!(from, State::WaitForGuided | State::Descend) {
                out.mount = Some(gimbal(self.p.tracking_gimbal_pitch_deg));
                if self.full() {
                    self.want_mode("segment");
                    self.segments_from_ns = now_ns;
                }
                if from == State::Descend {
                    // a segment from before the descent (perception segmenting until it took
                    // the detect mode) is of another view: the smoke-lost clock starts afresh
                    self.segment = None;
                    self.lost_since_ns = None;
                }
                if self.run_started_ns.is_none() {
                    self.run_started_ns = Some(now_ns);
                }
            }
            match (from, to) {
                (_, State::Search) => {
                    out.mount = Some(gimbal(self.p.search.gimbal_pitch_deg));
                    self.want_mode("detect");
                    self.search_centre = self.pose.map_or([0.0; 2], |p| [p.x, p.y]);
                    self.upwind = None;
                    self.retries = 0;
                }
                (_, State::FlowSurvey) => self.survey.start(now_ns),
                (State::FlowSurvey, State::AlignUpwind) => self.upwind = self.survey.stable(&self.p.survey).map(descent::upwind_of),
                (_, State::Reacquire) => self.reacquire_from_m = self.pose.map_or(0.0, |p| p.z),
                (State::Reacquire, State::Descend) => self.retries += 1,
                _ => {}
            }
            if event == Event::Start {
                self.run_started_ns = None;
            }
            self.state = to;
            self.entered_ns = now_ns;
            self.reason.clone_from(&reason);
            out.transition = Some(Transition { from, to, event, reason });
        }
        out.setpoint = self.setpoint(now_ns);
        out.perception_mode = self.mode_request_due(now_ns);
        out
    }

    /// The mode request to (re)send now: once, then every `perception.resend_s` until answered.
    fn mode_request_due(&mut self, now_ns: i64) -> Option<&'static str> {
        let wanted = self.mode.wanted.filter(|_| !self.mode.answered)?;
        let due = self.mode.sent_ns.is_none_or(|t| (now_ns - t) as f64 / NS >= self.p.perception.resend_s);
        due.then(|| {
            self.mode.sent_ns = Some(now_ns);
            wanted
        })
    }

    /// Why perception is not yet in the mode wanted, if it is not.
    pub fn mode_problem(&self) -> Option<String> {
        let wanted = self.mode.wanted.filter(|_| !self.mode.answered)?;
        Some(if self.mode.last_refusal.is_empty() { format!("waiting for perception to accept mode {wanted}") } else { self.mode.last_refusal.clone() })
    }

    /// The descending phase's ENU velocity and yaw rate for the current state: the spiral is
    /// flown in ENU, the rest is set in the body frame (FLU) and turned by the pose's yaw.
    fn descent_command(&self, now_ns: i64, pose: &Pose) -> ([f64; 3], f64) {
        let d = &self.p;
        // forward is upwind only once the survey found the wind and the vehicle turned into it
        let chase = if self.upwind.is_some() { d.descend.chase_upwind_mps } else { 0.0 };
        let body = match self.state {
            State::Search => {
                let v = descent::spiral_velocity([pose.x, pose.y], self.search_centre, d.search.speed_mps, d.search.spacing_m);
                return ([v[0], v[1], 0.0], 0.0);
            }
            State::FlowSurvey | State::AlignUpwind => {
                let hold = match self.fresh_box(now_ns, d.search.box_timeout_s) {
                    Some(b) if d.survey.hold_box => descent::centre_on_box(&b, d.descend.gain),
                    _ => [0.0; 3],
                };
                let wz = if self.state == State::AlignUpwind { self.upwind.map_or(0.0, |u| descent::yaw_rate(pose.yaw, u, &d.align)) } else { 0.0 };
                (hold, wz)
            }
            State::Descend => (descent::descent_velocity(self.fresh_box(now_ns, d.descend.box_lost_s).as_ref(), pose.z, &d.descend, chase), 0.0),
            State::Reacquire => {
                let turned = plume_frames::wrap_pi(pose.yaw - self.plume_box_yaw);
                (descent::reacquire_velocity(self.plume_box.as_ref(), turned, &d.reacquire, chase), 0.0)
            }
            _ => ([0.0; 3], 0.0),
        };
        (vector_level_flu_to_enu(body.0, pose.yaw), body.1)
    }

    /// The ENU setpoint for the current state, if the supervisor may command now.
    fn setpoint(&self, now_ns: i64) -> Option<Twist> {
        if self.state == State::WaitForGuided {
            // the hold stream a PX4 needs before it accepts OFFBOARD; nothing flies on it outside
            // the guided modes, and the first step in one is already TRACKING
            return (self.p.hold_stream_while_waiting && self.link_ok(now_ns)).then(Twist::default);
        }
        if !(self.state.commands() && self.link_ok(now_ns) && self.guided()) {
            return None;
        }
        let pose = self.pose?;
        let forward = matches!(self.state, State::Tracking | State::SmokeLost) && !self.stale(now_ns);
        let mut yaw_rate = 0.0;
        let mut v = if self.state.descending() {
            let (enu, wz) = self.descent_command(now_ns, &pose);
            yaw_rate = wz;
            enu.into()
        } else {
            match (forward, self.command) {
                (true, Some((_, c))) => vector_level_flu_to_enu(c.linear.into(), pose.yaw).into(),
                _ => Vector3::default(),
            }
        };
        let h = v.x.hypot(v.y);
        if h > self.p.max_horizontal_mps {
            let k = self.p.max_horizontal_mps / h;
            v.x *= k;
            v.y *= k;
        }
        v.z = v.z.clamp(-self.p.max_vertical_mps, self.p.max_vertical_mps);
        if pose.z < self.p.min_height_m {
            v.z = self.p.climb_mps.min(self.p.max_vertical_mps);
        } else if pose.z < self.p.min_height_m + self.p.min_height_margin_m {
            v.z = v.z.max(0.0);
        }
        Some(Twist { linear: v, angular: Vector3 { x: 0.0, y: 0.0, z: yaw_rate } })
    }

    /// `supervisor/state` at `now_ns`.
    pub fn state_msg(&self, now_ns: i64) -> MissionState {
        let tracking = matches!(self.state, State::Tracking | State::SmokeLost | State::Hold);
        MissionState {
            header: Default::default(),
            phase: self.state.phase(),
            phase_name: self.state.name().into(),
            controller: if tracking { self.controller.clone() } else { String::new() },
            reason: self.reason.clone(),
            altitude_m: self.pose.map_or(f32::NAN, |p| p.z as f32),
            smoke_visible: self.segment.is_some_and(|(_, v)| v),
            time_in_phase_s: ((now_ns - self.entered_ns) as f64 / NS) as f32,
            upwind_heading_rad: self.upwind.map_or(f32::NAN, |u| u as f32),
            controller_reason: if tracking { self.controller_reason.clone() } else { String::new() },
        }
    }
}

#[cfg(test)]
mod tests {
    use plume_interfaces::builtin_interfaces::Time;
    use plume_interfaces::geometry_msgs::{Point, Pose as RosPose, Quaternion};
    use plume_interfaces::std_msgs::Header;
    use plume_interfaces::vision_msgs::{BoundingBox2D, Detection2D, ObjectHypothesis, ObjectHypothesisWithPose, Point2D, Pose2D};

    use super::*;
    use crate::machine::State as S;

    const MS: i64 = 1_000_000;

    /// A full-mission supervisor, its clock and the vehicle's pose, stepped at 20 Hz.
    struct Flight {
        s: Supervisor,
        t: i64,
        pos: [f64; 3],
        yaw: f64,
        transitions: Vec<Transition>,
        outputs: Vec<Output>,
    }

    impl Flight {
        fn new(height_m: f64) -> Flight {
            let p = SupervisorParams { autostart: true, mission: "full".into(), ..SupervisorParams::default() };
            let mut s = Supervisor::new(p, 0);
            s.on_camera_info(&CameraInfo { width: 640, height: 480, ..Default::default() });
            Flight { s, t: 0, pos: [0.0, 40.0, height_m], yaw: 0.0, transitions: Vec::new(), outputs: Vec::new() }
        }

        fn vehicle(&mut self, mode: &str) {
            self.s.on_fcu_state(&FcuState { connected: true, mode: mode.into(), ..Default::default() });
            let pose = PoseStamped {
                header: Header::new(Time::from_nanos(self.t), "map"),
                pose: RosPose { position: Point { x: self.pos[0], y: self.pos[1], z: self.pos[2] }, orientation: Quaternion::from_yaw(self.yaw) },
            };
            self.s.on_pose(&pose, self.t).unwrap();
        }

        fn detect(&mut self, cx_px: f64, cy_px: f64) {
            let det = Detection2D {
                results: vec![ObjectHypothesisWithPose { hypothesis: ObjectHypothesis { class_id: "0".into(), score: 0.9 }, ..Default::default() }],
                bbox: BoundingBox2D { center: Pose2D { position: Point2D { x: cx_px, y: cy_px }, theta: 0.0 }, size_x: 200.0, size_y: 200.0 },
                ..Default::default()
            };
            self.s.on_detections(&Detection2DArray { header: Header::new(Time::from_nanos(self.t), "camera"), detections: vec![det] });
        }

        fn flow(&mut self, direction_enu_rad: f64) -> bool {
            self.s.on_flow(&SmokeFlow {
                header: Header::new(Time::from_nanos(self.t), "camera"),
                direction_enu_rad: direction_enu_rad as f32,
                ..Default::default()
            })
        }

        /// `ms` of flight at 20 Hz in GUIDED; `each(self)` runs before every step.
        fn fly(&mut self, ms: i64, mut each: impl FnMut(&mut Flight)) {
            for _ in 0..ms / 50 {
                self.t += 50 * MS;
                each(self);
                self.vehicle("GUIDED");
                let o = self.s.tick(self.t);
                if let Some(tr) = &o.transition {
                    self.transitions.push(tr.clone());
                }
                if let Some(sp) = o.setpoint {
                    // the vehicle follows its setpoint exactly
                    self.pos = [self.pos[0] + sp.linear.x * 0.05, self.pos[1] + sp.linear.y * 0.05, self.pos[2] + sp.linear.z * 0.05];
                    self.yaw = plume_frames::wrap_pi(self.yaw + sp.angular.z * 0.05);
                }
                self.outputs.push(o);
            }
        }

        fn edges(&self) -> Vec<(S, Event, S)> {
            self.transitions.iter().map(|t| (t.from, t.event, t.to)).collect()
        }

        fn has(&self, from: S, e: Event, to: S) -> bool {
            self.edges().contains(&(from, e, to))
        }
    }

    #[test]
    fn a_box_from_the_future_is_not_seen_and_one_after_the_clock_went_back_is() {
        // a box stamped at 30 s, then the clock back at 1 s (a restarted simulation): the old
        // box is not a box in view (it stayed one until the clock passed 30 s again), the new
        // run's is
        let mut f = Flight::new(40.0);
        f.t = 30_000 * MS;
        f.detect(320.0, 240.0);
        assert!(f.s.events(f.t).contains(&Event::BoxSeen));
        f.t = 1_000 * MS;
        assert!(!f.s.events(f.t).contains(&Event::BoxSeen));
        f.detect(320.0, 240.0);
        assert!(f.s.events(f.t).contains(&Event::BoxSeen));
    }

    /// Up to FLOW_SURVEY: above the tracking height, a box seen at once.
    fn surveying() -> Flight {
        let mut f = Flight::new(40.0);
        f.fly(200, |f| f.detect(320.0, 240.0));
        assert_eq!(f.s.state(), S::FlowSurvey, "{:?}", f.edges());
        f
    }

    /// Up to DESCEND: the flow blows toward +y (90°), upwind is −90°.
    fn descending() -> Flight {
        let mut f = surveying();
        f.fly(11_000, |f| {
            f.detect(320.0, 192.0);
            f.flow(std::f64::consts::FRAC_PI_2);
        });
        f.fly(20_000, |f| f.detect(320.0, 192.0));
        assert_eq!(f.s.state(), S::Descend, "{:?}", f.edges());
        f
    }

    #[test]
    fn the_handover_above_the_tracking_height_searches_and_below_it_tracks() {
        let mut f = Flight::new(40.0);
        f.fly(100, |_| {});
        assert_eq!(f.edges(), vec![(S::Idle, Event::Start, S::WaitForGuided), (S::WaitForGuided, Event::GuidedAbove, S::Search)]);
        let search = f.outputs.iter().find(|o| o.transition.as_ref().is_some_and(|t| t.to == S::Search)).unwrap();
        assert_eq!(search.mount.as_ref().map(|m| m.pitch), Some(-90.0), "gimbal down");
        assert_eq!(search.perception_mode, Some("detect"));
        let mut low = Flight::new(5.0);
        low.fly(100, |_| {});
        assert!(low.has(S::WaitForGuided, Event::Guided, S::Tracking), "{:?}", low.edges());
        // a tracking mission never searches, whatever its height
        let mut t = Flight::new(40.0);
        t.s.set_params(SupervisorParams { autostart: true, ..SupervisorParams::default() });
        t.s.start_requested = Some("autostart");
        t.fly(100, |_| {});
        assert!(t.has(S::WaitForGuided, Event::Guided, S::Tracking), "{:?}", t.edges());
    }

    #[test]
    fn the_search_flies_the_spiral_until_a_box_and_gives_up_after_its_time() {
        let mut f = Flight::new(40.0);
        f.fly(30_000, |_| {});
        assert_eq!(f.s.state(), S::Search);
        let moved = (f.pos[0] - 0.0).hypot(f.pos[1] - 40.0);
        assert!(moved > 5.0 && (f.pos[2] - 40.0).abs() < 1e-9, "spiralled out at constant height: {:?}", f.pos);
        let speed = f.outputs.last().and_then(|o| o.setpoint).map(|s| s.linear.x.hypot(s.linear.y)).unwrap();
        assert!((speed - 2.0).abs() < 1e-9, "{speed}");
        f.fly(1000, |f| f.detect(100.0, 100.0));
        assert!(f.has(S::Search, Event::BoxSeen, S::FlowSurvey), "{:?}", f.edges());
        let mut g = Flight::new(40.0);
        g.s.p.search.max_time_s = 5.0;
        g.fly(6000, |_| {});
        assert!(g.has(S::Search, Event::SearchTooLong, S::Done), "{:?}", g.edges());
    }

    #[test]
    fn a_stable_survey_turns_upwind_the_short_way_then_descends() {
        let mut f = surveying();
        assert!(f.s.state_msg(f.t).upwind_heading_rad.is_nan());
        f.fly(11_000, |f| {
            f.detect(320.0, 240.0);
            assert!(f.flow(std::f64::consts::FRAC_PI_2) || f.s.state() != S::FlowSurvey);
        });
        assert!(f.has(S::FlowSurvey, Event::FlowStable, S::AlignUpwind), "{:?}", f.edges());
        let up = f64::from(f.s.state_msg(f.t).upwind_heading_rad);
        assert!((up + std::f64::consts::FRAC_PI_2).abs() < 1e-6, "{up}");
        // from yaw 0 to −π/2: clockwise (negative rates), nothing flown but the turn
        let turning: Vec<Twist> = f.outputs.iter().rev().take(20).filter_map(|o| o.setpoint).collect();
        assert!(turning.iter().all(|s| s.angular.z < 0.0 && s.linear == Vector3::default()), "{turning:?}");
        f.fly(20_000, |f| f.detect(320.0, 240.0));
        assert!(f.has(S::AlignUpwind, Event::Aligned, S::Descend), "{:?}", f.edges());
        assert!((f.yaw + std::f64::consts::FRAC_PI_2).abs() <= 0.05, "{}", f.yaw);
    }

    #[test]
    fn a_survey_without_agreement_gives_up_and_descends_with_the_heading_kept() {
        let mut f = surveying();
        let mut k = 0;
        f.fly(31_000, |f| {
            f.detect(320.0, 240.0);
            k += 1;
            f.flow(if k % 2 == 0 { 0.0 } else { std::f64::consts::PI });
        });
        assert!(f.has(S::FlowSurvey, Event::SurveyTooLong, S::Descend), "{:?}", f.edges());
        assert!(!f.edges().iter().any(|e| e.2 == S::AlignUpwind));
        assert!(f.s.state_msg(f.t).upwind_heading_rad.is_nan());
    }

    #[test]
    fn the_descent_follows_the_box_then_tracks_with_the_gimbal_forward_and_segmentation() {
        let mut f = descending();
        // the box ahead and to the right: forward and rightward (facing −90°: south; right is west)
        f.fly(100, |f| f.detect(360.0, 96.0));
        let sp = f.outputs.last().and_then(|o| o.setpoint).unwrap();
        assert!(sp.linear.z == -3.0 && sp.linear.y < 0.0 && sp.linear.x < 0.0, "{sp:?}");
        // further right, past the middle of the box: steering on at the same height
        let z = f.pos[2];
        f.fly(100, |f| f.detect(448.0, 96.0));
        let sp = f.outputs.last().and_then(|o| o.setpoint).unwrap();
        assert!(sp.linear.z == 0.0 && sp.linear.x < 0.0 && f.pos[2] == z, "{sp:?}");
        f.fly(20_000, |f| f.detect(320.0, 192.0));
        assert!(f.has(S::Descend, Event::AtTrackingHeight, S::Tracking), "{:?}", f.edges());
        let o = f.outputs.iter().find(|o| o.transition.as_ref().is_some_and(|t| t.to == S::Tracking)).unwrap();
        assert_eq!(o.mount.as_ref().map(|m| m.pitch), Some(0.0));
        assert_eq!(o.perception_mode, Some("segment"));
        assert!(f.pos[2] <= 6.5 && f.pos[2] > 6.0, "{:?}", f.pos);
    }

    #[test]
    fn a_segment_from_before_the_descent_does_not_end_the_tracking() {
        let mut f = Flight::new(40.0);
        // perception still segmenting the top-down view before it takes the detect mode
        f.s.on_segment(&SmokeSegment { header: Header::new(Time::from_nanos(f.t), "camera"), valid: false, ..Default::default() });
        f.fly(200, |f| f.detect(320.0, 240.0));
        f.fly(11_000, |f| {
            f.detect(320.0, 192.0);
            f.flow(std::f64::consts::FRAC_PI_2);
        });
        while f.s.state() != S::Tracking && f.t < 60 * 1000 * MS {
            f.fly(50, |f| f.detect(320.0, 192.0));
        }
        // the controller commanding, no segment yet: still tracking
        let command =
            |f: &mut Flight| f.s.on_command(&TwistStamped { header: Header::new(Time::from_nanos(f.t), "base_link"), ..Default::default() }, f.t).unwrap();
        f.fly(100, command);
        // one stamped before the handover, arriving late, is of the old view too
        f.s.on_segment(&SmokeSegment { header: Header::new(Time::from_nanos(f.t - 200 * MS), "camera"), valid: false, ..Default::default() });
        f.fly(100, command);
        assert_eq!(f.s.state(), S::Tracking, "{:?}", f.edges());
        // the first segment after the handover counts as usual, its smoke-lost clock from its stamp
        f.s.on_segment(&SmokeSegment { header: Header::new(Time::from_nanos(f.t), "camera"), valid: false, ..Default::default() });
        f.fly(500, command);
        assert!(f.has(S::Tracking, Event::SmokeLost, S::SmokeLost), "{:?}", f.edges());
        assert_eq!(f.s.state(), S::SmokeLost, "not ended by the old segment's clock: {:?}", f.edges());
    }

    #[test]
    fn a_box_lost_in_the_descent_climbs_until_seen_and_retries_are_limited() {
        let mut f = descending();
        f.fly(3000, |_| {});
        assert!(f.has(S::Descend, Event::BoxLost, S::Reacquire), "{:?}", f.edges());
        let climbing = f.outputs.last().and_then(|o| o.setpoint).unwrap();
        // the box was under the vehicle: straight up, and upwind (facing −90° within the alignment's 0.05 rad: south)
        assert!(climbing.linear.z == 1.5 && climbing.linear.x.abs() < 0.06 && (climbing.linear.y + 1.0).abs() < 0.01, "{climbing:?}");
        f.fly(200, |f| f.detect(320.0, 192.0));
        assert!(f.has(S::Reacquire, Event::BoxSeen, S::Descend), "{:?}", f.edges());
        assert_eq!(f.s.retries, 1);
        // climbing max_climb_m (25 m) without the box: HOLD, and perception is left detecting (no AllClear)
        f.fly(16_000, |_| {});
        assert_eq!(f.s.state(), S::Reacquire, "{:?}", f.edges());
        f.fly(2_500, |_| {});
        assert!(f.has(S::Reacquire, Event::ReacquireFailed, S::Hold), "{:?}", f.edges());
        assert_eq!(f.s.perception_mode().0, Some("detect"));
        let mut g = descending();
        g.s.retries = g.s.p.reacquire.max_retries;
        g.fly(2000, |_| {});
        assert!(g.has(S::Reacquire, Event::ReacquireFailed, S::Hold), "{:?}", g.edges());
        assert!(g.s.reason().contains("returns to the descent"), "{}", g.s.reason());
    }

    #[test]
    fn below_the_guided_height_a_box_lost_off_to_the_side_is_reacquired_unless_the_descent_goes_straight_down() {
        for steer_when_low in [true, false] {
            let mut f = descending();
            f.s.p.descend.steer_when_low = steer_when_low;
            while f.pos[2] > 10.0 {
                f.fly(50, |f| f.detect(320.0, 192.0));
            }
            // the plume leaving the view on the right
            f.fly(50, |f| f.detect(630.0, 240.0));
            f.fly(3000, |_| {});
            let reacquired = f.has(S::Descend, Event::BoxLost, S::Reacquire);
            assert_eq!(reacquired, steer_when_low, "{:?}", f.edges());
            if reacquired {
                assert_eq!(f.s.state(), S::Reacquire);
                let sp = f.outputs.last().and_then(|o| o.setpoint).unwrap();
                // toward the right (facing south: west) at 2.5 m/s and upwind at 1, within the 2.5 m/s limit
                assert!(sp.linear.z == 1.5 && sp.linear.x < -2.0 && sp.linear.y < -0.5 && (sp.linear.x.hypot(sp.linear.y) - 2.5).abs() < 1e-9, "{sp:?}");
            }
            if !steer_when_low {
                assert!(f.has(S::Descend, Event::AtTrackingHeight, S::Tracking), "straight down to the tracking height: {:?}", f.edges());
            }
        }
    }

    #[test]
    fn below_the_guided_height_a_box_lost_under_the_vehicle_is_the_plume_filling_the_view() {
        let mut f = descending();
        // lost at 12 m: box_lost_s (1 s) later the vehicle is still 2.5 m above the tracking height
        while f.pos[2] > 12.0 {
            f.fly(50, |f| f.detect(320.0, 192.0));
        }
        f.fly(3000, |_| {});
        assert!(!f.edges().iter().any(|e| e.1 == Event::BoxLost), "{:?}", f.edges());
        assert!(f.has(S::Descend, Event::AtTrackingHeight, S::Tracking), "straight down to the tracking height: {:?}", f.edges());
    }

    #[test]
    fn the_descent_states_share_the_flying_alerts() {
        for (i, state) in [S::Search, S::FlowSurvey, S::AlignUpwind, S::Descend, S::Reacquire].into_iter().enumerate() {
            for (e, to) in [
                (Event::Abort, S::Done),
                (Event::NotGuided, S::WaitForGuided),
                (Event::LinkLost, S::WaitForGuided),
                (Event::BelowMinHeight, S::Failsafe),
                (Event::OutsideGeofence, S::Failsafe),
            ] {
                assert_eq!(crate::machine::next(state, e), Some(to), "{i}: {state:?} on {e:?}");
            }
        }
        // the link lost in the survey: back to WAIT_FOR_GUIDED, and the descent starts over from SEARCH
        let mut f = surveying();
        f.s.on_fcu_state(&FcuState { connected: false, mode: "GUIDED".into(), ..Default::default() });
        f.t += 50 * MS;
        let o = f.s.tick(f.t);
        assert_eq!(o.transition.map(|t| (t.event, t.to)), Some((Event::LinkLost, S::WaitForGuided)));
        f.fly(100, |f| f.detect(320.0, 240.0));
        assert!(f.has(S::WaitForGuided, Event::GuidedAbove, S::Search), "{:?}", f.edges());
    }

    #[test]
    fn the_mode_request_is_resent_until_perception_answers_yes() {
        let mut f = Flight::new(40.0);
        f.fly(2000, |_| {});
        let sent: Vec<usize> = f.outputs.iter().enumerate().filter(|(_, o)| o.perception_mode.is_some()).map(|(i, _)| i).collect();
        // from the step into SEARCH, every 0.5 s (10 steps)
        assert!(sent.len() >= 3 && sent.windows(2).all(|w| w[1] - w[0] == 10), "{sent:?}");
        f.s.on_mode_reply("detect", false, "no model");
        assert!(f.s.mode_problem().unwrap().contains("no model"));
        f.s.on_mode_reply("segment", true, "");
        assert_eq!(f.s.perception_mode(), (Some("detect"), false), "an answer for another mode is not this one's");
        f.s.on_mode_reply("detect", true, "");
        let before = f.outputs.len();
        f.fly(2000, |_| {});
        assert!(f.outputs[before..].iter().all(|o| o.perception_mode.is_none()), "answered: no more requests");
        assert_eq!(f.s.mode_problem(), None);
    }
}
