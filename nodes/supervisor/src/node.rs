//! The node's behaviour over time, with no DDS in it: what `mission_supervisor` publishes in
//! answer to each input and each tick of its timer. The runtime calls these handlers; tests call
//! them with scripted event streams.
//!
//! A controller command is forwarded as soon as it arrives (the step runs then, so the state
//! machine sees the command it forwards). The timer at `rate_hz` steps the state machine and
//! sends a setpoint only when none went out for a period: holds, climbs and zero setpoints keep
//! streaming while no command comes.
use plume_interfaces::diagnostic_msgs::DiagnosticStatus;
use plume_interfaces::geometry_msgs::{PoseStamped, Twist, TwistStamped};
use plume_interfaces::mavros_msgs::{MountControl, State as FcuState};
use plume_interfaces::plume_msgs::{ControllerAction, MissionState, SmokeFlow, SmokeSegment};
use plume_interfaces::sensor_msgs::CameraInfo;
use plume_interfaces::std_srvs::TriggerResponse;
use plume_interfaces::vision_msgs::Detection2DArray;
use plume_runtime::diagnostics::{kv, RateMonitor};

use crate::machine::State;
use crate::params::SupervisorParams;
use crate::supervisor::{Supervisor, Transition};

/// A repeat is due when the last setpoint is older than this fraction of a period.
const REPEAT_AFTER: f64 = 0.9;
/// Window of the setpoint rate shown in `/diagnostics`, s.
const RATE_WINDOW_S: f64 = 5.0;

/// What to publish after one event.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Publish {
    pub transition: Option<Transition>,
    /// `/mavros/mount_control/command`.
    pub mount: Option<MountControl>,
    /// `/mavros/setpoint_velocity/cmd_vel` (ENU).
    pub setpoint: Option<Twist>,
    /// `supervisor/state`: on a transition and every `state_period_s`.
    pub state: Option<MissionState>,
    /// Perception's `mode` to set (`set_parameters`), sent again until answered.
    pub perception_mode: Option<&'static str>,
}

/// The supervisor node's state between events.
pub struct SupervisorNode {
    sup: Supervisor,
    period_ns: i64,
    state_period_ns: i64,
    last_setpoint_ns: Option<i64>,
    next_state_ns: i64,
    rate: RateMonitor,
    setpoints: u64,
    transitions: u64,
    bad_inputs: u64,
    last_error: String,
}

impl SupervisorNode {
    /// `name` is the node's name (for its `/diagnostics` status names).
    pub fn new(p: SupervisorParams, now_ns: i64, name: &str) -> SupervisorNode {
        SupervisorNode {
            period_ns: (1e9 / p.rate_hz) as i64,
            state_period_ns: (p.state_period_s * 1e9) as i64,
            last_setpoint_ns: None,
            next_state_ns: now_ns,
            rate: RateMonitor::new(format!("{name}: setpoints"), 0.0, f64::INFINITY, RATE_WINDOW_S),
            setpoints: 0,
            transitions: 0,
            bad_inputs: 0,
            last_error: String::new(),
            sup: Supervisor::new(p, now_ns),
        }
    }

    pub fn supervisor(&self) -> &Supervisor {
        &self.sup
    }

    /// New parameters at run time: the state machine's (from the next event), the repeat period
    /// (`rate_hz`; the caller moves its timer) and the `supervisor/state` period.
    pub fn set_params(&mut self, p: SupervisorParams) {
        self.period_ns = (1e9 / p.rate_hz) as i64;
        self.state_period_ns = (p.state_period_s * 1e9) as i64;
        self.sup.set_params(p);
    }

    fn refuse(&mut self, e: String) -> String {
        self.bad_inputs += 1;
        self.last_error.clone_from(&e);
        e
    }

    /// One step at `now_ns`; the setpoint only if `send_setpoint` says so for the state the step
    /// left the supervisor in.
    fn step(&mut self, now_ns: i64, send_setpoint: impl FnOnce(State) -> bool) -> Publish {
        let out = self.sup.tick(now_ns);
        let send_setpoint = send_setpoint(self.sup.state());
        let mut p = Publish { transition: out.transition, mount: out.mount, perception_mode: out.perception_mode, ..Publish::default() };
        if p.transition.is_some() {
            self.transitions += 1;
            self.next_state_ns = now_ns;
        }
        if send_setpoint {
            if let Some(sp) = out.setpoint {
                self.setpoints += 1;
                self.rate.tick(now_ns);
                self.last_setpoint_ns = Some(now_ns);
                p.setpoint = Some(sp);
            }
        }
        // (a next state more than a period ahead: the clock went back, a restarted simulation)
        if now_ns >= self.next_state_ns || self.next_state_ns - now_ns > self.state_period_ns {
            self.next_state_ns = now_ns + self.state_period_ns;
            p.state = Some(self.sup.state_msg(now_ns));
        }
        p
    }

