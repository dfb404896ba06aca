//! The supervisor's logic driven directly on a mock clock: a whole run, pilot takeover, holds,
//! failsafes and the end conditions, with the setpoints it would send.
use std::f64::consts::FRAC_PI_2;

use mission_supervisor::machine::{Event, State};
use mission_supervisor::params::SupervisorParams;
use mission_supervisor::supervisor::{Output, Supervisor};
use plume_interfaces::builtin_interfaces::Time;
use plume_interfaces::geometry_msgs::{Point, Pose, PoseStamped, Quaternion, Twist, TwistStamped, Vector3};
use plume_interfaces::mavros_msgs::{MountControl, State as FcuState};
use plume_interfaces::plume_msgs::{ControllerAction, MissionState, SmokeSegment};
use plume_interfaces::std_msgs::Header;

const MS: i64 = 1_000_000;

/// The world the supervisor sees: pose every 10 ms, /mavros/state every second (as MAVROS, per
/// heartbeat), segments at 30 Hz, controller commands at 20 Hz; the supervisor steps every 50 ms.
struct World {
    sup: Supervisor,
    t: i64,
    connected: bool,
    mode: &'static str,
    pose_on: bool,
    position: Point,
    yaw: f64,
    perception_on: bool,
    smoke: bool,
    command: Vector3,
}

impl World {
    fn new(p: SupervisorParams) -> World {
        World {
            sup: Supervisor::new(p, 0),
            t: 0,
            connected: true,
            mode: "GUIDED",
            pose_on: true,
            position: Point { x: 0.0, y: -40.0, z: 5.0 },
            yaw: -FRAC_PI_2,
            perception_on: true,
            smoke: true,
            command: Vector3 { x: 1.0, y: 0.3, z: -0.2 },
        }
    }

    /// Runs for `ms` milliseconds; returns every step's output with its time.
    fn run(&mut self, ms: i64) -> Vec<(i64, Output)> {
        let mut out = Vec::new();
        let end = self.t + ms * MS;
        while self.t < end {
            self.t += 10 * MS;
            let t = self.t;
            if t % (1000 * MS) == 10 * MS {
                self.sup.on_fcu_state(&FcuState { connected: self.connected, mode: self.mode.into(), ..Default::default() });
            }
            if self.pose_on {
                let pose = PoseStamped {
                    header: Header::new(Time::from_nanos(t), "map"),
                    pose: Pose { position: self.position, orientation: Quaternion::from_yaw(self.yaw) },
                };
                self.sup.on_pose(&pose, t).unwrap();
            }
            if self.perception_on && t % (30 * MS) == 0 {
                let s = SmokeSegment { header: Header::new(Time::from_nanos(t - 40 * MS), "camera"), valid: self.smoke, ..Default::default() };
                self.sup.on_segment(&s);
            }
            if self.perception_on && t % (50 * MS) == 0 {
                let c =
                    TwistStamped { header: Header::new(Time::from_nanos(t), "base_link"), twist: Twist { linear: self.command, angular: Vector3::default() } };
                self.sup.on_command(&c, t).unwrap();
                self.sup.on_controller(&ControllerAction { controller: "pid".into(), mode: "pid".into(), ..Default::default() });
            }
            if t % (50 * MS) == 0 {
                out.push((t, self.sup.tick(t)));
            }
        }
        out
    }

    /// Runs until the state is `s` (at most `ms`); returns the time it got there.
    fn until(&mut self, s: State, ms: i64) -> i64 {
        let end = self.t + ms * MS;
        while self.t < end {
            self.run(50);
            if self.sup.state() == s {
                return self.t;
            }
        }
        panic!("not {s:?} within {ms} ms: {:?} ({})", self.sup.state(), self.sup.reason());
    }
}

fn tracking(p: SupervisorParams) -> World {
    let mut w = World::new(p);
    w.sup.start();
    w.until(State::Tracking, 200);
    w
}

fn close(a: Vector3, b: Vector3) -> bool {
    (a.x - b.x).abs() < 1e-9 && (a.y - b.y).abs() < 1e-9 && (a.z - b.z).abs() < 1e-9
}

