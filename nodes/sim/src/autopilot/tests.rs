use super::*;
use crate::vehicle::VehicleParams;
use mavlink::dialects::ardupilotmega::PositionTargetTypemask;
use std::f64::consts::PI;

const GCS: MavHeader = MavHeader { system_id: 255, component_id: 190, sequence: 0 };
const DT: f64 = 0.01;

struct Sim {
    ap: Autopilot,
    v: Vehicle,
    t: f64,
    out: Vec<Outgoing>,
}

impl Sim {
    fn new(flavour: Flavour, pos: [f64; 3], yaw: f64) -> Sim {
        let p = AutopilotParams { flavour, ..Default::default() };
        let mut v = Vehicle::new(&VehicleParams::default(), pos, yaw);
        let mut ap = Autopilot::new(&p, &Home::default()).unwrap();
        ap.reset(0.0, &mut v);
        Sim { ap, v, t: 0.0, out: Vec::new() }
    }
    fn send(&mut self, m: MavMessage) -> Vec<Outgoing> {
        self.ap.handle(self.t, &GCS, &m, &mut self.v)
    }
    fn run(&mut self, seconds: f64) {
        for _ in 0..(seconds / DT).round() as usize {
            self.t += DT;
            self.v.step(DT);
            let o = self.ap.tick(self.t, &mut self.v);
            self.out.extend(o);
        }
    }
    /// Run while streaming `m` at `hz`.
    fn stream(&mut self, m: &MavMessage, hz: f64, seconds: f64) {
        let every = (1.0 / hz / DT).round().max(1.0) as usize;
        for i in 0..(seconds / DT).round() as usize {
            if i % every == 0 {
                let o = self.send(m.clone());
                self.out.extend(o);
            }
            self.run(DT);
        }
    }
    fn texts(&self) -> Vec<String> {
        self.out
            .iter()
            .filter_map(|o| match o {
                Outgoing::Message(MavMessage::STATUSTEXT(t)) => t.text.to_str().ok().map(str::to_string),
                _ => None,
            })
            .collect()
    }
    fn z(&self) -> f64 {
        self.v.state().pos[2]
    }
    fn guided_armed_flying(&mut self, alt: f32) {
        assert_eq!(acked(&self.send(set_mode_msg(4)), 11), MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(acked(&self.send(arm(true)), 400), MavResult::MAV_RESULT_ACCEPTED);
        assert_eq!(acked(&self.send(long(MavCmd::MAV_CMD_NAV_TAKEOFF, [0., 0., 0., 0., 0., 0., alt])), 22), MavResult::MAV_RESULT_ACCEPTED);
        self.run(12.0);
        assert!((self.z() - alt as f64).abs() < 0.2, "z {}", self.z());
    }
}

fn long(command: MavCmd, p: [f32; 7]) -> MavMessage {
    MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
        param1: p[0],
        param2: p[1],
        param3: p[2],
        param4: p[3],
        param5: p[4],
        param6: p[5],
        param7: p[6],
        command,
        target_system: 1,
        target_component: 1,
        confirmation: 0,
    })
}

fn arm(on: bool) -> MavMessage {
    long(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [if on { 1.0 } else { 0.0 }, 0., 0., 0., 0., 0., 0.])
}

fn set_mode_msg(custom_mode: u32) -> MavMessage {
    MavMessage::SET_MODE(apm::SET_MODE_DATA { custom_mode, target_system: 1, base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED })
}

fn do_set_mode(p1: f32, p2: f32, p3: f32) -> MavMessage {
    long(MavCmd::MAV_CMD_DO_SET_MODE, [p1, p2, p3, 0., 0., 0., 0.])
}

/// The result of the ack for `command` in `out` (panics if there is none).
fn acked(out: &[Outgoing], command: u16) -> MavResult {
    out.iter()
        .find_map(|o| match o {
            Outgoing::CommandAck { command: c, result } if *c == command => Some(*result),
            _ => None,
        })
        .unwrap_or_else(|| panic!("no ack for {command} in {out:?}"))
}

fn vel_sp(frame: MavFrame, mask: u16, v: [f32; 3], yaw: f32, yaw_rate: f32) -> apm::SET_POSITION_TARGET_LOCAL_NED_DATA {
    apm::SET_POSITION_TARGET_LOCAL_NED_DATA {
        vx: v[0],
        vy: v[1],
        vz: v[2],
        yaw,
        yaw_rate,
        type_mask: PositionTargetTypemask::from_bits_retain(mask),
        target_system: 1,
        target_component: 1,
        coordinate_frame: frame,
        ..Default::default()
    }
}

fn close(a: [f64; 3], b: [f64; 3]) -> bool {
    (0..3).all(|i| (a[i] - b[i]).abs() < 1e-5)
}

fn heartbeat_of(sim: &Sim) -> apm::HEARTBEAT_DATA {
    match sim.ap.heartbeat(&sim.v) {
        MavMessage::HEARTBEAT(h) => h,
        other => panic!("{other:?}"),
    }
}

// --- tables, params -------------------------------------------------------------------------

#[test]
fn mode_tables() {
    let expect = [
        ("STABILIZE", 0),
        ("ACRO", 1),
        ("ALT_HOLD", 2),
        ("AUTO", 3),
        ("GUIDED", 4),
        ("LOITER", 5),
        ("RTL", 6),
        ("CIRCLE", 7),
        ("LAND", 9),
        ("DRIFT", 11),
        ("SPORT", 13),
        ("FLIP", 14),
        ("AUTOTUNE", 15),
        ("POSHOLD", 16),
        ("BRAKE", 17),
        ("THROW", 18),
        ("AVOID_ADSB", 19),
        ("GUIDED_NOGPS", 20),
        ("SMART_RTL", 21),
        ("FLOWHOLD", 22),
        ("FOLLOW", 23),
        ("ZIGZAG", 24),
        ("SYSTEMID", 25),
        ("AUTOROTATE", 26),
        ("AUTO_RTL", 27),
        ("TURTLE", 28),
    ];
    assert_eq!(ARDUCOPTER_MODES.len(), expect.len());
    for (name, n) in expect {
        assert_eq!(mode_by_name(Flavour::Ardupilot, name).map(|m| m.custom_mode), Some(n), "{name}");
        assert_eq!(mode_by_custom(Flavour::Ardupilot, n).map(|m| m.name), Some(name));
    }
    assert!(mode_by_custom(Flavour::Ardupilot, 8).is_none());
    // every simulated mode carries the number and name of mavlink_wire's firmware tables
    for (sim, wire) in [(ARDUCOPTER_MODES, mavlink_wire::modes::ARDUCOPTER_MODES), (PX4_MODES, mavlink_wire::modes::PX4_MODES)] {
        for m in sim {
            assert!(wire.contains(&(m.custom_mode, m.name)), "{} {}", m.name, m.custom_mode);
        }
    }
    // PX4 encoding: main << 16 | sub << 24
    assert_eq!(mode_by_name(Flavour::Px4, "OFFBOARD").map(|m| m.custom_mode), Some(0x0006_0000));
    assert_eq!(mode_by_name(Flavour::Px4, "POSCTL").map(|m| m.custom_mode), Some(0x0003_0000));
    assert_eq!(mode_by_name(Flavour::Px4, "AUTO.TAKEOFF").map(|m| m.custom_mode), Some(0x0204_0000));
    assert_eq!(mode_by_name(Flavour::Px4, "AUTO.LOITER").map(|m| m.custom_mode), Some(0x0304_0000));
    assert_eq!(mode_by_name(Flavour::Px4, "AUTO.MISSION").map(|m| m.custom_mode), Some(0x0404_0000));
    assert_eq!(mode_by_name(Flavour::Px4, "AUTO.RTL").map(|m| m.custom_mode), Some(0x0504_0000));
    assert_eq!(mode_by_name(Flavour::Px4, "AUTO.LAND").map(|m| m.custom_mode), Some(0x0604_0000));
    // the names used internally exist
    for n in ["STABILIZE", "GUIDED", "LAND", "RTL"] {
        assert!(mode_by_name(Flavour::Ardupilot, n).is_some());
    }
    for n in ["AUTO.LOITER", "AUTO.TAKEOFF", "AUTO.LAND", "AUTO.RTL"] {
        assert!(mode_by_name(Flavour::Px4, n).is_some());
    }
}

