//! MAVLink 1/2 frames: scanning datagrams and streams, encoding, hand-decoded fields.
//!
//! A candidate frame that fails (unknown flags, runs past the end, unknown message id, bad CRC)
//! costs one byte: the scan resumes at the next byte, so a frame hidden behind garbage or behind
//! a truncated frame is still found.
use mavlink::dialects::ardupilotmega::{MavMessage, MavResult};
use mavlink::{calculate_crc, MavHeader, MavlinkVersion, Message};

use crate::signing::{Signer, IFLAG_SIGNED, SIGNATURE_LEN};

/// MAVLink 1 start-of-frame marker.
pub const STX_V1: u8 = 0xFE;
/// MAVLink 2 start-of-frame marker.
pub const STX_V2: u8 = 0xFD;
const V1_OVERHEAD: usize = 8;
const V2_OVERHEAD: usize = 12;
/// The longest frame: a MAVLink 2 header, 255 payload bytes, CRC and signature.
pub const MAX_FRAME_LEN: usize = V2_OVERHEAD + 255 + SIGNATURE_LEN;
/// COMMAND_INT, COMMAND_LONG and COMMAND_ACK message ids, and COMMAND_ACK's CRC_EXTRA (common.xml).
pub const MSG_COMMAND_INT: u32 = 75;
pub const MSG_COMMAND_LONG: u32 = 76;
pub const MSG_COMMAND_ACK: u32 = 77;
const CRC_EXTRA_COMMAND_ACK: u8 = 143;

/// One CRC-valid frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawFrame {
    pub version: MavlinkVersion,
    pub header: MavHeader,
    pub msg_id: u32,
    /// As on the wire (MAVLink 2 payloads may be truncated: missing trailing bytes are zero).
    pub payload: Vec<u8>,
    /// The whole frame as received, start byte through CRC and signature (for forwarding).
    pub bytes: Vec<u8>,
}

impl RawFrame {
    /// Whether it carries a signature block.
    pub fn signed(&self) -> bool {
        self.version == MavlinkVersion::V2 && self.bytes[2] & IFLAG_SIGNED != 0
    }

    /// The bytes a signature covers (start byte through CRC).
    pub fn signed_part(&self) -> &[u8] {
        if self.signed() {
            &self.bytes[..self.bytes.len() - SIGNATURE_LEN]
        } else {
            &self.bytes
        }
    }

    /// The signature block (link id, timestamp, signature), if signed.
    pub fn signature(&self) -> Option<&[u8]> {
        self.signed().then(|| &self.bytes[self.bytes.len() - SIGNATURE_LEN..])
    }
}

#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Decoded {
    pub frames: Vec<RawFrame>,
    /// Bytes that were not part of a valid frame.
    pub bad_bytes: usize,
}

/// What is at the start of a buffer.
enum Candidate {
    Frame(RawFrame, usize),
    /// Not a frame: skip one byte.
    Invalid,
    /// Could be a frame whose end has not arrived yet.
    Incomplete,
}

/// Cut every CRC-valid MAVLink 1/2 frame out of one datagram. A frame never spans datagrams.
pub fn decode_datagram(bytes: &[u8]) -> Decoded {
    let mut out = Decoded::default();
    let mut i = 0;
    while i < bytes.len() {
        match candidate(&bytes[i..]) {
            Candidate::Frame(frame, len) => {
                out.frames.push(frame);
                i += len;
            }
            Candidate::Invalid | Candidate::Incomplete => {
                out.bad_bytes += 1;
                i += 1;
            }
        }
    }
    out
}

