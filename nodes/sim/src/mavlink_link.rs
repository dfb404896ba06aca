//! The simulator's MAVLink UDP endpoint, on the loopback interface only.
//!
//! | concern | behaviour |
//! |---|---|
//! | socket | one non-blocking UDP socket bound to a 127.0.0.0/8 address ([`MavlinkLink::bind`] refuses anything else) |
//! | receive | every datagram is decoded **on its own** ([`decode_datagram`]): a datagram may hold several frames; garbage, a lone start byte, a truncated frame, a bad CRC or an unknown message id cost only their own bytes (counted) and never stall the frames after them — unlike mavlink 0.21's stream reader, which keeps a partial frame buffered across reads (DESIGN §4) |
//! | peers | every loopback address a valid frame came from (up to 8, most recent first), plus an optional fixed remote ([`MavlinkLink::set_remote`], like `udpout`); datagrams from other addresses are dropped |
//! | send | to all peers; nothing (counted) before anyone has spoken and without a remote |
//! | version | [`VersionPolicy::V2`] always MAVLink 2; [`VersionPolicy::V1UntilV2Heard`] MAVLink 1 until a valid MAVLink 2 frame arrives (PX4). MAVLink 1 cannot carry message ids > 255: such messages are skipped (counted) |
//! | sequence | one counter for everything this link sends, +1 per frame |
//! | COMMAND_ACK | framed by hand ([`encode_command_ack`]) because its command may be a message id (11) that mavlink 0.21's `MavCmd` cannot hold |
//! | unknown commands | a CRC-valid COMMAND_LONG / COMMAND_INT whose command the dialect lacks is queued for [`MavlinkLink::take_unknown_commands`] so the autopilot can answer UNSUPPORTED |
//! | signing | signed MAVLink 2 frames are accepted without checking the signature (no SETUP_SIGNING here) |
//! | logging | warnings at most every 5 s per kind, with the count suppressed in between |

use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use mavlink::dialects::ardupilotmega::{MavMessage, MavResult};
use mavlink::{calculate_crc, MavHeader, MavlinkVersion, Message};

use crate::autopilot::{Autopilot, Outgoing, UnknownCommand, VersionPolicy};
use crate::vehicle::Vehicle;

/// MAVLink 1 start-of-frame marker.
const STX_V1: u8 = 0xFE;
/// MAVLink 2 start-of-frame marker.
const STX_V2: u8 = 0xFD;
/// MAVLink 2 incompatibility flag: the frame carries a 13-byte signature.
const IFLAG_SIGNED: u8 = 0x01;
const SIGNATURE_LEN: usize = 13;
const V1_OVERHEAD: usize = 8;
const V2_OVERHEAD: usize = 12;
/// COMMAND_ACK, COMMAND_LONG and COMMAND_INT message ids and CRC_EXTRA bytes (common.xml).
const MSG_COMMAND_ACK: u32 = 77;
const CRC_EXTRA_COMMAND_ACK: u8 = 143;
const MSG_COMMAND_LONG: u32 = 76;
const MSG_COMMAND_INT: u32 = 75;
/// How many peers are remembered (a GCS, a companion, a test client or two).
const MAX_PEERS: usize = 8;
/// The largest UDP payload.
const MAX_DATAGRAM: usize = 65_536;
/// Datagrams read per `recv` call at most, so one flood cannot starve the simulation loop.
const MAX_DATAGRAMS_PER_RECV: usize = 1000;
/// Minimum time between two warnings of one kind.
const LOG_EVERY: Duration = Duration::from_secs(5);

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

/// One CRC-valid frame cut out of a datagram.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawFrame {
    pub version: MavlinkVersion,
    pub header: MavHeader,
    pub msg_id: u32,
    /// As on the wire (MAVLink 2 payloads may be truncated: missing trailing bytes are zero).
    pub payload: Vec<u8>,
    pub signed: bool,
}

#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Decoded {
    pub frames: Vec<RawFrame>,
    /// Bytes that were not part of a valid frame.
    pub bad_bytes: usize,
}

/// Cut every CRC-valid MAVLink 1/2 frame out of one datagram. A candidate that fails (unknown
/// flags, runs past the end, unknown message id, bad CRC) costs one byte: the scan resumes at the
/// next byte, so a frame hidden behind garbage or a truncated frame is still found.
pub fn decode_datagram(bytes: &[u8]) -> Decoded {
    let mut out = Decoded::default();
    let mut i = 0;
    while i < bytes.len() {
        match try_frame(&bytes[i..]) {
            Some((frame, len)) => {
                out.frames.push(frame);
                i += len;
            }
            None => {
                out.bad_bytes += 1;
                i += 1;
            }
        }
    }
    out
}