#[test]
fn params_validate_and_parse() {
    assert!(AutopilotParams::default().validate().is_ok());
    let bad = AutopilotParams { guided_timeout_s: f64::NAN, ..Default::default() };
    assert!(bad.validate().unwrap_err().contains("guided_timeout_s"));
    assert!(AutopilotParams { system_id: 0, ..Default::default() }.validate().is_err());
    assert!(AutopilotParams { rate_heartbeat_hz: 0.0, ..Default::default() }.validate().is_err());
    assert!(AutopilotParams { rate_attitude_hz: 0.0, ..Default::default() }.validate().is_ok());
    let p: AutopilotParams = serde_json::from_str(r#"{"flavour": "px4", "guided_timeout_s": 2.0}"#).unwrap();
    assert_eq!(p.flavour, Flavour::Px4);
    assert_eq!(p.guided_timeout_s, 2.0);
    assert!(serde_json::from_str::<AutopilotParams>(r#"{"guided_timout_s": 2.0}"#).is_err());
    assert!(serde_json::from_str::<AutopilotParams>(r#"{"flavour": "inav"}"#).is_err());
}

// --- frames -----------------------------------------------------------------------------------

#[test]
fn ned_enu_by_hand() {
    // 1 m north, 2 m east, 3 m up  ==  ENU (2, 1, 3)  ==  NED (1, 2, −3)
    assert_eq!(enu_to_ned([2.0, 1.0, 3.0]), [1.0, 2.0, -3.0]);
    assert_eq!(ned_to_enu([1.0, 2.0, -3.0]), [2.0, 1.0, 3.0]);
    // facing east: ENU yaw 0 == NED yaw +90°; facing north: ENU +90° == NED 0
    assert!((yaw_enu_to_ned(0.0) - FRAC_PI_2).abs() < 1e-12);
    assert!(yaw_enu_to_ned(FRAC_PI_2).abs() < 1e-12);
    // facing west: ENU π == NED −90° (270°)
    assert!((yaw_enu_to_ned(PI) + FRAC_PI_2).abs() < 1e-12);
    // facing south: ENU −90° == NED 180°
    assert!((yaw_enu_to_ned(-FRAC_PI_2).abs() - PI).abs() < 1e-12);
    for y in [-3.0, -1.0, 0.0, 0.5, 2.0, 3.1] {
        assert!((yaw_ned_to_enu(yaw_enu_to_ned(y)) - y).abs() < 1e-12);
    }
    assert_eq!(heading_cdeg(0.0), 0);
    assert_eq!(heading_cdeg(-FRAC_PI_2), 27_000);
    assert_eq!(heading_cdeg(-1e-9), 0);
    assert_eq!(heading_cdeg(PI), 18_000);
    // body forward while facing east (NED yaw 90°) is east
    let (n, e) = body_to_ne(1.0, 0.0, FRAC_PI_2);
    assert!(n.abs() < 1e-12 && (e - 1.0).abs() < 1e-12);
    // body right while facing east is south
    let (n, e) = body_to_ne(0.0, 1.0, FRAC_PI_2);
    assert!((n + 1.0).abs() < 1e-12 && e.abs() < 1e-12);
    let q = quaternion_from_euler(0.0, 0.0, FRAC_PI_2);
    assert!((q[0] - 0.5f64.sqrt()).abs() < 1e-9 && (q[3] - 0.5f64.sqrt()).abs() < 1e-9 && q[1].abs() < 1e-12);
}

#[test]
fn setpoint_masks_and_frames() {
    let v = Vehicle::new(&VehicleParams::default(), [10.0, 20.0, 5.0], FRAC_PI_2); // facing north
    let s = *v.state();
    // MAVROS velocity: 0x5C7, LOCAL_NED, vx_ned = 1 (north) vy_ned = 2 (east) vz_ned = −0.5 (up), yaw rate 0.1 (CW)
    let m = vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0x5C7, [1.0, 2.0, -0.5], 0.0, 0.1);
    match local_ned_setpoint(&m, &s, 50.0).unwrap() {
        Setpoint::Velocity { vel, yaw: YawCmd::Rate(r) } => {
            assert!(close(vel, [2.0, 1.0, 0.5]), "{vel:?}");
            assert!((r + 0.1).abs() < 1e-7, "ENU rate is −NED rate: {r}");
        }
        other => panic!("{other:?}"),
    }
    // 0xDC7: yaw rate ignored too → keep heading
    let m = vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0xDC7, [1.0, 0.0, 0.0], 0.0, 0.1);
    assert!(matches!(local_ned_setpoint(&m, &s, 50.0), Ok(Setpoint::Velocity { yaw: YawCmd::Keep, .. })));
    // yaw used: NED yaw 0 (north) → ENU π/2
    let m = vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0x9C7, [0.0; 3], 0.0, 0.0);
    match local_ned_setpoint(&m, &s, 50.0).unwrap() {
        Setpoint::Velocity { yaw: YawCmd::Angle(a), .. } => assert!((a - FRAC_PI_2).abs() < 1e-9),
        other => panic!("{other:?}"),
    }
    // BODY_NED velocity: forward 1 while facing north → north → ENU (0, 1, 0); right 1 → east
    let m = vel_sp(MavFrame::MAV_FRAME_BODY_NED, 0xDC7, [1.0, 1.0, 0.0], 0.0, 0.0);
    match local_ned_setpoint(&m, &s, 50.0).unwrap() {
        Setpoint::Velocity { vel, .. } => assert!(close(vel, [1.0, 1.0, 0.0]), "{vel:?}"),
        other => panic!("{other:?}"),
    }
    // facing east (ENU yaw 0): body forward 1 → ENU (1, 0, 0); body right 1 → south (0, −1, 0)
    let east = *Vehicle::new(&VehicleParams::default(), [0.0, 0.0, 5.0], 0.0).state();
    let m = vel_sp(MavFrame::MAV_FRAME_BODY_NED, 0xDC7, [1.0, 0.0, 0.0], 0.0, 0.0);
    assert!(matches!(local_ned_setpoint(&m, &east, 50.0), Ok(Setpoint::Velocity { vel, .. }) if close(vel, [1.0, 0.0, 0.0])));
    let m = vel_sp(MavFrame::MAV_FRAME_BODY_OFFSET_NED, 0xDC7, [0.0, 1.0, 0.0], 0.0, 0.0);
    assert!(matches!(local_ned_setpoint(&m, &east, 50.0), Ok(Setpoint::Velocity { vel, .. }) if close(vel, [0.0, -1.0, 0.0])));
    // LOCAL_OFFSET_NED velocity is as LOCAL_NED
    let m = vel_sp(MavFrame::MAV_FRAME_LOCAL_OFFSET_NED, 0xDC7, [1.0, 0.0, 0.0], 0.0, 0.0);
    assert!(matches!(local_ned_setpoint(&m, &east, 50.0), Ok(Setpoint::Velocity { vel, .. }) if close(vel, [0.0, 1.0, 0.0])));
    // position only (0xDF8): LOCAL_NED absolute; NED (3, 4, −6) → ENU (4, 3, 6)
    let mut m = vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0xDF8, [0.0; 3], 0.0, 0.0);
    (m.x, m.y, m.z) = (3.0, 4.0, -6.0);
    assert!(matches!(local_ned_setpoint(&m, &s, 50.0), Ok(Setpoint::Position { pos, .. }) if close(pos, [4.0, 3.0, 6.0])));
    // LOCAL_OFFSET_NED position: relative to the vehicle at ENU (10, 20, 5)
    m.coordinate_frame = MavFrame::MAV_FRAME_LOCAL_OFFSET_NED;
    assert!(matches!(local_ned_setpoint(&m, &s, 50.0), Ok(Setpoint::Position { pos, .. }) if close(pos, [14.0, 23.0, 11.0])));
    // BODY_OFFSET_NED position, facing north: forward 3 → north 3, right 4 → east 4
    m.coordinate_frame = MavFrame::MAV_FRAME_BODY_OFFSET_NED;
    assert!(matches!(local_ned_setpoint(&m, &s, 50.0), Ok(Setpoint::Position { pos, .. }) if close(pos, [14.0, 23.0, 11.0])));
    // body-frame yaw is relative: facing north (NED 0), yaw +π/2 → east → ENU 0
    let mut m = vel_sp(MavFrame::MAV_FRAME_BODY_NED, 0x9C7, [0.0; 3], FRAC_PI_2 as f32, 0.0);
    assert!(matches!(local_ned_setpoint(&m, &s, 50.0), Ok(Setpoint::Velocity { yaw: YawCmd::Angle(a), .. }) if a.abs() < 1e-6));
    // unsupported frame, acceleration only, nothing at all
    m.coordinate_frame = MavFrame::MAV_FRAME_LOCAL_ENU;
    assert_eq!(local_ned_setpoint(&m, &s, 50.0), Err(SetpointError::UnsupportedFrame(4)));
    let m = vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0b1100_0011_1111, [0.0; 3], 0.0, 0.0);
    assert!(matches!(local_ned_setpoint(&m, &s, 50.0), Err(SetpointError::UnsupportedMask(_))));
    let m = vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0xFFF, [0.0; 3], 0.0, 0.0);
    assert!(matches!(local_ned_setpoint(&m, &s, 50.0), Err(SetpointError::UnsupportedMask(_))));
    // garbage
    for (v, e) in [
        ([f32::NAN, 0.0, 0.0], SetpointError::NotFinite),
        ([0.0, f32::INFINITY, 0.0], SetpointError::NotFinite),
        ([40.0, 40.0, 0.0], SetpointError::OutOfRange),
    ] {
        let m = vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0x5C7, v, 0.0, 0.0);
        assert_eq!(local_ned_setpoint(&m, &s, 50.0), Err(e));
    }
    let m = vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0x5C7, [0.0; 3], 0.0, f32::NAN);
    assert_eq!(local_ned_setpoint(&m, &s, 50.0), Err(SetpointError::NotFinite));
    let m = vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0x5C7, [0.0; 3], 0.0, 100.0);
    assert_eq!(local_ned_setpoint(&m, &s, 50.0), Err(SetpointError::OutOfRange));
    // NaN in an ignored field does not matter
    let m = vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0xDC7, [1.0, 0.0, 0.0], f32::NAN, f32::NAN);
    assert!(local_ned_setpoint(&m, &s, 50.0).is_ok());
}

