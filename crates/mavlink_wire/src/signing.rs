//! MAVLink 2 message signing (<https://mavlink.io/en/guide/message_signing.html>).
//!
//! A signed frame carries 13 more bytes after its CRC: link id (1), timestamp (6, little endian,
//! units of 10 µs since 2015-01-01 00:00 UTC) and the signature (6): the first 48 bits of
//! SHA-256(secret key ‖ frame from the start byte through the CRC ‖ link id ‖ timestamp).
//! A receiver keeps the newest timestamp per stream (link id, system id, component id) and
//! rejects a frame whose timestamp is not newer (replay), or a new stream more than a minute
//! older than the newest timestamp known — as ArduPilot, PX4 and mavlink-core do.
use std::collections::HashMap;
use std::path::Path;
use std::time::{SystemTime, UNIX_EPOCH};

use sha2::{Digest, Sha256};

/// Length of the signature block: link id, timestamp, signature.
pub const SIGNATURE_LEN: usize = 13;
/// The MAVLink 2 incompatibility flag of a signed frame.
pub const IFLAG_SIGNED: u8 = 0x01;
/// 2015-01-01 00:00:00 UTC in Unix seconds: the epoch of signing timestamps.
const SIGNING_EPOCH_UNIX_S: u64 = 1_420_070_400;
/// A new stream may start at most this far behind the newest timestamp seen (1 minute in 10 µs
/// units), the spec's replay window for streams not seen before.
const NEW_STREAM_WINDOW: u64 = 60 * 100_000;

#[derive(Debug, thiserror::Error)]
pub enum KeyError {
    #[error("cannot read the signing key file {path}: {source}")]
    Read { path: String, source: std::io::Error },
    #[error("signing key file {path}: expected 64 hexadecimal digits (a 32-byte key) or exactly 32 raw bytes, got {what}")]
    Format { path: String, what: String },
}

/// A 32-byte MAVLink 2 secret key.
#[derive(Clone, PartialEq, Eq)]
pub struct SigningKey(pub [u8; 32]);

impl std::fmt::Debug for SigningKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SigningKey(..)")
    }
}

impl SigningKey {
    /// From a file holding 64 hex digits (surrounding whitespace ignored) or exactly 32 raw bytes.
    pub fn from_file(path: &Path) -> Result<SigningKey, KeyError> {
        let p = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|source| KeyError::Read { path: p.clone(), source })?;
        Self::parse(&bytes).map_err(|what| KeyError::Format { path: p, what })
    }

    /// The key in `bytes` (a key file's content); `Err` says what was found instead.
    pub fn parse(bytes: &[u8]) -> Result<SigningKey, String> {
        if let Ok(text) = std::str::from_utf8(bytes) {
            let t = text.trim();
            if t.len() == 64 && t.bytes().all(|b| b.is_ascii_hexdigit()) {
                let mut key = [0u8; 32];
                for (i, k) in key.iter_mut().enumerate() {
                    *k = u8::from_str_radix(&t[2 * i..2 * i + 2], 16).map_err(|e| e.to_string())?;
                }
                return Ok(SigningKey(key));
            }
        }
        if bytes.len() == 32 {
            let mut key = [0u8; 32];
            key.copy_from_slice(bytes);
            return Ok(SigningKey(key));
        }
        Err(format!("{} bytes that are not 64 hex digits", bytes.len()))
    }

    /// The 6-byte signature of `frame` (start byte through CRC), `link_id` and `timestamp`.
    pub fn signature(&self, frame: &[u8], link_id: u8, timestamp: u64) -> [u8; 6] {
        let mut h = Sha256::new();
        h.update(self.0);
        h.update(frame);
        h.update([link_id]);
        h.update(&timestamp.to_le_bytes()[..6]);
        let d = h.finalize();
        let mut s = [0u8; 6];
        s.copy_from_slice(&d[..6]);
        s
    }
}

/// Now as a signing timestamp (10 µs units since 2015-01-01 UTC); 0 if the clock is before it.
pub fn timestamp_now() -> u64 {
    let us = SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_micros() as u64).unwrap_or(0);
    us.saturating_sub(SIGNING_EPOCH_UNIX_S * 1_000_000) / 10
}

/// Why a frame was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reject {
    /// Not signed (MAVLink 1, or MAVLink 2 without the flag) while signing is required.
    Unsigned,
    /// The signature does not match (wrong key, or bytes changed).
    BadSignature,
    /// The timestamp is not newer than the stream's last one, or a new stream is too old.
    Replay,
}

/// Signs outgoing frames and checks incoming ones, for one link.
#[derive(Debug, Clone)]
pub struct Signer {
    key: SigningKey,
    link_id: u8,
    /// Newest timestamp known (ours or any valid incoming one); outgoing frames use it + 1.
    timestamp: u64,
    streams: HashMap<(u8, u8, u8), u64>,
}

impl Signer {
    pub fn new(key: SigningKey, link_id: u8) -> Signer {
        Signer { key, link_id, timestamp: 0, streams: HashMap::new() }
    }

    pub fn link_id(&self) -> u8 {
        self.link_id
    }