    /// `/mavros/state` (the newest one).
    pub fn on_fcu_state(&mut self, s: &FcuState) {
        self.sup.on_fcu_state(s);
    }

    pub fn on_pose(&mut self, m: &PoseStamped, now_ns: i64) -> Result<(), String> {
        self.sup.on_pose(m, now_ns).map_err(|e| self.refuse(e))
    }

    pub fn on_segment(&mut self, s: &SmokeSegment) {
        self.sup.on_segment(s);
    }

    pub fn on_detections(&mut self, d: &Detection2DArray) {
        self.sup.on_detections(d);
    }

    pub fn on_camera_info(&mut self, c: &CameraInfo) {
        self.sup.on_camera_info(c);
    }

    pub fn on_flow(&mut self, f: &SmokeFlow) {
        self.sup.on_flow(f);
    }

    /// Perception's answer to `set_parameters` for `mode`: `Err` names why it was not set.
    pub fn on_mode_reply(&mut self, mode: &str, r: Result<(), String>) {
        match r {
            Ok(()) => self.sup.on_mode_reply(mode, true, ""),
            Err(e) => {
                self.sup.on_mode_reply(mode, false, &e);
                self.refuse(format!("perception refused mode {mode}: {e}"));
            }
        }
    }

    /// `controller/cmd_vel`: forwarded now, if the supervisor may command (WAIT_FOR_GUIDED's
    /// hold stream is the timer's).
    pub fn on_command(&mut self, c: &TwistStamped, now_ns: i64) -> Result<Publish, String> {
        self.sup.on_command(c, now_ns).map_err(|e| self.refuse(e))?;
        Ok(self.step(now_ns, State::commands))
    }

    /// `controller/action`: the active controller and why; a change is published with the next
    /// step's `supervisor/state`.
    pub fn on_controller(&mut self, a: &ControllerAction) {
        if self.sup.on_controller(a) {
            self.next_state_ns = i64::MIN;
        }
    }

    pub fn start(&mut self) -> TriggerResponse {
        self.sup.start()
    }

    pub fn abort(&mut self) -> TriggerResponse {
        self.sup.abort()
    }

    /// The timer at `rate_hz`: a step, with a setpoint if none went out for a period (or the
    /// last went out at a time ahead: the clock went back).
    pub fn on_timer(&mut self, now_ns: i64) -> Publish {
        let quiet = self.last_setpoint_ns.is_none_or(|t| now_ns < t || (now_ns - t) as f64 >= REPEAT_AFTER * self.period_ns as f64);
        self.step(now_ns, |_| quiet)
    }

    /// The node's `/diagnostics` statuses at `now_ns`.
    pub fn diagnostics(&mut self, now_ns: i64, name: &str, hardware_id: &str) -> Vec<DiagnosticStatus> {
        let (state, reason) = (self.sup.state().name(), self.sup.reason().to_owned());
        let mission = DiagnosticStatus {
            level: if self.bad_inputs > 0 { DiagnosticStatus::WARN } else { DiagnosticStatus::OK },
            name: format!("{name}: mission"),
            message: format!("{state}: {reason}"),
            hardware_id: hardware_id.to_owned(),
            values: vec![
                kv("state", state),
                kv("reason", reason),
                kv("transitions", self.transitions.to_string()),
                kv("setpoints sent", self.setpoints.to_string()),
                kv("bad inputs", self.bad_inputs.to_string()),
                kv("last error", self.last_error.clone()),
                kv(
                    "perception mode",
                    match self.sup.perception_mode() {
                        (None, _) => "not set by the supervisor (mission: tracking)".to_owned(),
                        (Some(m), true) => format!("{m} (accepted)"),
                        (Some(_), false) => self.sup.mode_problem().unwrap_or_default(),
                    },
                ),
            ],
        };
        vec![mission, self.rate.status(now_ns, hardware_id)]
    }
}

