//! MAVLink framing shared by the simulator's autopilot endpoint (`plume_sim`) and the companion
//! side (`mavlink_bridge`), with no sockets in it.
//!
//! | module | what |
//! |---|---|
//! | [`frame`] | cut CRC-valid MAVLink 1/2 frames out of a datagram ([`frame::decode_datagram`]) or a byte stream ([`frame::StreamScanner`]) without ever stalling on a bogus start byte; encode messages, optionally signed; COMMAND_ACK and COMMAND_LONG fields by hand (for command ids the dialect lacks, such as ArduPilot's SET_MODE ack, 11) |
//! | [`signing`] | MAVLink 2 message signing: key files, signatures, per-stream timestamp checks |
//! | [`modes`] | firmware mode numbers (ArduCopter, PX4 main/sub modes) with their names, HEARTBEAT base_mode flags and autopilot ids, and the MAVLink version a link sends ([`modes::VersionPolicy`]) |
//! | [`ratelimit`] | warnings printed at most every few seconds, with a count of the ones suppressed |
//!
//! mavlink 0.21's own readers keep a partial frame buffered across reads, so one bogus start
//! byte can hold back the frames behind it for a long time (DESIGN §4); these scanners resume at
//! the next byte after any candidate that fails.
pub mod frame;
pub mod modes;
pub mod ratelimit;
pub mod signing;