#[test]
fn global_setpoint() {
    let home = Home::default();
    let s = *Vehicle::new(&VehicleParams::default(), [0.0, 0.0, 5.0], 0.0).state();
    let (lat, lon, _) = home.to_geodetic([30.0, -40.0, 0.0]);
    let m = apm::SET_POSITION_TARGET_GLOBAL_INT_DATA {
        lat_int: (lat * 1e7).round() as i32,
        lon_int: (lon * 1e7).round() as i32,
        alt: 12.0,
        type_mask: PositionTargetTypemask::from_bits_retain(0xDF8),
        coordinate_frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        ..Default::default()
    };
    match global_int_setpoint(&m, &home, &s, 50.0).unwrap() {
        Setpoint::Position { pos, .. } => {
            assert!((pos[0] - 30.0).abs() < 0.02 && (pos[1] + 40.0).abs() < 0.02 && (pos[2] - 12.0).abs() < 1e-6, "{pos:?}");
        }
        other => panic!("{other:?}"),
    }
    let m = apm::SET_POSITION_TARGET_GLOBAL_INT_DATA { alt: home.altitude_m as f32 + 12.0, coordinate_frame: MavFrame::MAV_FRAME_GLOBAL_INT, ..m };
    assert!(matches!(global_int_setpoint(&m, &home, &s, 50.0), Ok(Setpoint::Position { pos, .. }) if (pos[2] - 12.0).abs() < 1e-3));
    let m = apm::SET_POSITION_TARGET_GLOBAL_INT_DATA { coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED, ..m };
    assert!(global_int_setpoint(&m, &home, &s, 50.0).is_err());
}

