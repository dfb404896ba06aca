//! The MAVLink endpoint over real UDP on 127.0.0.1: a simulation loop thread (Vehicle, Autopilot
//! and MavlinkLink at 100 Hz wall time) and a client socket that speaks MAVLink 2 frames encoded
//! with the mavlink crate, with garbage datagrams mixed in everywhere.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::thread;
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::{self as apm, MavCmd, MavFrame, MavMessage, MavModeFlag, MavResult, PositionTargetTypemask};
use mavlink::{MavHeader, MavlinkVersion};
use plume_sim::autopilot::{Autopilot, AutopilotCounters, AutopilotParams};
use plume_sim::geo::Home;
use plume_sim::mavlink_link::{decode_datagram, parse_command_ack, parse_frame, LinkCounters, MavlinkLink};
use plume_sim::vehicle::{Vehicle, VehicleParams};

const DT: f64 = 0.01;
const GCS: MavHeader = MavHeader { system_id: 255, component_id: 190, sequence: 0 };

struct Loop {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    done: mpsc::Receiver<(LinkCounters, AutopilotCounters)>,
}

fn start_loop() -> Loop {
    let (addr_tx, addr_rx) = mpsc::channel();
    let (done_tx, done) = mpsc::channel();
    let stop = Arc::new(AtomicBool::new(false));
    let stop2 = stop.clone();
    thread::spawn(move || {
        let mut link = MavlinkLink::bind("127.0.0.1:0".parse().unwrap()).unwrap();
        let mut vehicle = Vehicle::new(&VehicleParams::default(), [0.0; 3], 0.0);
        let mut ap = Autopilot::new(&AutopilotParams::default(), &Home::default()).unwrap();
        link.set_version_policy(ap.version_policy());
        addr_tx.send(link.local_addr()).unwrap();
        let start = Instant::now();
        let mut k: u64 = 0;
        while !stop2.load(Ordering::Relaxed) {
            let now = k as f64 * DT;
            link.exchange(&mut ap, now, &mut vehicle);
            vehicle.step(DT);
            k += 1;
            let due = start + Duration::from_secs_f64(k as f64 * DT);
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                thread::sleep(wait);
            }
        }
        let _ = done_tx.send((*link.counters(), ap.counters().clone()));
    });
    let addr = addr_rx.recv_timeout(Duration::from_secs(5)).expect("loop thread started");
    Loop { addr, stop, done }
}

#[derive(Default)]
struct Seen {
    acks: Vec<(u16, u8)>,
    heartbeat: Option<apm::HEARTBEAT_DATA>,
    local: Option<apm::LOCAL_POSITION_NED_DATA>,
    texts: Vec<String>,
    frames: usize,
    bad_bytes: usize,
}

struct Client {
    sock: UdpSocket,
    to: SocketAddr,
    seq: u8,
    seen: Seen,
}

impl Client {
    fn new(to: SocketAddr) -> Client {
        let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
        sock.set_nonblocking(true).unwrap();
        Client { sock, to, seq: 0, seen: Seen::default() }
    }

    fn frame(&mut self, m: &MavMessage) -> Vec<u8> {
        let mut b = Vec::new();
        mavlink::write_versioned_msg(&mut b, MavlinkVersion::V2, MavHeader { sequence: self.seq, ..GCS }, m).unwrap();
        self.seq = self.seq.wrapping_add(1);
        b
    }

    fn send(&mut self, m: &MavMessage) {
        let b = self.frame(m);
        self.sock.send_to(&b, self.to).unwrap();
    }

    fn raw(&self, bytes: &[u8]) {
        self.sock.send_to(bytes, self.to).unwrap();
    }