#[cfg(test)]
mod tests {
    use plume_interfaces::builtin_interfaces::Time;
    use plume_interfaces::geometry_msgs::{Point, Pose, Quaternion, Vector3};
    use plume_interfaces::std_msgs::Header;

    use super::*;

    const MS: i64 = 1_000_000;

    enum Ev {
        Fcu(&'static str),
        Pose,
        Segment(bool),
        Command(f64),
        Start,
        Tick,
    }

    fn params() -> SupervisorParams {
        SupervisorParams { autostart: false, ..SupervisorParams::default() }
    }

    fn pose(t: i64) -> PoseStamped {
        PoseStamped {
            header: Header::new(Time::from_nanos(t), "map"),
            pose: Pose { position: Point { x: 0.0, y: 0.0, z: 5.0 }, orientation: Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 } },
        }
    }

    /// Feeds `events` (time, event) and returns every publication with its time.
    fn run(n: &mut SupervisorNode, events: Vec<(i64, Ev)>) -> Vec<(i64, Publish)> {
        let mut out = Vec::new();
        for (t, e) in events {
            let p = match e {
                Ev::Fcu(mode) => {
                    n.on_fcu_state(&FcuState { connected: true, mode: mode.into(), ..Default::default() });
                    None
                }
                Ev::Pose => {
                    n.on_pose(&pose(t), t).unwrap();
                    None
                }
                Ev::Segment(valid) => {
                    let s = SmokeSegment { header: Header::new(Time::from_nanos(t), "camera"), valid, ..Default::default() };
                    n.on_segment(&s);
                    None
                }
                Ev::Command(left) => {
                    let twist = Twist { linear: Vector3 { x: 1.0, y: left, z: 0.0 }, angular: Vector3::default() };
                    Some(n.on_command(&TwistStamped { header: Header::new(Time::from_nanos(t), "base_link"), twist }, t).unwrap())
                }
                Ev::Start => {
                    assert!(n.start().success);
                    None
                }
                Ev::Tick => Some(n.on_timer(t)),
            };
            out.extend(p.map(|p| (t, p)));
        }
        out
    }

    /// A vehicle in `mode` with pose at 50 Hz, segments at 30 Hz, commands 1 ms after each
    /// segment (when `commands`), and the 20 Hz timer, from `t0` for `ms` ms.
    fn flight(t0: i64, ms: i64, mode: &'static str, commands: bool) -> Vec<(i64, Ev)> {
        let mut ev = vec![(t0, Ev::Fcu(mode))];
        for k in 0..ms {
            let t = t0 + k * MS;
            if k % 20 == 0 {
                ev.push((t, Ev::Pose));
            }
            if (k * 3) % 100 < 3 {
                ev.push((t, Ev::Segment(true)));
            }
            if commands && (k * 3) % 100 >= 3 && (k * 3) % 100 < 6 {
                ev.push((t, Ev::Command(0.5)));
            }
            if k % 50 == 0 {
                ev.push((t, Ev::Tick));
            }
        }
        ev
    }

    fn setpoint_times(out: &[(i64, Publish)]) -> Vec<i64> {
        out.iter().filter(|(_, p)| p.setpoint.is_some()).map(|(t, _)| *t).collect()
    }

    #[test]
    fn commands_are_forwarded_when_they_arrive_and_the_timer_does_not_double_them() {
        let mut n = SupervisorNode::new(params(), 0, "s");
        let mut ev = vec![(0, Ev::Start)];
        ev.extend(flight(0, 2000, "GUIDED", true));
        let out = run(&mut n, ev);
        assert_eq!(n.supervisor().state(), State::Tracking);
        let commands: Vec<i64> = flight(0, 2000, "GUIDED", true).into_iter().filter(|(_, e)| matches!(e, Ev::Command(_))).map(|(t, _)| t).collect();
        let tracking_from = out.iter().find(|(_, p)| p.transition.as_ref().is_some_and(|t| t.to == State::Tracking)).unwrap().0;
        let sent = setpoint_times(&out);
        // Once tracking, every command goes out at its own time, and nothing else does.
        let after: Vec<i64> = sent.iter().copied().filter(|&t| t > tracking_from + 100 * MS).collect();
        let want: Vec<i64> = commands.iter().copied().filter(|&t| t > tracking_from + 100 * MS).collect();
        assert!(want.len() >= 50, "{} commands while tracking", want.len());
        assert_eq!(after, want);
        // ENU: yaw 0 (facing east), body left 0.5 → north 0.5.
        let last = out.iter().rev().find_map(|(_, p)| p.setpoint).unwrap();
        assert!((last.linear.x - 1.0).abs() < 1e-9 && (last.linear.y - 0.5).abs() < 1e-9, "{last:?}");
    }