#[test]
fn idle_never_commands_and_start_waits_for_guided() {
    let mut w = World::new(SupervisorParams::default());
    w.mode = "LOITER";
    assert!(w.run(2000).iter().all(|(_, o)| o.setpoint.is_none() && o.transition.is_none()));
    assert_eq!(w.sup.state(), State::Idle);
    let r = w.sup.start();
    assert!(r.success, "{r:?}");
    let out = w.run(1000);
    assert_eq!(w.sup.state(), State::WaitForGuided);
    assert!(out.iter().all(|(_, o)| o.setpoint == Some(Twist::default())), "in LOITER only the hold stream, every step");
    let t = out.iter().find_map(|(_, o)| o.transition.clone()).unwrap();
    assert_eq!((t.from, t.to, t.event), (State::Idle, State::WaitForGuided, Event::Start));
    assert!(t.reason.contains("zero-velocity setpoints stream"), "{}", t.reason);
    assert!(!w.sup.start().success, "already started");
}

#[test]
fn waiting_for_the_handover_streams_holds_only_with_the_link_up_and_when_asked() {
    let mut w = World::new(SupervisorParams::default());
    w.mode = "POSCTL";
    w.sup.start();
    w.until(State::WaitForGuided, 200);
    let out = w.run(1000);
    assert_eq!(out.iter().filter(|(_, o)| o.setpoint == Some(Twist::default())).count(), out.len(), "20 Hz of zero velocity");
    w.pose_on = false;
    w.run(1500);
    assert!(w.run(1000).iter().all(|(_, o)| o.setpoint.is_none()), "nothing without a fresh pose");
    let mut quiet = World::new(SupervisorParams { hold_stream_while_waiting: false, ..SupervisorParams::default() });
    quiet.mode = "POSCTL";
    quiet.sup.start();
    quiet.until(State::WaitForGuided, 200);
    assert!(quiet.run(1000).iter().all(|(_, o)| o.setpoint.is_none()), "hold_stream_while_waiting off: nothing");
    // the handover: the first step in OFFBOARD tracks, with the controller's command
    w.pose_on = true;
    w.run(500);
    w.mode = "OFFBOARD";
    w.until(State::Tracking, 1500);
    let sp = w.run(100).last().unwrap().1.setpoint.unwrap();
    assert!(sp.linear.x.hypot(sp.linear.y) > 0.5, "{sp:?}");
}

#[test]
fn in_guided_it_tracks_with_the_command_rotated_to_enu_and_the_gimbal_forward() {
    let mut w = World::new(SupervisorParams::default());
    w.mode = "LOITER";
    w.sup.start();
    w.run(500);
    w.mode = "GUIDED";
    let out = w.run(1500);
    let (_, entered) = out.iter().find(|(_, o)| o.transition.is_some()).unwrap();
    let t = entered.transition.as_ref().unwrap();
    assert_eq!((t.from, t.to, t.event), (State::WaitForGuided, State::Tracking, Event::Guided));
    assert!(t.reason.contains("GUIDED"), "{}", t.reason);
    assert_eq!(entered.mount, Some(MountControl { mode: MountControl::MAV_MOUNT_MODE_MAVLINK_TARGETING, pitch: 0.0, ..Default::default() }));
    assert_eq!(out.iter().filter(|(_, o)| o.mount.is_some()).count(), 1, "the gimbal is set once");
    // Facing south (yaw −90°): forward 1 → south (−y), left 0.3 → east (+x); up −0.2.
    let sp = out.last().unwrap().1.setpoint.unwrap();
    assert!(close(sp.linear, Vector3 { x: 0.3, y: -1.0, z: -0.2 }), "{sp:?}");
    assert_eq!(sp.angular, Vector3::default());
    // 20 Hz: one setpoint per step once tracking.
    let since: Vec<_> = out.iter().skip_while(|(_, o)| o.transition.is_none()).collect();
    assert!(since.len() > 10 && since.iter().all(|(_, o)| o.setpoint.is_some()), "{} steps", since.len());
    let m = w.sup.state_msg(w.t);
    assert_eq!((m.phase, m.phase_name.as_str(), m.controller.as_str(), m.smoke_visible), (MissionState::PHASE_TRACKING, "TRACKING", "pid", true));
    assert!((m.altitude_m - 5.0).abs() < 1e-6);
}

#[test]
fn pilot_takeover_stops_the_commands_at_once_and_guided_resumes() {
    let mut w = tracking(SupervisorParams::default());
    w.mode = "LOITER";
    let out = w.run(1000);
    let first = out.iter().position(|(_, o)| o.transition.is_some()).unwrap();
    let t = out[first].1.transition.as_ref().unwrap();
    assert_eq!((t.to, t.event), (State::WaitForGuided, Event::NotGuided));
    assert!(t.reason.contains("LOITER") && t.reason.contains("pilot"), "{}", t.reason);
    assert!(out[first..].iter().all(|(_, o)| o.setpoint == Some(Twist::default())), "from the takeover step on, only the hold stream");
    w.mode = "GUIDED";
    w.until(State::Tracking, 1500);
}