    /// Every kind of garbage the link must shrug off.
    fn garbage(&mut self, round: u32) {
        let mut x = 0x1234_5678u32.wrapping_add(round.wrapping_mul(0x9E37_79B9));
        let random: Vec<u8> = (0..97)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 17;
                x ^= x << 5;
                (x >> 24) as u8
            })
            .collect();
        self.raw(&random);
        self.raw(&[0xFD]);
        let hb = self.frame(&heartbeat());
        self.raw(&hb[..hb.len() - 4]);
        let mut bad = hb.clone();
        bad[12] ^= 0x55;
        self.raw(&bad);
    }

    fn pump(&mut self) {
        let mut buf = [0u8; 2048];
        while let Ok((n, _)) = self.sock.recv_from(&mut buf) {
            let d = decode_datagram(&buf[..n]);
            self.seen.bad_bytes += d.bad_bytes;
            for f in d.frames {
                self.seen.frames += 1;
                if let Some(a) = parse_command_ack(&f) {
                    self.seen.acks.push(a);
                    continue;
                }
                match parse_frame(&f) {
                    Ok(MavMessage::HEARTBEAT(h)) => self.seen.heartbeat = Some(h),
                    Ok(MavMessage::LOCAL_POSITION_NED(l)) => self.seen.local = Some(l),
                    Ok(MavMessage::STATUSTEXT(t)) => self.seen.texts.push(t.text.to_str().unwrap_or("").to_string()),
                    _ => {}
                }
            }
        }
    }

    /// Pump until `f` holds or `timeout_s` passes.
    fn until(&mut self, timeout_s: f64, what: &str, mut f: impl FnMut(&Seen) -> bool) {
        let end = Instant::now() + Duration::from_secs_f64(timeout_s);
        loop {
            self.pump();
            if f(&self.seen) {
                return;
            }
            assert!(Instant::now() < end, "timed out waiting for {what}");
            thread::sleep(Duration::from_millis(5));
        }
    }

    fn ack(&mut self, command: u16, what: &str) -> u8 {
        let mut r = None;
        self.until(2.0, what, |s| {
            r = s.acks.iter().rev().find(|a| a.0 == command).map(|a| a.1);
            r.is_some()
        });
        self.seen.acks.clear();
        r.unwrap_or(255)
    }
}

fn heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA {
        mavtype: apm::MavType::MAV_TYPE_GCS,
        autopilot: apm::MavAutopilot::MAV_AUTOPILOT_INVALID,
        mavlink_version: 3,
        ..Default::default()
    })
}

fn command(command: MavCmd, p: [f32; 7]) -> MavMessage {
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

fn velocity_ned(vx: f32, vy: f32, vz: f32) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(apm::SET_POSITION_TARGET_LOCAL_NED_DATA {
        vx,
        vy,
        vz,
        type_mask: PositionTargetTypemask::from_bits_retain(0x5C7),
        target_system: 1,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        ..Default::default()
    })
}