fn candidate(b: &[u8]) -> Candidate {
    let Some(&stx) = b.first() else { return Candidate::Incomplete };
    let (version, len) = match stx {
        STX_V1 => match b.get(1) {
            Some(&n) => (MavlinkVersion::V1, V1_OVERHEAD + n as usize),
            None => return Candidate::Incomplete,
        },
        STX_V2 => match (b.get(1), b.get(2)) {
            (Some(_), Some(&iflags)) if iflags & !IFLAG_SIGNED != 0 => return Candidate::Invalid,
            (Some(&n), Some(&iflags)) => (MavlinkVersion::V2, V2_OVERHEAD + n as usize + if iflags & IFLAG_SIGNED != 0 { SIGNATURE_LEN } else { 0 }),
            _ => return Candidate::Incomplete,
        },
        _ => return Candidate::Invalid,
    };
    let Some(f) = b.get(..len) else { return Candidate::Incomplete };
    let (n, id_end, header) = match version {
        MavlinkVersion::V1 => (f[1] as usize, 6, MavHeader { sequence: f[2], system_id: f[3] as u32, component_id: f[4] }),
        MavlinkVersion::V2 => (f[1] as usize, 10, MavHeader { sequence: f[4], system_id: f[5] as u32, component_id: f[6] }),
    };
    let msg_id = match version {
        MavlinkVersion::V1 => f[5] as u32,
        MavlinkVersion::V2 => u32::from_le_bytes([f[7], f[8], f[9], 0]),
    };
    // Unknown ids have no CRC_EXTRA (the crate returns 0): checking with it would accept a frame
    // nobody can parse, so they fail like garbage.
    if MavMessage::default_message_from_id(msg_id).is_none() {
        return Candidate::Invalid;
    }
    let crc = u16::from_le_bytes([f[id_end + n], f[id_end + n + 1]]);
    if calculate_crc(&f[1..id_end + n], MavMessage::extra_crc(msg_id)) != crc {
        return Candidate::Invalid;
    }
    Candidate::Frame(RawFrame { version, header, msg_id, payload: f[id_end..id_end + n].to_vec(), bytes: f.to_vec() }, len)
}

/// Frames out of a byte stream (TCP, serial), fed in arbitrary pieces.
///
/// A candidate that has not fully arrived waits for more bytes — unless a complete valid frame
/// already follows it in the buffer: then the candidate was a bogus start byte and is skipped,
/// so garbage cannot hold back the frames behind it (the stall of DESIGN §4).
#[derive(Debug, Default)]
pub struct StreamScanner {
    buf: Vec<u8>,
}

impl StreamScanner {
    pub fn new() -> StreamScanner {
        StreamScanner::default()
    }

    /// Bytes held back as a possibly incomplete frame.
    pub fn pending(&self) -> usize {
        self.buf.len()
    }

    /// Add `bytes` and take out every frame that is complete.
    pub fn push(&mut self, bytes: &[u8]) -> Decoded {
        self.buf.extend_from_slice(bytes);
        let mut out = Decoded::default();
        let mut i = 0;
        while i < self.buf.len() {
            match candidate(&self.buf[i..]) {
                Candidate::Frame(frame, len) => {
                    out.frames.push(frame);
                    i += len;
                }
                Candidate::Invalid => {
                    out.bad_bytes += 1;
                    i += 1;
                }
                Candidate::Incomplete => match self.next_complete_frame(i + 1) {
                    Some(j) => {
                        out.bad_bytes += j - i;
                        i = j;
                    }
                    None => break,
                },
            }
        }
        self.buf.drain(..i);
        out
    }

    /// Start of the first complete valid frame at or after `from`.
    fn next_complete_frame(&self, from: usize) -> Option<usize> {
        (from..self.buf.len()).find(|&j| matches!(candidate(&self.buf[j..]), Candidate::Frame(..)))
    }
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
/// client reads ArduPilot's SET_MODE ack (command 11), which [`parse_frame`] rejects.
pub fn parse_command_ack(f: &RawFrame) -> Option<(u16, u8)> {
    if f.msg_id != MSG_COMMAND_ACK {
        return None;
    }
    let p = padded(&f.payload, 3);
    Some((u16::from_le_bytes([p[0], p[1]]), p[2]))
}

/// Command and targets of a COMMAND_LONG / COMMAND_INT, decoded by hand.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CommandFields {
    pub command: u16,
    pub target_system: u8,
    pub target_component: u8,
}

/// COMMAND_LONG / COMMAND_INT decoded by hand, for commands the dialect lacks.
pub fn parse_command_fields(f: &RawFrame) -> Option<CommandFields> {
    // COMMAND_LONG: 7 f32 params, u16 command @28, target_system @30, target_component @31.
    // COMMAND_INT: 4 f32 params, i32 x, i32 y, f32 z, u16 command @28, target_system @30, target_component @31.
    if f.msg_id != MSG_COMMAND_LONG && f.msg_id != MSG_COMMAND_INT {
        return None;
    }
    let p = padded(&f.payload, 32);
    Some(CommandFields { command: u16::from_le_bytes([p[28], p[29]]), target_system: p[30], target_component: p[31] })
}