/// A frame starting at `b[0]`, and its length.
fn try_frame(b: &[u8]) -> Option<(RawFrame, usize)> {
    match *b.first()? {
        STX_V1 => {
            let n = *b.get(1)? as usize;
            let len = V1_OVERHEAD + n;
            let f = b.get(..len)?;
            let msg_id = f[5] as u32;
            check_crc(&f[1..6 + n], msg_id, &f[6 + n..8 + n])?;
            let header = MavHeader { sequence: f[2], system_id: f[3] as u32, component_id: f[4] };
            Some((RawFrame { version: MavlinkVersion::V1, header, msg_id, payload: f[6..6 + n].to_vec(), signed: false }, len))
        }
        STX_V2 => {
            let n = *b.get(1)? as usize;
            let iflags = *b.get(2)?;
            if iflags & !IFLAG_SIGNED != 0 {
                return None;
            }
            let signed = iflags & IFLAG_SIGNED != 0;
            let len = V2_OVERHEAD + n + if signed { SIGNATURE_LEN } else { 0 };
            let f = b.get(..len)?;
            let msg_id = u32::from_le_bytes([f[7], f[8], f[9], 0]);
            check_crc(&f[1..10 + n], msg_id, &f[10 + n..12 + n])?;
            let header = MavHeader { sequence: f[4], system_id: f[5] as u32, component_id: f[6] };
            Some((RawFrame { version: MavlinkVersion::V2, header, msg_id, payload: f[10..10 + n].to_vec(), signed }, len))
        }
        _ => None,
    }
}

fn check_crc(covered: &[u8], msg_id: u32, crc_bytes: &[u8]) -> Option<()> {
    // Unknown ids have no CRC_EXTRA; the crate returns 0 for them, and checking with it would
    // accept a frame we cannot parse anyway, so they fail here like garbage.
    MavMessage::default_message_from_id(msg_id)?;
    let expected = u16::from_le_bytes([crc_bytes[0], crc_bytes[1]]);
    (calculate_crc(covered, MavMessage::extra_crc(msg_id)) == expected).then_some(())
}

/// Parse a frame into the dialect's message.
pub fn parse_frame(f: &RawFrame) -> Result<MavMessage, mavlink::error::ParserError> {
    MavMessage::parse(f.version, f.msg_id, &f.payload)
}

/// Zero-extend a (possibly truncated MAVLink 2) payload to `n` bytes.
fn padded(payload: &[u8], n: usize) -> Vec<u8> {
    let mut p = payload.to_vec();
    p.resize(n.max(p.len()), 0);
    p
}

/// COMMAND_ACK decoded by hand: (command, result), whatever the command value. This is how a
/// client reads ArduPilot's SET_MODE ack (command 11), which `parse_frame` rejects.
pub fn parse_command_ack(f: &RawFrame) -> Option<(u16, u8)> {
    if f.msg_id != MSG_COMMAND_ACK {
        return None;
    }
    let p = padded(&f.payload, 3);
    Some((u16::from_le_bytes([p[0], p[1]]), p[2]))
}

/// COMMAND_LONG / COMMAND_INT decoded by hand, for commands the dialect lacks.
pub fn parse_unknown_command(f: &RawFrame) -> Option<UnknownCommand> {
    // COMMAND_LONG: 7 f32 params, u16 command @28, target_system @30, target_component @31.
    // COMMAND_INT: 4 f32 params, i32 x, i32 y, f32 z, u16 command @28, target_system @30, target_component @31.
    if f.msg_id != MSG_COMMAND_LONG && f.msg_id != MSG_COMMAND_INT {
        return None;
    }
    let p = padded(&f.payload, 32);
    Some(UnknownCommand { command: u16::from_le_bytes([p[28], p[29]]), target_system: p[30], target_component: p[31] })
}