// --- modes, acks, arming ----------------------------------------------------------------------

#[test]
fn heartbeat_ardupilot() {
    let mut sim = Sim::new(Flavour::Ardupilot, [0.0; 3], 0.0);
    let h = heartbeat_of(&sim);
    assert_eq!(h.custom_mode, 0);
    assert_eq!(h.mavtype, MavType::MAV_TYPE_QUADROTOR);
    assert_eq!(h.autopilot, MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA);
    assert_eq!(h.base_mode.bits(), F_CUSTOM | F_STABILIZE | F_MANUAL);
    assert_eq!(h.system_status, MavState::MAV_STATE_STANDBY);
    sim.send(set_mode_msg(4));
    sim.send(arm(true));
    let h = heartbeat_of(&sim);
    assert_eq!(h.custom_mode, 4);
    assert_eq!(h.base_mode.bits(), F_CUSTOM | F_STABILIZE | F_MANUAL | F_GUIDED | F_ARMED);
    // the heartbeat goes out at 1 Hz
    sim.run(3.0);
    let n = sim.out.iter().filter(|o| matches!(o, Outgoing::Message(MavMessage::HEARTBEAT(_)))).count();
    assert!((3..=4).contains(&n), "{n}");
}

#[test]
fn set_mode_acks_with_message_id_11() {
    let mut sim = Sim::new(Flavour::Ardupilot, [0.0; 3], 0.0);
    let out = sim.send(set_mode_msg(4));
    assert_eq!(out.first(), Some(&Outgoing::CommandAck { command: 11, result: MavResult::MAV_RESULT_ACCEPTED }));
    assert_eq!(sim.ap.mode_name(), "GUIDED");
    // DO_SET_MODE is acked as 176
    let out = sim.send(do_set_mode(1.0, 5.0, 0.0));
    assert_eq!(out.first(), Some(&Outgoing::CommandAck { command: 176, result: MavResult::MAV_RESULT_ACCEPTED }));
    assert_eq!(sim.ap.custom_mode(), 5);
    // no CUSTOM_MODE_ENABLED flag: DENIED
    let out = sim.send(MavMessage::SET_MODE(apm::SET_MODE_DATA { custom_mode: 4, target_system: 1, base_mode: MavModeFlag::empty() }));
    assert_eq!(acked(&out, 11), MavResult::MAV_RESULT_DENIED);
    assert_eq!(acked(&sim.send(do_set_mode(0.0, 4.0, 0.0)), 176), MavResult::MAV_RESULT_DENIED);
    // a mode we do not simulate, and a number that is no mode
    let out = sim.send(set_mode_msg(3));
    assert_eq!(acked(&out, 11), MavResult::MAV_RESULT_FAILED);
    assert_eq!(sim.ap.mode_name(), "LOITER");
    assert!(out.iter().any(|o| matches!(o, Outgoing::Message(MavMessage::STATUSTEXT(t)) if t.text.to_str() == Ok("Flight mode change failed"))));
    let out = sim.send(set_mode_msg(8));
    assert_eq!(acked(&out, 11), MavResult::MAV_RESULT_FAILED);
    assert!(out.iter().any(|o| matches!(o, Outgoing::Message(MavMessage::STATUSTEXT(t)) if t.text.to_str() == Ok("No such mode 8"))));
    assert_eq!(sim.ap.counters().nacked_commands, 4);
    assert_eq!(sim.ap.counters().commands, 6);
}

#[test]
fn arming_rules() {
    let mut sim = Sim::new(Flavour::Ardupilot, [0.0; 3], 0.0);
    // RTL is not armable
    sim.send(set_mode_msg(6));
    let out = sim.send(arm(true));
    assert_eq!(acked(&out, 400), MavResult::MAV_RESULT_FAILED);
    assert!(!sim.ap.armed());
    assert!(out.iter().any(|o| matches!(o, Outgoing::Message(MavMessage::STATUSTEXT(t)) if t.text.to_str() == Ok("Arm: Mode not armable"))));
    // LOITER is
    sim.send(set_mode_msg(5));
    let out = sim.send(arm(true));
    assert_eq!(acked(&out, 400), MavResult::MAV_RESULT_ACCEPTED);
    assert!(out.iter().any(|o| matches!(o, Outgoing::Message(MavMessage::STATUSTEXT(t)) if t.text.to_str() == Ok("Arming motors"))));
    assert!(sim.ap.armed());
    // arming again is fine
    assert_eq!(acked(&sim.send(arm(true)), 400), MavResult::MAV_RESULT_ACCEPTED);
    // param1 neither 0 nor 1
    assert_eq!(acked(&sim.send(long(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [0.5, 0., 0., 0., 0., 0., 0.])), 400), MavResult::MAV_RESULT_UNSUPPORTED);
    // disarm on the ground
    assert_eq!(acked(&sim.send(arm(false)), 400), MavResult::MAV_RESULT_ACCEPTED);
    assert!(!sim.ap.armed());
    // in flight: refused unless forced
    let mut sim = Sim::new(Flavour::Ardupilot, [0.0, 0.0, 10.0], 0.0);
    assert!(sim.ap.armed());
    assert_eq!(sim.ap.mode_name(), "GUIDED");
    assert_eq!(acked(&sim.send(arm(false)), 400), MavResult::MAV_RESULT_FAILED);
    assert!(sim.ap.armed());
    let forced = long(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [0., FORCE_DISARM_MAGIC, 0., 0., 0., 0., 0.]);
    assert_eq!(acked(&sim.send(forced), 400), MavResult::MAV_RESULT_ACCEPTED);
    assert!(!sim.ap.armed());
    assert_eq!(sim.v.target(), Target::Idle);
    sim.run(3.0);
    assert!(sim.v.state().on_ground, "falls");
}

#[test]
fn auto_disarm_without_takeoff() {
    let mut sim = Sim::new(Flavour::Ardupilot, [0.0; 3], 0.0);
    sim.send(set_mode_msg(4));
    sim.send(arm(true));
    sim.run(9.5);
    assert!(sim.ap.armed());
    sim.run(1.0);
    assert!(!sim.ap.armed());
    assert!(sim.texts().iter().any(|t| t == "Disarming motors"));
}

