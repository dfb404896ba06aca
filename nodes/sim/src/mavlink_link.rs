//! The simulator's MAVLink UDP endpoint, on the loopback interface only.
//!
//! | concern | behaviour |
//! |---|---|
//! | socket | one non-blocking UDP socket bound to a 127.0.0.0/8 address ([`MavlinkLink::bind`] refuses anything else) |
//! | receive | every datagram is decoded **on its own** ([`decode_datagram`]): a datagram may hold several frames; garbage, a lone start byte, a truncated frame, a bad CRC or an unknown message id cost only their own bytes (counted) and never stall the frames after them — unlike mavlink 0.21's stream reader, which keeps a partial frame buffered across reads (DESIGN §4) |
//! | peers | every loopback address a valid frame came from (up to 8, most recent first), plus an optional fixed remote ([`MavlinkLink::set_remote`], like `udpout`); datagrams from other addresses are dropped |
//! | send | to all peers; nothing (counted) before anyone has spoken and without a remote |
//! | version | [`VersionPolicy::V2`] always MAVLink 2; [`VersionPolicy::Auto`] MAVLink 1 until a valid MAVLink 2 frame arrives (PX4); [`VersionPolicy::V1`] always MAVLink 1. MAVLink 1 cannot carry message ids > 255: such messages are skipped (counted) |
//! | sequence | one counter for everything this link sends, +1 per frame |
//! | COMMAND_ACK | framed by hand ([`encode_command_ack`]) because its command may be a message id (11) that mavlink 0.21's `MavCmd` cannot hold |
//! | unknown commands | a CRC-valid COMMAND_LONG / COMMAND_INT whose command the dialect lacks is queued for [`MavlinkLink::take_unknown_commands`] so the autopilot can answer UNSUPPORTED |
//! | signing | signed MAVLink 2 frames are accepted without checking the signature (no SETUP_SIGNING here) |
//! | logging | warnings at most every 5 s per kind, with the count suppressed in between |

use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use std::os::fd::{AsRawFd, RawFd};

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{MavHeader, MavlinkVersion};
use mavlink_wire::frame::parse_command_fields;
pub use mavlink_wire::frame::{decode_datagram, encode_command_ack, encode_message, parse_command_ack, parse_frame, Decoded, EncodeError, RawFrame};
use mavlink_wire::modes::VersionPolicy;
use mavlink_wire::ratelimit::Limited;

use crate::autopilot::{Autopilot, Outgoing, UnknownCommand};
use crate::vehicle::Vehicle;

/// How many peers are remembered (a GCS, a companion, a test client or two).
const MAX_PEERS: usize = 8;
/// The largest UDP payload.
const MAX_DATAGRAM: usize = 65_536;
/// Datagrams read per `recv` call at most, so one flood cannot starve the simulation loop.
const MAX_DATAGRAMS_PER_RECV: usize = 1000;