#[test]
fn stale_perception_holds_at_zero_and_resumes() {
    let mut w = tracking(SupervisorParams::default());
    w.run(500);
    w.perception_on = false;
    let off = w.t;
    let held = w.until(State::Hold, 2000);
    // The last segment is stamped 40 ms before it arrives; the hold follows the 0.5 s limit at
    // the next 50 ms step.
    assert!(held - off <= 600 * MS, "held {} ms after perception stopped", (held - off) / MS);
    assert!(w.sup.reason().contains("perception stale"), "{}", w.sup.reason());
    let out = w.run(1000);
    assert!(out.iter().all(|(_, o)| o.setpoint == Some(Twist::default())), "zero velocity while holding");
    w.perception_on = true;
    w.until(State::Tracking, 500);
    assert!(w.sup.reason().contains("back"), "{}", w.sup.reason());
}

#[test]
fn link_lost_holds_without_commanding_then_fails_safe() {
    let mut w = tracking(SupervisorParams { hold_timeout_s: 3.0, ..Default::default() });
    w.pose_on = false;
    let cut = w.t;
    let held = w.until(State::Hold, 3000);
    assert!(held - cut <= 1100 * MS, "{} ms", (held - cut) / MS);
    assert!(w.sup.reason().contains("link lost"), "{}", w.sup.reason());
    let out = w.run(1000);
    assert!(out.iter().all(|(_, o)| o.setpoint.is_none()), "nothing is sent into a dead link");
    let failsafe = w.until(State::Failsafe, 4000);
    assert!(failsafe - held >= 3000 * MS);
    // The link comes back: FAILSAFE holds the vehicle at zero velocity, the run is over.
    w.pose_on = true;
    let out = w.run(500);
    assert_eq!(w.sup.state(), State::Failsafe);
    assert_eq!(out.last().unwrap().1.setpoint, Some(Twist::default()));
    assert!(w.sup.abort().success);
    w.run(100);
    assert_eq!(w.sup.state(), State::Idle);
}

#[test]
fn disconnected_fcu_is_a_lost_link() {
    let mut w = tracking(SupervisorParams::default());
    w.connected = false;
    w.until(State::Hold, 1500);
    assert!(w.sup.reason().contains("disconnected"), "{}", w.sup.reason());
}

#[test]
fn smoke_lost_for_two_seconds_ends_the_run() {
    let mut w = tracking(SupervisorParams::default());
    w.command = Vector3 { x: 0.5, y: 0.3, z: -0.2 };
    w.smoke = false;
    let gone = w.t;
    w.until(State::SmokeLost, 500);
    let out = w.run(1000);
    assert!(out.iter().all(|(_, o)| o.setpoint.is_some()), "the controller's smoke-lost command is forwarded");
    let done = w.until(State::Done, 2000);
    assert!(w.sup.reason().contains("smoke lost for more than 2.0 s"), "{}", w.sup.reason());
    // The first invalid segment is stamped ≤ 30 ms after `gone` minus its 40 ms latency.
    assert!((2000 * MS..=2100 * MS).contains(&(done - gone)), "{} ms", (done - gone) / MS);
    assert!(w.run(500).iter().all(|(_, o)| o.setpoint.is_none()), "DONE sends nothing");
    // Smoke back before the limit goes back to tracking.
    let mut w = tracking(SupervisorParams::default());
    w.smoke = false;
    w.until(State::SmokeLost, 500);
    w.run(1000);
    w.smoke = true;
    w.until(State::Tracking, 300);
}

#[test]
fn after_the_clock_goes_back_the_new_runs_segments_count() {
    // 30 s into tracking the simulation restarts at 0.5 s: the new run's segments are taken (they
    // were refused as older than the old run's newest, which held the state), so its smoke lost
    // is seen and, 2 s on, ends the run
    let mut w = tracking(SupervisorParams::default());
    w.run(30_000);
    assert_eq!(w.sup.state(), State::Tracking);
    w.t = 500 * MS;
    w.smoke = false;
    w.until(State::SmokeLost, 500);
    w.until(State::Done, 2500);
    assert!(w.sup.reason().contains("smoke lost for more than 2.0 s"), "{}", w.sup.reason());
}