#[derive(Debug, thiserror::Error)]
pub enum EncodeError {
    #[error("message {0} cannot be sent in MAVLink 1 (id > 255)")]
    NotInV1(u32),
    #[error("message {0} cannot be signed in MAVLink 1")]
    SignedV1(u32),
}

/// Frame a payload by hand: MAVLink 2 payloads are truncated of trailing zeros (keeping one
/// byte); with `signer` (MAVLink 2 only) the frame is signed at signing time `now`.
pub fn frame_payload(
    version: MavlinkVersion,
    header: MavHeader,
    msg_id: u32,
    payload: &[u8],
    crc_extra: u8,
    signer: Option<(&mut Signer, u64)>,
) -> Result<Vec<u8>, EncodeError> {
    let mut out = Vec::with_capacity(V2_OVERHEAD + payload.len() + SIGNATURE_LEN);
    match version {
        MavlinkVersion::V1 => {
            if msg_id > 255 {
                return Err(EncodeError::NotInV1(msg_id));
            }
            if signer.is_some() {
                return Err(EncodeError::SignedV1(msg_id));
            }
            out.extend_from_slice(&[STX_V1, payload.len() as u8, header.sequence, header.system_id as u8, header.component_id, msg_id as u8]);
            out.extend_from_slice(payload);
        }
        MavlinkVersion::V2 => {
            let mut n = payload.len();
            while n > 1 && payload[n - 1] == 0 {
                n -= 1;
            }
            let id = msg_id.to_le_bytes();
            let iflags = if signer.is_some() { IFLAG_SIGNED } else { 0 };
            out.extend_from_slice(&[STX_V2, n as u8, iflags, 0, header.sequence, header.system_id as u8, header.component_id, id[0], id[1], id[2]]);
            out.extend_from_slice(&payload[..n]);
        }
    }
    let crc = calculate_crc(&out[1..], crc_extra);
    out.extend_from_slice(&crc.to_le_bytes());
    if let Some((s, now)) = signer {
        let block = s.sign(&out, now);
        out.extend_from_slice(&block);
    }
    Ok(out)
}

/// One frame for a message of the dialect.
pub fn encode_message(version: MavlinkVersion, header: MavHeader, msg: &MavMessage, signer: Option<(&mut Signer, u64)>) -> Result<Vec<u8>, EncodeError> {
    let id = msg.message_id();
    let mut payload = [0u8; 255];
    let n = msg.ser(version, &mut payload);
    frame_payload(version, header, id, &payload[..n], MavMessage::extra_crc(id), signer)
}