#[test]
fn takeoff_rules_and_climb() {
    let mut sim = Sim::new(Flavour::Ardupilot, [3.0, 4.0, 0.0], 0.3);
    let takeoff = long(MavCmd::MAV_CMD_NAV_TAKEOFF, [0., 0., 0., 0., 0., 0., 5.0]);
    // not GUIDED
    sim.send(set_mode_msg(5));
    sim.send(arm(true));
    assert_eq!(acked(&sim.send(takeoff.clone()), 22), MavResult::MAV_RESULT_FAILED);
    // GUIDED but disarmed
    sim.send(arm(false));
    sim.send(set_mode_msg(4));
    assert_eq!(acked(&sim.send(takeoff.clone()), 22), MavResult::MAV_RESULT_FAILED);
    // bad altitudes
    sim.send(arm(true));
    for alt in [f32::NAN, -1.0, 0.0, 5000.0] {
        assert_eq!(acked(&sim.send(long(MavCmd::MAV_CMD_NAV_TAKEOFF, [0., 0., 0., 0., 0., 0., alt])), 22), MavResult::MAV_RESULT_FAILED);
    }
    assert_eq!(acked(&sim.send(takeoff.clone()), 22), MavResult::MAV_RESULT_ACCEPTED);
    sim.run(1.0);
    assert!(sim.z() > 0.3 && sim.v.state().vel[2] > 0.5, "climbing: {:?}", sim.v.state());
    // in the air: no second takeoff
    assert_eq!(acked(&sim.send(takeoff), 22), MavResult::MAV_RESULT_FAILED);
    sim.run(9.0);
    let s = *sim.v.state();
    assert!((s.pos[2] - 5.0).abs() < 0.15, "{s:?}");
    assert!((s.pos[0] - 3.0).abs() < 0.05 && (s.pos[1] - 4.0).abs() < 0.05);
    assert!((s.yaw - 0.3).abs() < 0.01);
    assert!(sim.texts().iter().any(|t| t.starts_with("SIM: takeoff complete")));
    // holds there, does not disarm
    sim.run(12.0);
    assert!(sim.ap.armed() && (sim.z() - 5.0).abs() < 0.15);
}

#[test]
fn guided_velocity_and_timeout() {
    let mut sim = Sim::new(Flavour::Ardupilot, [0.0; 3], 0.0);
    sim.guided_armed_flying(5.0);
    let sp = MavMessage::SET_POSITION_TARGET_LOCAL_NED(vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0x5C7, [1.0, 0.0, 0.0], 0.0, 0.0));
    // 8 s: the I term takes a few seconds to learn the drag at 1 m/s (vehicle.rs)
    sim.stream(&sp, 20.0, 8.0);
    let s = *sim.v.state();
    assert!((s.vel[1] - 1.0).abs() < 0.05 && s.vel[0].abs() < 0.05, "north at 1 m/s: {s:?}");
    let y_at_stop = s.pos[1];
    // stop streaming: keeps going for guided_timeout_s, then stops
    sim.run(2.5);
    assert!(sim.v.state().vel[1] > 0.9);
    sim.run(1.0);
    assert!(sim.texts().iter().any(|t| t.contains("guided velocity timeout")));
    assert_eq!(sim.ap.counters().guided_timeouts, 1);
    sim.run(3.0);
    assert!(norm3(sim.v.state().vel) < 0.1, "{:?}", sim.v.state());
    // the I term learned the drag of 1 m/s and unlearns it over a few seconds
    sim.run(4.0);
    let s = *sim.v.state();
    assert!(norm3(s.vel) < 0.02, "{s:?}");
    let travelled = s.pos[1] - y_at_stop;
    assert!(travelled > 2.9 && travelled < 4.5, "{travelled}");
    assert!((s.pos[2] - 5.0).abs() < 0.2);
    assert!(sim.ap.counters().setpoints_applied >= 159);
}

#[test]
fn setpoints_only_in_guided_and_garbage_counted() {
    let mut sim = Sim::new(Flavour::Ardupilot, [0.0, 0.0, 10.0], 0.0);
    sim.send(set_mode_msg(5)); // LOITER
    let sp = MavMessage::SET_POSITION_TARGET_LOCAL_NED(vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0x5C7, [2.0, 0.0, 0.0], 0.0, 0.0));
    sim.stream(&sp, 20.0, 2.0);
    assert!(norm3(sim.v.state().vel) < 0.01);
    assert_eq!(sim.ap.counters().setpoints_not_applied, 40);
    sim.send(set_mode_msg(4));
    for v in [[f32::NAN, 0.0, 0.0], [0.0, 0.0, f32::NEG_INFINITY], [60.0, 0.0, 0.0]] {
        sim.send(MavMessage::SET_POSITION_TARGET_LOCAL_NED(vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0x5C7, v, 0.0, 0.0)));
    }
    sim.run(1.0);
    assert_eq!(sim.ap.counters().rejected_setpoints, 3);
    assert!(norm3(sim.v.state().vel) < 0.01);
    // a bad frame in GUIDED stops: after a velocity, hold where it is
    sim.send(sp.clone());
    sim.run(1.0);
    assert!(sim.v.state().vel[1] > 0.5);
    sim.send(MavMessage::SET_POSITION_TARGET_LOCAL_NED(vel_sp(MavFrame::MAV_FRAME_GLOBAL, 0x5C7, [2.0, 0.0, 0.0], 0.0, 0.0)));
    assert!(matches!(sim.v.target(), Target::Hold { .. }));
    assert_eq!(sim.ap.counters().rejected_setpoints, 4);
}

#[test]
fn setpoints_on_the_ground_do_not_take_off() {
    let mut sim = Sim::new(Flavour::Ardupilot, [0.0; 3], 0.0);
    sim.send(set_mode_msg(4));
    sim.send(arm(true));
    let up = MavMessage::SET_POSITION_TARGET_LOCAL_NED(vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0x5C7, [0.0, 0.0, -1.0], 0.0, 0.0));
    sim.stream(&up, 20.0, 2.0);
    assert_eq!(sim.z(), 0.0);
}

#[test]
fn position_target_and_yaw() {
    let mut sim = Sim::new(Flavour::Ardupilot, [0.0, 0.0, 10.0], 0.0);
    let mut m = vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0x9F8, [0.0; 3], 0.0, 0.0); // position + yaw
    (m.x, m.y, m.z) = (5.0, -3.0, -12.0);
    sim.send(MavMessage::SET_POSITION_TARGET_LOCAL_NED(m));
    sim.run(20.0);
    let s = *sim.v.state();
    assert!(close([s.pos[0], s.pos[1], s.pos[2]].map(|x| (x * 10.0).round() / 10.0), [-3.0, 5.0, 12.0]), "{s:?}");
    assert!((s.yaw - FRAC_PI_2).abs() < 0.02, "faces north: {}", s.yaw);
    // position targets do not time out
    assert_eq!(sim.ap.counters().guided_timeouts, 0);
    // yaw rate: NED +0.2 rad/s (clockwise) = ENU −0.2
    let m = vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0x5C7, [0.0; 3], 0.0, 0.2);
    sim.stream(&MavMessage::SET_POSITION_TARGET_LOCAL_NED(m), 20.0, 2.0);
    assert!((sim.v.state().yaw_rate + 0.2).abs() < 0.01, "{}", sim.v.state().yaw_rate);
}

