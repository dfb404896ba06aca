//! What the autopilot sends and reports: outgoing messages, events for the node's log, counters.

use super::*;

/// Something the autopilot sends.
// MavMessage is 280 bytes whatever it holds; boxing it would only add an allocation per message.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum Outgoing {
    /// A message the mavlink crate encodes.
    Message(MavMessage),
    /// COMMAND_ACK (id 77). Its `command` is a u16 on the wire; ArduPilot acks the SET_MODE
    /// *message* with command = 11, which is no MAV_CMD value, and mavlink 0.21's `MavCmd` enum
    /// cannot hold it (nor decode it: an unknown enum value is a parse error). So every ack is
    /// carried as plain numbers and the link frames it by hand (`mavlink_wire::frame::encode_command_ack`).
    CommandAck { command: u16, result: MavResult },
}

impl Outgoing {
    pub fn message_id(&self) -> u32 {
        match self {
            Outgoing::Message(m) => m.message_id(),
            Outgoing::CommandAck { .. } => 77,
        }
    }
}

/// A COMMAND_LONG / COMMAND_INT whose command id the dialect does not know (it cannot be decoded
/// into a `MavMessage`); the link extracts these fields by hand.
pub use mavlink_wire::frame::CommandFields as UnknownCommand;

#[derive(Debug, Clone, PartialEq)]
pub struct AutopilotEvent {
    pub time_s: f64,
    pub severity: MavSeverity,
    pub text: String,
}

#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct AutopilotCounters {
    /// Every message passed to `handle` (including the ignored ones).
    pub messages_handled: u64,
    /// Addressed to another system or component.
    pub ignored_wrong_target: u64,
    /// Message types the simulator does not handle.
    pub ignored_unknown: u64,
    /// NaN/inf/out of range/unsupported frame or type_mask.
    pub rejected_setpoints: u64,
    /// Valid setpoints that did not steer (ArduPilot outside GUIDED; PX4 outside OFFBOARD).
    pub setpoints_not_applied: u64,
    pub setpoints_applied: u64,
    /// COMMAND_LONG / COMMAND_INT / SET_MODE received (addressed to us).
    pub commands: u64,
    /// Commands answered with anything but ACCEPTED.
    pub nacked_commands: u64,
    pub guided_timeouts: u64,
    pub offboard_losses: u64,
}