    #[test]
    fn without_commands_the_timer_streams_the_hold_at_its_rate() {
        let mut n = SupervisorNode::new(params(), 0, "s");
        let mut ev = vec![(0, Ev::Start)];
        ev.extend(flight(0, 3000, "GUIDED", false));
        let out = run(&mut n, ev);
        let sent = setpoint_times(&out);
        // Every setpoint came from a timer tick (multiples of 50 ms), 20 per second.
        assert!(sent.iter().all(|t| t % (50 * MS) == 0), "{sent:?}");
        let last_second = sent.iter().filter(|&&t| t >= 2000 * MS).count();
        assert_eq!(last_second, 20);
        let last = out.iter().rev().find_map(|(_, p)| p.setpoint).unwrap();
        assert_eq!(last.linear, Vector3::default(), "no command: zero velocity");
    }

    #[test]
    fn not_guided_only_the_hold_stream_goes_out_and_state_on_change_and_each_period() {
        let mut n = SupervisorNode::new(params(), 0, "s");
        let mut ev = vec![(0, Ev::Start)];
        ev.extend(flight(0, 2500, "LOITER", true));
        let out = run(&mut n, ev);
        let last_second = setpoint_times(&out).iter().filter(|&&t| t >= 1500 * MS).count();
        assert!((19..=21).contains(&last_second), "{last_second} hold setpoints in a second");
        assert!(out.iter().filter_map(|(_, p)| p.setpoint).all(|sp| sp == Twist::default()), "zero velocity only");
        let states: Vec<i64> = out.iter().filter(|(_, p)| p.state.is_some()).map(|(t, _)| *t / MS).collect();
        // The first tick's transition (IDLE → WAIT_FOR_GUIDED) publishes at once, then 1 Hz.
        assert_eq!(states, vec![0, 1000, 2000], "{states:?}");
    }

    #[test]
    fn after_a_clock_that_goes_back_the_hold_and_the_state_stream_on() {
        // 30 s into a run the simulation restarts at 0 (use_sim_time): the setpoints and the
        // state go on at their rates, not silent until the clock passes 31 s again
        let mut n = SupervisorNode::new(params(), 0, "s");
        let mut ev = vec![(30_000 * MS, Ev::Start)];
        ev.extend(flight(30_000 * MS, 1000, "LOITER", false));
        run(&mut n, ev);
        let out = run(&mut n, flight(0, 1000, "LOITER", false));
        let sent = setpoint_times(&out).len();
        assert!((19..=21).contains(&sent), "{sent} hold setpoints in the first second after the restart");
        let states: Vec<i64> = out.iter().filter(|(_, p)| p.state.is_some()).map(|(t, _)| *t / MS).collect();
        assert_eq!(states, vec![0], "{states:?}");
    }

    #[test]
    fn a_speed_limit_and_the_rate_set_in_flight_apply_to_the_next_setpoint() {
        let mut n = SupervisorNode::new(params(), 0, "s");
        let mut ev = vec![(0, Ev::Start)];
        ev.extend(flight(0, 1000, "GUIDED", true));
        run(&mut n, ev);
        assert_eq!(n.supervisor().state(), State::Tracking);
        let mut p = params();
        p.max_horizontal_mps = 0.5;
        p.rate_hz = 10.0;
        n.set_params(p);
        // A command of (1, 0.5) m/s: its horizontal norm is cut to 0.5 m/s.
        let out = run(&mut n, flight(1000 * MS, 1000, "GUIDED", true));
        let last = out.iter().rev().find_map(|(_, p)| p.setpoint).unwrap();
        assert!((last.linear.x.hypot(last.linear.y) - 0.5).abs() < 1e-9, "{last:?}");
        // Commands stop: the timer repeats when the last setpoint is 0.9 of the new 100 ms period old.
        let quiet = run(&mut n, flight(2000 * MS, 1000, "GUIDED", false));
        let sent = setpoint_times(&quiet);
        assert!((9..=11).contains(&sent.len()), "{} repeats in 1 s at 10 Hz", sent.len());
    }
}