#[test]
fn wrong_target_ignored() {
    let mut sim = Sim::new(Flavour::Ardupilot, [0.0; 3], 0.0);
    let MavMessage::COMMAND_LONG(mut c) = arm(true) else { unreachable!() };
    c.target_system = 2;
    assert!(sim.send(MavMessage::COMMAND_LONG(c.clone())).is_empty());
    c.target_system = 1;
    c.target_component = 191;
    assert!(sim.send(MavMessage::COMMAND_LONG(c.clone())).is_empty());
    let out =
        sim.send(MavMessage::SET_MODE(apm::SET_MODE_DATA { custom_mode: 4, target_system: 7, base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED }));
    assert!(out.is_empty());
    assert_eq!(sim.ap.counters().ignored_wrong_target, 3);
    assert!(!sim.ap.armed());
    assert_eq!(sim.ap.mode_name(), "STABILIZE");
    // broadcast ids are ours
    c.target_system = 0;
    c.target_component = 0;
    assert_eq!(acked(&sim.send(MavMessage::COMMAND_LONG(c)), 400), MavResult::MAV_RESULT_ACCEPTED);
    // our own frames echoed back
    let me = sim.ap.header();
    assert!(sim.ap.handle(0.0, &me, &arm(false), &mut sim.v).is_empty());
    assert!(sim.ap.armed());
    // messages we do not handle
    sim.send(MavMessage::PARAM_REQUEST_LIST(apm::PARAM_REQUEST_LIST_DATA { target_system: 1, target_component: 1 }));
    assert_eq!(sim.ap.counters().ignored_unknown, 1);
    // commands unknown to the dialect
    let out = sim.ap.handle_unknown_command(&GCS, &UnknownCommand { command: 60_000, target_system: 1, target_component: 1 });
    assert_eq!(out, vec![Outgoing::CommandAck { command: 60_000, result: MavResult::MAV_RESULT_UNSUPPORTED }]);
    assert!(sim.ap.handle_unknown_command(&GCS, &UnknownCommand { command: 60_000, target_system: 9, target_component: 1 }).is_empty());
}