#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    #[error("{0} is not a loopback address: the simulator's MAVLink link talks to 127.0.0.0/8 only")]
    NotLoopback(SocketAddr),
    #[error("cannot bind MAVLink UDP {addr}: {source}")]
    Bind { addr: SocketAddr, source: std::io::Error },
    #[error("MAVLink UDP socket: {0}")]
    Io(#[from] std::io::Error),
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkCounters {
    pub rx_datagrams: u64,
    pub rx_bytes: u64,
    /// CRC-valid frames.
    pub rx_frames: u64,
    pub rx_v1_frames: u64,
    pub rx_v2_frames: u64,
    /// Datagrams with at least one byte that was not part of a valid frame.
    pub bad_datagrams: u64,
    /// Bytes that were not part of a valid frame.
    pub bad_bytes: u64,
    /// CRC-valid frames the dialect could not parse (e.g. an enum value it lacks).
    pub rx_unparsed: u64,
    /// ...of which COMMAND_LONG / COMMAND_INT with an unknown command, queued.
    pub rx_unknown_commands: u64,
    /// Datagrams from a non-loopback address (dropped).
    pub rx_foreign: u64,
    pub tx_frames: u64,
    pub tx_datagrams: u64,
    pub tx_bytes: u64,
    /// Messages not sent because nobody has spoken yet and no remote is set.
    pub tx_no_peer: u64,
    /// Messages not sent because MAVLink 1 cannot carry them (id > 255).
    pub tx_skipped_v1: u64,
    pub tx_errors: u64,
}

/// COMMAND_LONG / COMMAND_INT decoded by hand, for commands the dialect lacks.
pub fn parse_unknown_command(f: &RawFrame) -> Option<UnknownCommand> {
    parse_command_fields(f)
}

/// One frame for `out`.
pub fn encode(version: MavlinkVersion, header: MavHeader, out: &Outgoing) -> Result<Vec<u8>, EncodeError> {
    match out {
        Outgoing::CommandAck { command, result } => encode_command_ack(version, header, *command, *result, None),
        Outgoing::Message(m) => encode_message(version, header, m, None),
    }
}

#[derive(Debug, Default)]
struct Logs {
    bad: Limited,
    unparsed: Limited,
    foreign: Limited,
    rx_error: Limited,
    tx_error: Limited,
    no_peer: Limited,
    v1: Limited,
}

#[derive(Debug)]
pub struct MavlinkLink {
    sock: UdpSocket,
    local: SocketAddr,
    peers: Vec<SocketAddr>,
    remote: Option<SocketAddr>,
    policy: VersionPolicy,
    heard_v2: bool,
    seq: u8,
    counters: LinkCounters,
    unknown: Vec<(MavHeader, UnknownCommand)>,
    buf: Vec<u8>,
    logs: Logs,
    backlog: bool,
}

fn loopback(addr: &SocketAddr) -> Result<(), LinkError> {
    if addr.ip().is_loopback() {
        Ok(())
    } else {
        Err(LinkError::NotLoopback(*addr))
    }
}

impl MavlinkLink {
    /// Bind a non-blocking UDP socket (port 0 picks a free one: see [`Self::local_addr`]).
    pub fn bind(addr: SocketAddr) -> Result<MavlinkLink, LinkError> {
        loopback(&addr)?;
        let sock = UdpSocket::bind(addr).map_err(|source| LinkError::Bind { addr, source })?;
        sock.set_nonblocking(true)?;
        let local = sock.local_addr()?;
        Ok(MavlinkLink {
            sock,
            local,
            peers: Vec::new(),
            remote: None,
            policy: VersionPolicy::V2,
            heard_v2: false,
            seq: 0,
            counters: LinkCounters::default(),
            unknown: Vec::new(),
            buf: vec![0; MAX_DATAGRAM],
            logs: Logs::default(),
            backlog: false,
        })
    }

    pub fn local_addr(&self) -> SocketAddr {
        self.local
    }

    /// Always send to this address too (like `udpout:`), before anyone has spoken.
    pub fn set_remote(&mut self, addr: SocketAddr) -> Result<(), LinkError> {
        loopback(&addr)?;
        self.remote = Some(addr);
        Ok(())
    }

    pub fn set_version_policy(&mut self, policy: VersionPolicy) {
        self.policy = policy;
    }

    /// The version the next frame goes out in.
    pub fn tx_version(&self) -> MavlinkVersion {
        if self.policy.sends_v2(self.heard_v2) {
            MavlinkVersion::V2
        } else {
            MavlinkVersion::V1
        }
    }

    /// Whether a valid MAVLink 2 frame has been received.
    pub fn heard_v2(&self) -> bool {
        self.heard_v2
    }

    pub fn counters(&self) -> &LinkCounters {
        &self.counters
    }

    /// Where messages go: the remote, then the peers heard from, most recent first.
    pub fn destinations(&self) -> Vec<SocketAddr> {
        let mut d: Vec<SocketAddr> = self.remote.into_iter().collect();
        for p in &self.peers {
            if !d.contains(p) {
                d.push(*p);
            }
        }
        d
    }

    /// COMMAND_LONG / COMMAND_INT frames whose command the dialect lacks, since the last call.
    pub fn take_unknown_commands(&mut self) -> Vec<(MavHeader, UnknownCommand)> {
        std::mem::take(&mut self.unknown)
    }

    /// The socket, to wait on for [`MavlinkLink::recv`].
    pub fn fd(&self) -> RawFd {
        self.sock.as_raw_fd()
    }

    /// True when the last [`MavlinkLink::recv`] stopped at its read limit with data perhaps left.
    pub fn backlog(&self) -> bool {
        self.backlog
    }

    /// Everything that has arrived, decoded datagram by datagram. Never blocks.
    pub fn recv(&mut self) -> Vec<(MavHeader, MavMessage, MavlinkVersion)> {
        let mut out = Vec::new();
        self.backlog = true;
        for _ in 0..MAX_DATAGRAMS_PER_RECV {
            let (n, from) = match self.sock.recv_from(&mut self.buf) {
                Ok(r) => r,
                Err(e) if e.kind() == ErrorKind::WouldBlock => {
                    self.backlog = false;
                    break;
                }
                // An ICMP "port unreachable" for an earlier send: a peer went away.
                Err(e) if matches!(e.kind(), ErrorKind::ConnectionRefused | ErrorKind::ConnectionReset | ErrorKind::Interrupted) => continue,
                Err(e) => {
                    if let Some(n) = self.logs.rx_error.ready() {
                        log::warn!("mavlink link {}: receive failed: {e} ({n} more suppressed)", self.local);
                    }
                    break;
                }
            };
            self.counters.rx_datagrams += 1;
            self.counters.rx_bytes += n as u64;
            if !from.ip().is_loopback() {
                self.counters.rx_foreign += 1;
                if let Some(k) = self.logs.foreign.ready() {
                    log::warn!("mavlink link {}: dropped a datagram from non-loopback {from} ({k} more suppressed)", self.local);
                }
                continue;
            }
            let decoded = decode_datagram(&self.buf[..n]);
            if decoded.bad_bytes > 0 {
                self.counters.bad_datagrams += 1;
                self.counters.bad_bytes += decoded.bad_bytes as u64;
                if let Some(k) = self.logs.bad.ready() {
                    log::warn!(
                        "mavlink link {}: {} of {n} bytes from {from} were not valid MAVLink ({k} more such datagrams suppressed)",
                        self.local,
                        decoded.bad_bytes
                    );
                }
            }
            if !decoded.frames.is_empty() {
                self.note_peer(from);
            }
            for f in decoded.frames {
                self.counters.rx_frames += 1;
                match f.version {
                    MavlinkVersion::V1 => self.counters.rx_v1_frames += 1,
                    MavlinkVersion::V2 => {
                        self.counters.rx_v2_frames += 1;
                        self.heard_v2 = true;
                    }
                }
                match parse_frame(&f) {
                    Ok(m) => out.push((f.header, m, f.version)),
                    Err(e) => {
                        self.counters.rx_unparsed += 1;
                        if let Some(c) = parse_unknown_command(&f) {
                            self.counters.rx_unknown_commands += 1;
                            self.unknown.push((f.header, c));
                        }
                        if let Some(k) = self.logs.unparsed.ready() {
                            log::warn!("mavlink link {}: message {} from {from} not parsed: {e} ({k} more suppressed)", self.local, f.msg_id);
                        }
                    }
                }
            }
        }
        out
    }

    fn note_peer(&mut self, from: SocketAddr) {
        if self.peers.first() == Some(&from) {
            return;
        }
        self.peers.retain(|p| *p != from);
        self.peers.insert(0, from);
        self.peers.truncate(MAX_PEERS);
    }

    /// Send one message to every destination, with `header`'s ids and the link's sequence
    /// number. Returns the number of datagrams sent.
    pub fn send(&mut self, header: MavHeader, out: &Outgoing) -> usize {
        let dest = self.destinations();
        if dest.is_empty() {
            self.counters.tx_no_peer += 1;
            if let Some(k) = self.logs.no_peer.ready() {
                log::debug!("mavlink link {}: nobody to send to yet ({k} more suppressed)", self.local);
            }
            return 0;
        }
        let version = self.tx_version();
        let header = MavHeader { sequence: self.seq, ..header };
        let bytes = match encode(version, header, out) {
            Ok(b) => b,
            Err(EncodeError::NotInV1(id)) => {
                self.counters.tx_skipped_v1 += 1;
                if let Some(k) = self.logs.v1.ready() {
                    log::debug!("mavlink link {}: message {id} skipped on a MAVLink 1 link ({k} more suppressed)", self.local);
                }
                return 0;
            }
            Err(e) => {
                self.counters.tx_errors += 1;
                if let Some(k) = self.logs.tx_error.ready() {
                    log::warn!("mavlink link {}: {e} ({k} more suppressed)", self.local);
                }
                return 0;
            }
        };
        self.seq = self.seq.wrapping_add(1);
        self.counters.tx_frames += 1;
        let mut sent = 0;
        for d in dest {
            match self.sock.send_to(&bytes, d) {
                Ok(_) => {
                    sent += 1;
                    self.counters.tx_datagrams += 1;
                    self.counters.tx_bytes += bytes.len() as u64;
                }
                Err(e) => {
                    self.counters.tx_errors += 1;
                    if let Some(k) = self.logs.tx_error.ready() {
                        log::warn!("mavlink link {}: send to {d} failed: {e} ({k} more suppressed)", self.local);
                    }
                }
            }
        }
        sent
    }

    /// `send` for each message in order; returns the datagrams sent.
    pub fn send_all(&mut self, header: MavHeader, outs: &[Outgoing]) -> usize {
        outs.iter().map(|o| self.send(header, o)).sum()
    }

    /// One turn of a SITL loop at `now_s`: every frame that arrived goes to the autopilot and is
    /// answered, then the autopilot's periodic output (telemetry, timeouts) goes out. The caller
    /// steps the vehicle. The `mavlink_sitl` example and the UDP test run this; the node does the
    /// same through `SimCore`, whose vehicle lives in the world.
    pub fn exchange(&mut self, ap: &mut Autopilot, now_s: f64, vehicle: &mut Vehicle) {
        for (h, m, _) in self.recv() {
            let out = ap.handle(now_s, &h, &m, vehicle);
            self.send_all(ap.header(), &out);
        }
        for (h, c) in self.take_unknown_commands() {
            let out = ap.handle_unknown_command(&h, &c);
            self.send_all(ap.header(), &out);
        }
        let out = ap.tick(now_s, vehicle);
        self.send_all(ap.header(), &out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::{self as apm, MavResult};
    use mavlink_wire::frame::STX_V1;
    use mavlink_wire::frame::STX_V2;
    use std::time::{Duration, Instant};

    const H: MavHeader = MavHeader { system_id: 255, component_id: 190, sequence: 7 };

    fn heartbeat() -> MavMessage {
        MavMessage::HEARTBEAT(apm::HEARTBEAT_DATA { custom_mode: 4, mavlink_version: 3, ..Default::default() })
    }

    fn bytes(version: MavlinkVersion, m: &MavMessage) -> Vec<u8> {
        let mut b = Vec::new();
        mavlink::write_versioned_msg(&mut b, version, H, m).unwrap();
        b
    }

    #[test]
    #[allow(deprecated)] // MOUNT_ORIENTATION: what ArduPilot still sends
    fn loopback_only_and_versions() {
        assert!(matches!(MavlinkLink::bind("0.0.0.0:0".parse().unwrap()), Err(LinkError::NotLoopback(_))));
        let mut link = MavlinkLink::bind("127.0.0.1:0".parse().unwrap()).unwrap();
        assert!(link.set_remote("10.1.2.3:14550".parse().unwrap()).is_err());
        assert_eq!(link.tx_version(), MavlinkVersion::V2);
        link.set_version_policy(VersionPolicy::Auto);
        assert_eq!(link.tx_version(), MavlinkVersion::V1);
        // nobody to send to
        assert_eq!(link.send(H, &Outgoing::Message(heartbeat())), 0);
        assert_eq!(link.counters().tx_no_peer, 1);
        let client = UdpSocket::bind("127.0.0.1:0").unwrap();
        client.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
        client.send_to(&bytes(MavlinkVersion::V1, &heartbeat()), link.local_addr()).unwrap();
        let got = wait_recv(&mut link);
        assert_eq!(got.len(), 1);
        assert_eq!(got[0].2, MavlinkVersion::V1);
        assert_eq!(link.tx_version(), MavlinkVersion::V1, "still v1: only v1 heard");
        assert_eq!(link.send(H, &Outgoing::Message(heartbeat())), 1);
        let mut buf = [0u8; 300];
        let (n, _) = client.recv_from(&mut buf).unwrap();
        assert_eq!(buf[0], STX_V1);
        // message ids > 255 cannot go out in v1
        let mount = MavMessage::MOUNT_ORIENTATION(Default::default());
        assert_eq!(link.send(H, &Outgoing::Message(mount)), 0);
        assert_eq!(link.counters().tx_skipped_v1, 1);
        // a v2 frame switches it
        client.send_to(&bytes(MavlinkVersion::V2, &heartbeat()), link.local_addr()).unwrap();
        assert_eq!(wait_recv(&mut link).len(), 1);
        assert_eq!(link.tx_version(), MavlinkVersion::V2);
        link.send(H, &Outgoing::CommandAck { command: 11, result: MavResult::MAV_RESULT_ACCEPTED });
        let (n2, _) = client.recv_from(&mut buf).unwrap();
        assert_eq!(buf[0], STX_V2);
        let d = decode_datagram(&buf[..n2]);
        assert_eq!(parse_command_ack(&d.frames[0]), Some((11, 0)));
        // sequence numbers count frames
        assert_eq!(d.frames[0].header.sequence, 1);
        assert!(n > 0);
    }

    fn wait_recv(link: &mut MavlinkLink) -> Vec<(MavHeader, MavMessage, MavlinkVersion)> {
        let end = Instant::now() + Duration::from_secs(2);
        loop {
            let r = link.recv();
            if !r.is_empty() || Instant::now() > end {
                return r;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}