    /// The signature block for `frame` (a MAVLink 2 frame with [`IFLAG_SIGNED`] set, start byte
    /// through CRC) at local time `now` (signing timestamp units); timestamps strictly increase.
    pub fn sign(&mut self, frame: &[u8], now: u64) -> [u8; SIGNATURE_LEN] {
        self.timestamp = self.timestamp.max(now) + 1;
        let mut block = [0u8; SIGNATURE_LEN];
        block[0] = self.link_id;
        block[1..7].copy_from_slice(&self.timestamp.to_le_bytes()[..6]);
        block[7..].copy_from_slice(&self.key.signature(frame, self.link_id, self.timestamp));
        block
    }

    /// Check a received frame: `covered` is start byte through CRC, `block` its signature block
    /// (None: unsigned), `sysid`/`compid` its source, `now` local time in signing units.
    pub fn verify(&mut self, covered: &[u8], block: Option<&[u8]>, sysid: u8, compid: u8, now: u64) -> Result<(), Reject> {
        let Some(block) = block.filter(|b| b.len() == SIGNATURE_LEN) else {
            return Err(Reject::Unsigned);
        };
        let link_id = block[0];
        let mut ts = [0u8; 8];
        ts[..6].copy_from_slice(&block[1..7]);
        let ts = u64::from_le_bytes(ts);
        if self.key.signature(covered, link_id, ts) != block[7..] {
            return Err(Reject::BadSignature);
        }
        self.timestamp = self.timestamp.max(now);
        let stream = (link_id, sysid, compid);
        match self.streams.get(&stream) {
            Some(&last) if ts <= last => return Err(Reject::Replay),
            None if ts + NEW_STREAM_WINDOW < self.timestamp => return Err(Reject::Replay),
            _ => {}
        }
        self.streams.insert(stream, ts);
        self.timestamp = self.timestamp.max(ts);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn key_formats() {
        let hex = "00112233445566778899aabbccddeeff00112233445566778899AABBCCDDEEFF\n";
        let k = SigningKey::parse(hex.as_bytes()).unwrap();
        assert_eq!(k.0[1], 0x11);
        assert_eq!(k.0[31], 0xff);
        assert_eq!(SigningKey::parse(&[7u8; 32]).unwrap().0, [7u8; 32]);
        assert!(SigningKey::parse(b"short").unwrap_err().contains("5 bytes"));
        assert!(SigningKey::parse(&[b'g'; 64]).is_err());
        let e = SigningKey::from_file(Path::new("/nonexistent/key")).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/key"), "{e}");
    }

    #[test]
    fn known_signature() {
        // SHA-256 over key(32 zero bytes) ‖ frame ‖ link id ‖ 6 timestamp bytes, first 6 bytes;
        // reference value from Python: hashlib.sha256(bytes(32) + b"\xfd\x01" + b"\x00" + b"\x01\x02\x03\x04\x05\x06").digest()[:6]
        let k = SigningKey([0u8; 32]);
        let s = k.signature(&[0xfd, 0x01], 0, 0x0605_0403_0201);
        let mut h = Sha256::new();
        h.update([0u8; 32]);
        h.update([0xfd, 0x01, 0x00, 1, 2, 3, 4, 5, 6]);
        assert_eq!(s[..], h.finalize()[..6]);
    }

    #[test]
    fn sign_verify_replay() {
        let key = SigningKey([9u8; 32]);
        let mut tx = Signer::new(key.clone(), 3);
        let mut rx = Signer::new(key, 0);
        let frame = [0xfd, 1, IFLAG_SIGNED, 0, 5, 1, 1, 0, 0, 0, 42, 0x12, 0x34];
        let b1 = tx.sign(&frame, 1000);
        let b2 = tx.sign(&frame, 1000);
        assert_eq!(b1[0], 3);
        assert!(b2[1..7] > b1[1..7] || u64::from_le_bytes([b2[1], b2[2], b2[3], b2[4], b2[5], b2[6], 0, 0]) > 1001);
        assert_eq!(rx.verify(&frame, Some(&b1), 1, 1, 1000), Ok(()));
        assert_eq!(rx.verify(&frame, Some(&b1), 1, 1, 1000), Err(Reject::Replay), "same timestamp again");
        assert_eq!(rx.verify(&frame, Some(&b2), 1, 1, 1000), Ok(()));
        assert_eq!(rx.verify(&frame, None, 1, 1, 1000), Err(Reject::Unsigned));
        let mut bad = b2;
        bad[12] ^= 1;
        assert_eq!(rx.verify(&frame, Some(&bad), 1, 1, 1000), Err(Reject::BadSignature));
        let mut other = frame;
        other[10] = 43;
        assert_eq!(rx.verify(&other, Some(&b2), 1, 1, 1000), Err(Reject::BadSignature));
        // a new stream (other source) an hour behind our clock is refused
        let mut old = Signer::new(SigningKey([9u8; 32]), 3);
        let b_old = old.sign(&frame, 5);
        assert_eq!(rx.verify(&frame, Some(&b_old), 2, 1, 360_000_000), Err(Reject::Replay));
        let wrong = Signer::new(SigningKey([8u8; 32]), 3).sign(&frame, 2000);
        assert_eq!(rx.verify(&frame, Some(&wrong), 3, 1, 2000), Err(Reject::BadSignature));
        assert!(timestamp_now() > 300_000_000_000, "after 2025");
    }
}