#[test]
fn minimum_height_no_descent_near_it_and_a_climb_below_it() {
    let mut w = tracking(SupervisorParams::default());
    w.position.z = 0.85;
    let sp = w.run(200).last().unwrap().1.setpoint.unwrap();
    assert_eq!(sp.linear.z, 0.0, "no descent within the margin");
    assert_eq!(w.sup.state(), State::Tracking);
    w.position.z = 0.6;
    w.until(State::Failsafe, 200);
    assert!(w.sup.reason().contains("minimum height"), "{}", w.sup.reason());
    let sp = w.run(100).last().unwrap().1.setpoint.unwrap();
    assert_eq!(sp.linear, Vector3 { x: 0.0, y: 0.0, z: 0.5 });
}

#[test]
fn geofence_and_duration() {
    let mut w = tracking(SupervisorParams { geofence_radius_m: 50.0, ..Default::default() });
    w.position = Point { x: 40.0, y: -31.0, z: 5.0 };
    w.until(State::Failsafe, 200);
    assert!(w.sup.reason().contains("geofence"), "{}", w.sup.reason());

    let mut w = World::new(SupervisorParams { duration_s: 3.0, ..Default::default() });
    w.sup.start();
    let began = w.until(State::Tracking, 200);
    let done = w.until(State::Done, 4000);
    assert!((done - began - 3000 * MS).abs() <= 50 * MS, "{} ms", (done - began) / MS);
    assert!(w.sup.reason().contains("duration"));
    // A new run after DONE.
    assert!(w.sup.start().success);
    w.until(State::Tracking, 300);
}

#[test]
fn commands_are_clamped_and_bad_inputs_refused() {
    let mut w = tracking(SupervisorParams::default());
    w.command = Vector3 { x: 3.0, y: 4.0, z: -9.0 };
    let sp = w.run(200).last().unwrap().1.setpoint.unwrap().linear;
    assert!((sp.x.hypot(sp.y) - 2.5).abs() < 1e-9 && sp.z == -4.0, "{sp:?}");
    let bad = TwistStamped { twist: Twist { linear: Vector3 { x: f64::NAN, y: 0.0, z: 0.0 }, angular: Vector3::default() }, ..Default::default() };
    assert!(w.sup.on_command(&bad, w.t).unwrap_err().contains("non-finite"));
    let bad = PoseStamped { pose: Pose { position: Point { x: f64::INFINITY, y: 0.0, z: 0.0 }, ..Default::default() }, ..Default::default() };
    assert!(w.sup.on_pose(&bad, w.t).is_err());
}

#[test]
fn abort_ends_a_run_and_resets_from_done() {
    let mut w = tracking(SupervisorParams::default());
    let r = w.sup.abort();
    assert!(r.success && r.message.contains("TRACKING -> DONE"), "{r:?}");
    w.run(50);
    assert_eq!(w.sup.state(), State::Done);
    assert!(w.sup.reason().contains("aborted by the operator"));
    assert!(w.sup.abort().success);
    w.run(50);
    assert_eq!(w.sup.state(), State::Idle);
    assert!(!w.sup.abort().success, "nothing to abort");
}

#[test]
fn autostart_and_determinism() {
    let p = SupervisorParams { autostart: true, duration_s: 2.0, ..Default::default() };
    let trace = || {
        let mut w = World::new(p.clone());
        let mut out = w.run(1000);
        w.perception_on = false;
        out.extend(w.run(1000));
        w.perception_on = true;
        out.extend(w.run(2000));
        out
    };
    let a = trace();
    assert!(a.iter().any(|(_, o)| o.transition.as_ref().is_some_and(|t| t.to == State::Tracking)));
    let started = a.iter().find_map(|(_, o)| o.transition.clone()).unwrap();
    assert_eq!((started.event, started.reason.as_str()), (Event::Start, "started by autostart; zero-velocity setpoints stream for the handover"));
    assert_eq!(a, trace(), "same inputs, same outputs");
}

#[test]
fn the_state_names_the_active_controller_and_why() {
    let mut sup = Supervisor::new(SupervisorParams::default(), 0);
    let auto = |active: &str, why: &str| ControllerAction { controller: active.into(), mode: "auto".into(), switch_reason: why.into(), ..Default::default() };
    assert!(sup.on_controller(&auto("pid", "operator selected auto (pid active)")));
    assert!(!sup.on_controller(&auto("pid", "operator selected auto (pid active)")), "nothing new");
    assert!(sup.on_controller(&auto("drl", "auto: plume unsteady")));
    // outside the in-plume phase the state leaves the controller out
    let m = sup.state_msg(0);
    assert_eq!((m.controller.as_str(), m.controller_reason.as_str()), ("", ""));
    assert_eq!(sup.state(), State::Idle);
}