/// Frame a payload by hand (MAVLink 2 payloads are truncated of trailing zeros, keeping one byte).
fn frame(version: MavlinkVersion, header: MavHeader, msg_id: u32, payload: &[u8], crc_extra: u8) -> Vec<u8> {
    let mut out = Vec::with_capacity(V2_OVERHEAD + payload.len());
    match version {
        MavlinkVersion::V1 => {
            out.extend_from_slice(&[STX_V1, payload.len() as u8, header.sequence, header.system_id as u8, header.component_id, msg_id as u8]);
            out.extend_from_slice(payload);
        }
        MavlinkVersion::V2 => {
            let mut n = payload.len();
            while n > 1 && payload[n - 1] == 0 {
                n -= 1;
            }
            let id = msg_id.to_le_bytes();
            out.extend_from_slice(&[STX_V2, n as u8, 0, 0, header.sequence, header.system_id as u8, header.component_id, id[0], id[1], id[2]]);
            out.extend_from_slice(&payload[..n]);
        }
    }
    let crc = calculate_crc(&out[1..], crc_extra);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

/// COMMAND_ACK framed by hand: `command` may be any u16 (ArduPilot's SET_MODE ack uses 11).
/// Only the base fields (command, result) are sent: the crate is built without MAVLink 2
/// extensions, and ArduPilot fills the extension fields with zeros here anyway.
pub fn encode_command_ack(version: MavlinkVersion, header: MavHeader, command: u16, result: MavResult) -> Vec<u8> {
    let c = command.to_le_bytes();
    frame(version, header, MSG_COMMAND_ACK, &[c[0], c[1], result as u8], CRC_EXTRA_COMMAND_ACK)
}

#[derive(Debug, thiserror::Error)]
pub enum EncodeError {
    #[error("message {0} cannot be sent in MAVLink 1 (id > 255)")]
    NotInV1(u32),
    #[error("cannot encode message {id}: {reason}")]
    Other { id: u32, reason: String },
}

/// One frame for `out`.
pub fn encode(version: MavlinkVersion, header: MavHeader, out: &Outgoing) -> Result<Vec<u8>, EncodeError> {
    match out {
        Outgoing::CommandAck { command, result } => Ok(encode_command_ack(version, header, *command, *result)),
        Outgoing::Message(m) => {
            let id = m.message_id();
            if version == MavlinkVersion::V1 && id > 255 {
                return Err(EncodeError::NotInV1(id));
            }
            let mut buf = Vec::with_capacity(280);
            mavlink::write_versioned_msg(&mut buf, version, header, m).map_err(|e| EncodeError::Other { id, reason: e.to_string() })?;
            Ok(buf)
        }
    }
}

/// A warning that is printed at most every [`LOG_EVERY`].
#[derive(Debug, Default)]
struct Limited {
    last: Option<Instant>,
    suppressed: u64,
}

impl Limited {
    /// `Some(n)` when it is time to log again (n = how many were suppressed since).
    fn ready(&mut self) -> Option<u64> {
        let now = Instant::now();
        if self.last.is_some_and(|t| now.duration_since(t) < LOG_EVERY) {
            self.suppressed += 1;
            return None;
        }
        self.last = Some(now);
        Some(std::mem::take(&mut self.suppressed))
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
        match self.policy {
            VersionPolicy::V2 => MavlinkVersion::V2,
            VersionPolicy::V1UntilV2Heard if self.heard_v2 => MavlinkVersion::V2,
            VersionPolicy::V1UntilV2Heard => MavlinkVersion::V1,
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

    /// Everything that has arrived, decoded datagram by datagram. Never blocks.
    pub fn recv(&mut self) -> Vec<(MavHeader, MavMessage, MavlinkVersion)> {
        let mut out = Vec::new();
        for _ in 0..MAX_DATAGRAMS_PER_RECV {
            let (n, from) = match self.sock.recv_from(&mut self.buf) {
                Ok(r) => r,
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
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
    use mavlink::dialects::ardupilotmega::{self as apm, MavCmd};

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
    fn hand_framed_ack_matches_the_crate() {
        for v in [MavlinkVersion::V1, MavlinkVersion::V2] {
            for result in [MavResult::MAV_RESULT_ACCEPTED, MavResult::MAV_RESULT_FAILED] {
                let m = MavMessage::COMMAND_ACK(apm::COMMAND_ACK_DATA { command: MavCmd::MAV_CMD_DO_SET_MODE, result });
                assert_eq!(encode_command_ack(v, H, 176, result), bytes(v, &m), "{v:?} {result:?}");
            }
        }
        // command 11 decodes by hand (the crate refuses it), both versions
        for v in [MavlinkVersion::V1, MavlinkVersion::V2] {
            let b = encode_command_ack(v, H, 11, MavResult::MAV_RESULT_ACCEPTED);
            let d = decode_datagram(&b);
            assert_eq!(d.bad_bytes, 0);
            assert_eq!(d.frames.len(), 1);
            assert!(parse_frame(&d.frames[0]).is_err(), "MavCmd has no 11");
            assert_eq!(parse_command_ack(&d.frames[0]), Some((11, 0)));
            assert_eq!(d.frames[0].header, H);
        }
    }

    #[test]
    fn several_frames_and_garbage_in_one_datagram() {
        let hb2 = bytes(MavlinkVersion::V2, &heartbeat());
        let hb1 = bytes(MavlinkVersion::V1, &heartbeat());
        let mut bad_crc = hb2.clone();
        let last = bad_crc.len() - 1;
        bad_crc[last] ^= 0xFF;
        let truncated = &hb2[..hb2.len() - 3];
        let mut d = vec![0x00, 0x13, 0xFD]; // garbage and a bogus start byte
        d.extend_from_slice(&hb2);
        d.extend_from_slice(truncated); // a truncated frame before a good one
        d.extend_from_slice(&hb1);
        d.extend_from_slice(&bad_crc);
        d.extend_from_slice(&hb2);
        d.push(0xFE); // a lone start byte at the end
        let dec = decode_datagram(&d);
        assert_eq!(dec.frames.len(), 3, "{dec:?}");
        assert_eq!(dec.frames.iter().map(|f| f.version).collect::<Vec<_>>(), [MavlinkVersion::V2, MavlinkVersion::V1, MavlinkVersion::V2]);
        assert_eq!(dec.bad_bytes, 3 + truncated.len() + bad_crc.len() + 1);
        for f in &dec.frames {
            assert_eq!(parse_frame(f).unwrap(), heartbeat());
        }
        assert_eq!(decode_datagram(&[0xFD]).bad_bytes, 1);
        assert_eq!(decode_datagram(&[]).frames.len(), 0);
        // unknown message id with a "valid" CRC over extra 0 is still rejected
        let unknown = frame(MavlinkVersion::V2, H, 0x00FF_FFF0, &[1, 2, 3], 0);
        assert_eq!(decode_datagram(&unknown).frames.len(), 0);
    }

    #[test]
    fn signed_and_unknown_flag_frames() {
        let mut s = bytes(MavlinkVersion::V2, &heartbeat());
        s[2] = IFLAG_SIGNED;
        // the CRC covers the flags: recompute, then append a (not checked) signature
        let n = s.len();
        let crc = calculate_crc(&s[1..n - 2], MavMessage::extra_crc(0));
        s[n - 2..].copy_from_slice(&crc.to_le_bytes());
        s.extend_from_slice(&[0u8; SIGNATURE_LEN]);
        let d = decode_datagram(&s);
        assert_eq!((d.frames.len(), d.bad_bytes), (1, 0));
        assert!(d.frames[0].signed);
        s[2] = 0x04;
        assert_eq!(decode_datagram(&s).frames.len(), 0);
    }

    #[test]
    fn unknown_command_by_hand() {
        let mut payload = vec![0u8; 33];
        payload[28..30].copy_from_slice(&60_000u16.to_le_bytes());
        payload[30] = 1;
        payload[31] = 1;
        let b = frame(MavlinkVersion::V2, H, MSG_COMMAND_LONG, &payload, MavMessage::extra_crc(MSG_COMMAND_LONG));
        let d = decode_datagram(&b);
        assert_eq!(d.frames.len(), 1);
        assert!(parse_frame(&d.frames[0]).is_err());
        assert_eq!(parse_unknown_command(&d.frames[0]), Some(UnknownCommand { command: 60_000, target_system: 1, target_component: 1 }));
    }

    #[test]
    #[allow(deprecated)] // MOUNT_ORIENTATION: what ArduPilot still sends
    fn loopback_only_and_versions() {
        assert!(matches!(MavlinkLink::bind("0.0.0.0:0".parse().unwrap()), Err(LinkError::NotLoopback(_))));
        let mut link = MavlinkLink::bind("127.0.0.1:0".parse().unwrap()).unwrap();
        assert!(link.set_remote("10.1.2.3:14550".parse().unwrap()).is_err());
        assert_eq!(link.tx_version(), MavlinkVersion::V2);
        link.set_version_policy(VersionPolicy::V1UntilV2Heard);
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