/// COMMAND_ACK framed by hand: `command` may be any u16 (ArduPilot's SET_MODE ack uses 11).
/// Only the base fields (command, result) are sent: the crate is built without MAVLink 2
/// extensions, and ArduPilot fills the extension fields with zeros here anyway.
pub fn encode_command_ack(
    version: MavlinkVersion,
    header: MavHeader,
    command: u16,
    result: MavResult,
    signer: Option<(&mut Signer, u64)>,
) -> Result<Vec<u8>, EncodeError> {
    let c = command.to_le_bytes();
    frame_payload(version, header, MSG_COMMAND_ACK, &[c[0], c[1], result as u8], CRC_EXTRA_COMMAND_ACK, signer)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::signing::SigningKey;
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
    fn encoder_matches_the_crate() {
        let sp = MavMessage::SET_POSITION_TARGET_LOCAL_NED(apm::SET_POSITION_TARGET_LOCAL_NED_DATA {
            vx: 1.5,
            vy: -2.0,
            type_mask: apm::PositionTargetTypemask::from_bits_truncate(0x5C7),
            target_system: 1,
            target_component: 1,
            coordinate_frame: apm::MavFrame::MAV_FRAME_LOCAL_NED,
            ..Default::default()
        });
        for v in [MavlinkVersion::V1, MavlinkVersion::V2] {
            for m in [heartbeat(), sp.clone()] {
                assert_eq!(encode_message(v, H, &m, None).unwrap(), bytes(v, &m), "{v:?} {m:?}");
            }
        }
    }

    #[test]
    fn hand_framed_ack_matches_the_crate() {
        for v in [MavlinkVersion::V1, MavlinkVersion::V2] {
            for result in [MavResult::MAV_RESULT_ACCEPTED, MavResult::MAV_RESULT_FAILED] {
                let m = MavMessage::COMMAND_ACK(apm::COMMAND_ACK_DATA { command: MavCmd::MAV_CMD_DO_SET_MODE, result });
                assert_eq!(encode_command_ack(v, H, 176, result, None).unwrap(), bytes(v, &m), "{v:?} {result:?}");
            }
        }
        for v in [MavlinkVersion::V1, MavlinkVersion::V2] {
            let b = encode_command_ack(v, H, 11, MavResult::MAV_RESULT_ACCEPTED, None).unwrap();
            let d = decode_datagram(&b);
            assert_eq!(d.bad_bytes, 0);
            assert_eq!(d.frames.len(), 1);
            assert!(parse_frame(&d.frames[0]).is_err(), "MavCmd has no 11");
            assert_eq!(parse_command_ack(&d.frames[0]), Some((11, 0)));
            assert_eq!(d.frames[0].header, H);
            assert_eq!(d.frames[0].bytes, b);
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
        let unknown = frame_payload(MavlinkVersion::V2, H, 0x00FF_FFF0, &[1, 2, 3], 0, None).unwrap();
        assert_eq!(decode_datagram(&unknown).frames.len(), 0, "unknown id with a CRC over extra 0");
    }

    #[test]
    fn stream_scanner_splits_and_skips_bogus_starts() {
        let hb2 = bytes(MavlinkVersion::V2, &heartbeat());
        let hb1 = bytes(MavlinkVersion::V1, &heartbeat());
        // byte by byte
        let mut s = StreamScanner::new();
        let mut got = 0;
        for b in hb2.iter().chain(&hb1) {
            got += s.push(&[*b]).frames.len();
        }
        assert_eq!((got, s.pending()), (2, 0));
        // a bogus start byte claiming 255 bytes, then valid frames: they come out at once
        let mut bogus = vec![0xFD, 0xFF, 0x00];
        bogus.extend_from_slice(&hb2);
        bogus.extend_from_slice(&hb1);
        let d = s.push(&bogus);
        assert_eq!(d.frames.len(), 2);
        assert_eq!(d.bad_bytes, 3);
        assert_eq!(s.pending(), 0);
        // an incomplete frame at the end waits, and completes with the next piece
        let d = s.push(&hb2[..5]);
        assert_eq!((d.frames.len(), s.pending()), (0, 5));
        let d = s.push(&hb2[5..]);
        assert_eq!((d.frames.len(), d.bad_bytes, s.pending()), (1, 0, 0));
    }

    #[test]
    fn signed_frames() {
        let mut signer = Signer::new(SigningKey([5; 32]), 2);
        let b = encode_message(MavlinkVersion::V2, H, &heartbeat(), Some((&mut signer, 77))).unwrap();
        let d = decode_datagram(&b);
        assert_eq!((d.frames.len(), d.bad_bytes), (1, 0));
        let f = &d.frames[0];
        assert!(f.signed());
        assert_eq!(parse_frame(f).unwrap(), heartbeat());
        let mut rx = Signer::new(SigningKey([5; 32]), 0);
        assert_eq!(rx.verify(f.signed_part(), f.signature(), 255, 190, 77), Ok(()));
        assert!(matches!(encode_message(MavlinkVersion::V1, H, &heartbeat(), Some((&mut signer, 77))), Err(EncodeError::SignedV1(0))));
        // unknown incompatibility flags are not a frame
        let mut u = bytes(MavlinkVersion::V2, &heartbeat());
        u[2] = 0x04;
        assert_eq!(decode_datagram(&u).frames.len(), 0);
    }

    #[test]
    fn unknown_command_by_hand() {
        let mut payload = vec![0u8; 33];
        payload[28..30].copy_from_slice(&60_000u16.to_le_bytes());
        payload[30] = 1;
        payload[31] = 1;
        let b = frame_payload(MavlinkVersion::V2, H, MSG_COMMAND_LONG, &payload, MavMessage::extra_crc(MSG_COMMAND_LONG), None).unwrap();
        let d = decode_datagram(&b);
        assert_eq!(d.frames.len(), 1);
        assert!(parse_frame(&d.frames[0]).is_err());
        assert_eq!(parse_command_fields(&d.frames[0]), Some(CommandFields { command: 60_000, target_system: 1, target_component: 1 }));
    }
}