#[test]
#[allow(deprecated)] // SET_MODE: what MAVROS and ArduPilot still speak
fn guided_takeoff_velocity_timeout_over_udp_with_garbage() {
    let t0 = Instant::now();
    let sim = start_loop();
    let mut c = Client::new(sim.addr);

    // The link answers whoever speaks: heartbeat in, HEARTBEAT out (ArduCopter, STABILIZE).
    c.garbage(0);
    c.send(&heartbeat());
    c.until(3.0, "HEARTBEAT", |s| s.heartbeat.is_some());
    let hb = c.seen.heartbeat.clone().unwrap();
    assert_eq!(hb.autopilot, apm::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA);
    assert_eq!(hb.custom_mode, 0);
    assert_eq!(c.seen.bad_bytes, 0, "the sim sends only valid frames");

    // GUIDED via the SET_MODE message: acked with command = 11, the message id.
    c.garbage(1);
    c.send(&MavMessage::SET_MODE(apm::SET_MODE_DATA { custom_mode: 4, target_system: 1, base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED }));
    assert_eq!(c.ack(11, "SET_MODE ack (11)"), MavResult::MAV_RESULT_ACCEPTED as u8);
    c.until(2.0, "GUIDED heartbeat", |s| s.heartbeat.as_ref().is_some_and(|h| h.custom_mode == 4));

    // A command for another system is ignored (no ack); one the dialect lacks is UNSUPPORTED.
    let mut other = command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0., 0., 0., 0., 0., 0.]);
    if let MavMessage::COMMAND_LONG(ref mut cl) = other {
        cl.target_system = 42;
    }
    c.send(&other);
    let mut unknown = c.frame(&command(MavCmd::MAV_CMD_NAV_WAYPOINT, [0.; 7]));
    // patch the command field (payload offset 28 in a v2 frame = byte 38) to 60000 and fix the CRC
    unknown[38..40].copy_from_slice(&60_000u16.to_le_bytes());
    let n = unknown.len();
    let crc = mavlink::calculate_crc(&unknown[1..n - 2], 152); // COMMAND_LONG CRC_EXTRA
    unknown[n - 2..].copy_from_slice(&crc.to_le_bytes());
    c.raw(&unknown);
    assert_eq!(c.ack(60_000, "UNSUPPORTED for an unknown command"), MavResult::MAV_RESULT_UNSUPPORTED as u8);

    // Arm, take off to 5 m.
    c.send(&command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0., 0., 0., 0., 0., 0.]));
    assert_eq!(c.ack(400, "arm ack"), MavResult::MAV_RESULT_ACCEPTED as u8);
    c.garbage(2);
    c.send(&command(MavCmd::MAV_CMD_NAV_TAKEOFF, [0., 0., 0., 0., 0., 0., 5.0]));
    assert_eq!(c.ack(22, "takeoff ack"), MavResult::MAV_RESULT_ACCEPTED as u8);
    c.until(10.0, "takeoff complete", |s| s.texts.iter().any(|t| t.starts_with("SIM: takeoff complete")));
    c.until(2.0, "at 5 m", |s| s.local.as_ref().is_some_and(|l| (l.z + 5.0).abs() < 0.2));
    assert!(c.seen.texts.iter().any(|t| t == "Arming motors"));
    let start = c.seen.local.clone().unwrap();

    // Stream velocity setpoints (MAVROS style: 0x5C7, LOCAL_NED) north 1 m/s at 20 Hz for 3 s,
    // garbage in between.
    let stream_end = Instant::now() + Duration::from_secs(3);
    let mut sent = 0u32;
    while Instant::now() < stream_end {
        c.send(&velocity_ned(1.0, 0.0, 0.0));
        sent += 1;
        if sent.is_multiple_of(5) {
            c.garbage(sent);
        }
        c.pump();
        thread::sleep(Duration::from_millis(50));
    }
    c.until(1.0, "fresh position", |_| true);
    let moving = c.seen.local.clone().unwrap();
    assert!((moving.vx - 1.0).abs() < 0.1 && moving.vy.abs() < 0.1 && moving.vz.abs() < 0.1, "north at 1 m/s: {moving:?}");
    assert!(moving.x - start.x > 1.5, "moved north: {} → {}", start.x, moving.x);
    assert!((moving.z + 5.0).abs() < 0.2);

    // Stop streaming: GUID_TIMEOUT (3 s) later the velocity is zeroed.
    let stopped_at = Instant::now();
    thread::sleep(Duration::from_millis(2000));
    c.pump();
    assert!(c.seen.local.as_ref().unwrap().vx > 0.8, "still going before the timeout: {:?}", c.seen.local);
    c.until(3.0, "guided timeout", |s| s.texts.iter().any(|t| t.contains("guided velocity timeout")));
    assert!(stopped_at.elapsed() > Duration::from_millis(2900));
    // the velocity loop's I term learned the drag of 1 m/s and unlearns it over a few seconds
    c.until(6.0, "stopped", |s| s.local.as_ref().is_some_and(|l| l.vx.abs() < 0.05));
    assert_eq!(c.seen.bad_bytes, 0);

    sim.stop.store(true, Ordering::Relaxed);
    let (link, ap) = sim.done.recv_timeout(Duration::from_secs(5)).expect("loop thread ended");
    // every setpoint arrived and was applied, despite the garbage
    assert_eq!(ap.setpoints_applied, sent as u64, "{ap:?}");
    assert_eq!(ap.rejected_setpoints, 0);
    assert_eq!(ap.ignored_wrong_target, 1);
    assert_eq!(ap.guided_timeouts, 1);
    let garbage_rounds = 3 + sent / 5;
    assert!(link.bad_datagrams >= 4 * garbage_rounds as u64, "{link:?}");
    assert_eq!(link.rx_unknown_commands, 1);
    assert!(link.rx_frames >= sent as u64 + 6);
    assert!(t0.elapsed() < Duration::from_secs(25), "took {:?}", t0.elapsed());
}