#[test]
fn unsupported_and_informational_commands() {
    let mut sim = Sim::new(Flavour::Ardupilot, [0.0; 3], 0.0);
    assert_eq!(acked(&sim.send(long(MavCmd::MAV_CMD_DO_CHANGE_SPEED, [0.; 7])), 178), MavResult::MAV_RESULT_UNSUPPORTED);
    // REQUEST_MESSAGE: ack then the message
    let out = sim.send(long(MavCmd::MAV_CMD_REQUEST_MESSAGE, [148.0, 0., 0., 0., 0., 0., 0.]));
    assert_eq!(out[0], ack(512, MavResult::MAV_RESULT_ACCEPTED));
    assert!(matches!(&out[1], Outgoing::Message(MavMessage::AUTOPILOT_VERSION(v)) if v.flight_sw_version >> 24 == 4));
    let out = sim.send(long(MavCmd::MAV_CMD_REQUEST_MESSAGE, [242.0, 0., 0., 0., 0., 0., 0.]));
    assert!(matches!(&out[1], Outgoing::Message(MavMessage::HOME_POSITION(h)) if h.latitude == 447_275_000));
    let out = sim.send(long(MavCmd::MAV_CMD_REQUEST_MESSAGE, [32.0, 0., 0., 0., 0., 0., 0.]));
    assert!(matches!(&out[1], Outgoing::Message(MavMessage::LOCAL_POSITION_NED(_))));
    assert_eq!(acked(&sim.send(long(MavCmd::MAV_CMD_REQUEST_MESSAGE, [9999.0, 0., 0., 0., 0., 0., 0.])), 512), MavResult::MAV_RESULT_FAILED);
    assert_eq!(acked(&sim.send(long(MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, [1.0, 0., 0., 0., 0., 0., 0.])), 520), MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(acked(&sim.send(long(MavCmd::MAV_CMD_GET_HOME_POSITION, [0.; 7])), 410), MavResult::MAV_RESULT_ACCEPTED);
    // COMMAND_INT: same commands
    let ci = MavMessage::COMMAND_INT(apm::COMMAND_INT_DATA {
        command: MavCmd::MAV_CMD_DO_SET_MODE,
        param1: 1.0,
        param2: 4.0,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    });
    assert_eq!(acked(&sim.send(ci), 176), MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(sim.ap.mode_name(), "GUIDED");
    // TIMESYNC request answered
    let out = sim.send(MavMessage::TIMESYNC(apm::TIMESYNC_DATA { tc1: 0, ts1: 123 }));
    assert!(matches!(&out[..], [Outgoing::Message(MavMessage::TIMESYNC(t))] if t.ts1 == 123));
}

#[test]
fn message_intervals() {
    let mut sim = Sim::new(Flavour::Ardupilot, [0.0; 3], 0.0);
    sim.run(2.0);
    let count = |sim: &Sim, id: u32| sim.out.iter().filter(|o| o.message_id() == id).count();
    let n = count(&sim, 32);
    assert!((19..=21).contains(&n), "LOCAL_POSITION_NED at 10 Hz: {n}");
    assert!((3..=5).contains(&count(&sim, 1)), "SYS_STATUS at 2 Hz");
    // 50 Hz, off, back to default
    assert_eq!(acked(&sim.send(long(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, [32.0, 20_000.0, 0., 0., 0., 0., 0.])), 511), MavResult::MAV_RESULT_ACCEPTED);
    sim.out.clear();
    sim.run(1.0);
    assert!((49..=51).contains(&count(&sim, 32)), "{}", count(&sim, 32));
    sim.send(long(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, [32.0, -1.0, 0., 0., 0., 0., 0.]));
    sim.out.clear();
    sim.run(1.0);
    assert_eq!(count(&sim, 32), 0);
    sim.send(long(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, [32.0, 0.0, 0., 0., 0., 0., 0.]));
    sim.out.clear();
    sim.run(1.0);
    assert!((9..=11).contains(&count(&sim, 32)));
    assert_eq!(acked(&sim.send(long(MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, [77.0, 1000.0, 0., 0., 0., 0., 0.])), 511), MavResult::MAV_RESULT_DENIED);
    // REQUEST_DATA_STREAM: EXTRA1 at 4 Hz
    sim.send(MavMessage::REQUEST_DATA_STREAM(apm::REQUEST_DATA_STREAM_DATA {
        req_message_rate: 4,
        target_system: 1,
        target_component: 1,
        req_stream_id: MavDataStream::MAV_DATA_STREAM_EXTRA1,
        start_stop: 1,
    }));
    sim.out.clear();
    sim.run(2.0);
    assert!((7..=9).contains(&count(&sim, 30)), "{}", count(&sim, 30));
}

#[test]
fn telemetry_contents() {
    let mut sim = Sim::new(Flavour::Ardupilot, [3.0, 4.0, 10.0], FRAC_PI_2); // facing north
    sim.send(MavMessage::SET_POSITION_TARGET_LOCAL_NED(vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0xDC7, [0.0, 1.0, 0.0], 0.0, 0.0))); // east 1 m/s
    sim.run(3.0);
    let s = *sim.v.state();
    let last = |sim: &Sim, id: u32| sim.out.iter().rev().find(|o| o.message_id() == id).cloned();
    let Some(Outgoing::Message(MavMessage::LOCAL_POSITION_NED(l))) = last(&sim, 32) else { panic!() };
    assert!((l.x as f64 - s.pos[1]).abs() < 0.05 && (l.y as f64 - s.pos[0]).abs() < 0.05 && (l.z as f64 + s.pos[2]).abs() < 0.01);
    // east in ENU is NED y; within 3 s (the GUIDED timeout) the velocity is near, not at, 1 m/s
    assert!((l.vy as f64 - s.vel[0]).abs() < 0.01 && l.vy > 0.85 && l.vx.abs() < 0.05, "{l:?}");
    let Some(Outgoing::Message(MavMessage::GLOBAL_POSITION_INT(g))) = last(&sim, 33) else { panic!() };
    assert!((g.relative_alt - 10_000).abs() < 20);
    assert!((g.alt - 300_000).abs() < 20, "alt mm AMSL: {}", g.alt);
    assert!((f64::from(g.vy) - 100.0 * s.vel[0]).abs() <= 2.0 && g.vy > 85 && g.vx.abs() <= 5 && g.vz.abs() <= 1, "{g:?}");
    assert!(g.hdg < 100 || g.hdg > 35_900, "north: {}", g.hdg);
    let home = Home::default();
    let p = home.to_enu(g.lat as f64 * 1e-7, g.lon as f64 * 1e-7, home.altitude_m);
    assert!((p[0] - s.pos[0]).abs() < 0.1 && (p[1] - s.pos[1]).abs() < 0.1);
    let Some(Outgoing::Message(MavMessage::ATTITUDE(a))) = last(&sim, 30) else { panic!() };
    assert!(a.yaw.abs() < 0.01, "NED yaw of north is 0: {}", a.yaw);
    let Some(Outgoing::Message(MavMessage::ATTITUDE_QUATERNION(q))) = last(&sim, 31) else { panic!() };
    assert!((q.q1 * q.q1 + q.q2 * q.q2 + q.q3 * q.q3 + q.q4 * q.q4 - 1.0).abs() < 1e-5);
    let Some(Outgoing::Message(MavMessage::SYS_STATUS(b))) = last(&sim, 1) else { panic!() };
    assert!(b.voltage_battery > 14_000 && b.voltage_battery < 16_900 && b.battery_remaining >= 99, "{b:?}");
    let Some(Outgoing::Message(MavMessage::EXTENDED_SYS_STATE(e))) = last(&sim, 245) else { panic!() };
    assert_eq!(e.landed_state, MavLandedState::MAV_LANDED_STATE_IN_AIR);
    // the battery drains while hovering
    let before = sim.ap.battery_remaining_pct();
    sim.run(60.0);
    let drained = before - sim.ap.battery_remaining_pct();
    assert!(drained > 4.0 && drained < 6.0, "15 A for a minute of 5 Ah: {drained}");
}

#[test]
fn gimbal_commands() {
    let mut sim = Sim::new(Flavour::Ardupilot, [0.0, 0.0, 10.0], 0.0);
    let mc = |pitch: f32, mode: f32| long(MavCmd::MAV_CMD_DO_MOUNT_CONTROL, [pitch, 0., 30.0, 0., 0., 0., mode]);
    assert_eq!(acked(&sim.send(mc(-45.0, 2.0)), 205), MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(sim.v.gimbal_target_deg(), -45.0);
    assert_eq!(acked(&sim.send(mc(-120.0, 2.0)), 205), MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(sim.v.gimbal_target_deg(), -90.0);
    assert_eq!(acked(&sim.send(mc(-10.0, 4.0)), 205), MavResult::MAV_RESULT_UNSUPPORTED);
    assert_eq!(acked(&sim.send(mc(-10.0, 99.0)), 205), MavResult::MAV_RESULT_FAILED);
    assert_eq!(sim.v.gimbal_target_deg(), -90.0);
    assert_eq!(acked(&sim.send(mc(-10.0, 1.0)), 205), MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(sim.v.gimbal_target_deg(), 0.0);
    sim.send(MavMessage::GIMBAL_MANAGER_SET_PITCHYAW(apm::GIMBAL_MANAGER_SET_PITCHYAW_DATA {
        flags: apm::GimbalManagerFlags::empty(),
        pitch: -FRAC_PI_2 as f32 / 3.0,
        yaw: f32::NAN,
        target_system: 1,
        target_component: MAV_COMP_ID_GIMBAL,
        ..Default::default()
    }));
    assert!((sim.v.gimbal_target_deg() + 30.0).abs() < 1e-4);
    assert_eq!(
        acked(&sim.send(long(MavCmd::MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, [-60.0, 10.0, f32::NAN, f32::NAN, 0., 0., 0.])), 1000),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(sim.v.gimbal_target_deg(), -60.0);
    sim.run(2.0);
    let Some(Outgoing::Message(MavMessage::MOUNT_ORIENTATION(m))) = sim.out.iter().rev().find(|o| o.message_id() == 265).cloned() else { panic!() };
    assert!((m.pitch + 60.0).abs() < 1e-3 && m.yaw == 0.0);
}

#[test]
fn land_and_rtl() {
    let mut sim = Sim::new(Flavour::Ardupilot, [5.0, 5.0, 3.0], 0.0);
    assert_eq!(acked(&sim.send(long(MavCmd::MAV_CMD_NAV_LAND, [0.; 7])), 21), MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(sim.ap.mode_name(), "LAND");
    sim.run(8.0);
    assert!(sim.v.state().on_ground);
    sim.run(1.5);
    assert!(!sim.ap.armed(), "disarmed after touchdown");
    assert!(sim.texts().iter().any(|t| t == "Disarming motors"));
    // RTL from 30 m east at 8 m: climb to 15, fly home, loiter, land, disarm
    let mut sim = Sim::new(Flavour::Ardupilot, [30.0, 0.0, 8.0], 0.0);
    assert_eq!(acked(&sim.send(long(MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH, [0.; 7])), 20), MavResult::MAV_RESULT_ACCEPTED);
    sim.run(4.0);
    assert!(sim.z() > 10.0 && sim.v.state().pos[0] > 28.0, "climbs first: {:?}", sim.v.state().pos);
    sim.run(8.0);
    let p = sim.v.state().pos;
    assert!(p[0].abs() < 2.5 && (p[2] - 15.0).abs() < 0.3, "home at RTL_ALT: {p:?}");
    sim.run(44.0);
    assert!(sim.v.state().on_ground && !sim.ap.armed());
    assert!(sim.v.state().pos[0].abs() < 0.5);
}

// --- PX4 -------------------------------------------------------------------------------------

fn px4_mode(name: &str) -> MavMessage {
    let m = mode_by_name(Flavour::Px4, name).unwrap();
    do_set_mode(1.0 + 4.0 + 8.0 + 16.0, ((m.custom_mode >> 16) & 0xFF) as f32, (m.custom_mode >> 24) as f32)
}

#[test]
fn px4_heartbeat_ack_and_version() {
    let mut sim = Sim::new(Flavour::Px4, [0.0; 3], 0.0);
    assert_eq!(sim.ap.version_policy(), VersionPolicy::Auto);
    let h = heartbeat_of(&sim);
    assert_eq!(h.autopilot, MavAutopilot::MAV_AUTOPILOT_PX4);
    assert_eq!(h.custom_mode, 0x0304_0000);
    assert_eq!(h.base_mode.bits(), F_CUSTOM | F_AUTO | F_GUIDED | F_STABILIZE);
    assert_eq!(h.system_status, MavState::MAV_STATE_STANDBY);
    // SET_MODE is acked as DO_SET_MODE (176)
    let out = sim.send(set_mode_msg(px4_custom_mode(3, 0)));
    assert_eq!(out[0], ack(176, MavResult::MAV_RESULT_ACCEPTED));
    assert_eq!(sim.ap.mode_name(), "POSCTL");
    assert_eq!(acked(&sim.send(px4_mode("AUTO.MISSION")), 176), MavResult::MAV_RESULT_TEMPORARILY_REJECTED);
    assert_eq!(acked(&sim.send(px4_mode("AUTO.LOITER")), 176), MavResult::MAV_RESULT_ACCEPTED);
    let out = sim.send(arm(true));
    assert_eq!(acked(&out, 400), MavResult::MAV_RESULT_ACCEPTED);
    assert!(out.iter().any(|o| matches!(o, Outgoing::Message(MavMessage::STATUSTEXT(t)) if t.text.to_str() == Ok("Armed by external command"))));
    assert_eq!(heartbeat_of(&sim).system_status, MavState::MAV_STATE_ACTIVE);
    assert_eq!(Sim::new(Flavour::Ardupilot, [0.0; 3], 0.0).ap.version_policy(), VersionPolicy::V2);
}

#[test]
fn px4_takeoff_is_amsl_and_ends_in_loiter() {
    let mut sim = Sim::new(Flavour::Px4, [0.0; 3], 0.0);
    let home_alt = Home::default().altitude_m as f32;
    let takeoff = long(MavCmd::MAV_CMD_NAV_TAKEOFF, [0., 0., 0., 0., f32::NAN, f32::NAN, home_alt + 4.0]);
    assert_eq!(acked(&sim.send(takeoff.clone()), 22), MavResult::MAV_RESULT_TEMPORARILY_REJECTED);
    sim.send(arm(true));
    assert_eq!(acked(&sim.send(takeoff), 22), MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(sim.ap.mode_name(), "AUTO.TAKEOFF");
    sim.run(10.0);
    assert!((sim.z() - 4.0).abs() < 0.15, "{}", sim.z());
    assert_eq!(sim.ap.mode_name(), "AUTO.LOITER");
}

#[test]
fn px4_offboard_needs_a_stream_and_drops_out() {
    let mut sim = Sim::new(Flavour::Px4, [0.0, 0.0, 10.0], 0.0);
    assert!(sim.ap.armed());
    // no stream: refused
    assert_eq!(acked(&sim.send(px4_mode("OFFBOARD")), 176), MavResult::MAV_RESULT_TEMPORARILY_REJECTED);
    let sp = MavMessage::SET_POSITION_TARGET_LOCAL_NED(vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0x5C7, [0.0, 1.5, 0.0], 0.0, 0.0));
    // 2 Hz is not enough (> 2 Hz required)
    sim.stream(&sp, 2.0, 2.0);
    assert_eq!(acked(&sim.send(px4_mode("OFFBOARD")), 176), MavResult::MAV_RESULT_TEMPORARILY_REJECTED);
    assert!(norm3(sim.v.state().vel) < 0.01, "setpoints outside OFFBOARD do not steer");
    // 10 Hz is
    sim.stream(&sp, 10.0, 1.0);
    assert_eq!(acked(&sim.send(px4_mode("OFFBOARD")), 176), MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(sim.ap.custom_mode(), 0x0006_0000);
    sim.stream(&sp, 10.0, 8.0);
    assert!((sim.v.state().vel[0] - 1.5).abs() < 0.05, "east 1.5 m/s: {:?}", sim.v.state().vel);
    // stop: 1 s later AUTO.LOITER holds
    sim.run(0.8);
    assert_eq!(sim.ap.mode_name(), "OFFBOARD");
    sim.run(0.4);
    assert_eq!(sim.ap.mode_name(), "AUTO.LOITER");
    assert_eq!(sim.ap.counters().offboard_losses, 1);
    sim.run(8.0);
    assert!(norm3(sim.v.state().vel) < 0.05, "{:?}", sim.v.state().vel);
}

#[test]
fn px4_offboard_takes_off_from_the_ground() {
    let mut sim = Sim::new(Flavour::Px4, [0.0; 3], 0.0);
    let up = MavMessage::SET_POSITION_TARGET_LOCAL_NED(vel_sp(MavFrame::MAV_FRAME_LOCAL_NED, 0x5C7, [0.0, 0.0, -1.0], 0.0, 0.0));
    sim.stream(&up, 20.0, 1.0);
    assert_eq!(acked(&sim.send(px4_mode("OFFBOARD")), 176), MavResult::MAV_RESULT_ACCEPTED);
    sim.send(arm(true));
    sim.stream(&up, 20.0, 3.0);
    assert!(sim.z() > 1.5, "{}", sim.z());
    // disarm refused in flight: TEMPORARILY_REJECTED
    assert_eq!(acked(&sim.send(arm(false)), 400), MavResult::MAV_RESULT_TEMPORARILY_REJECTED);
}
