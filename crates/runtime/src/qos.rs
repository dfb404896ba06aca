//! QoS presets. Both ends of a topic use the same constant (see [`crate::names`]).
use std::time::Duration;

pub use ros2_client::qos::{Durability, History, QosProfile, Reliability, WhenFull};

const fn base(reliability: Reliability, durability: Durability, depth: usize) -> QosProfile {
    QosProfile::subscription_default().reliability(reliability).durability(durability).history(History::KeepLast { depth })
}

const RELIABLE_: Reliability = Reliability::Reliable { when_full: WhenFull::DEFAULT };

/// rclcpp's `SensorDataQoS`, with depth 5: best effort, volatile. Camera frames, telemetry.
pub const SENSOR: QosProfile = base(Reliability::BestEffort, Durability::Volatile, 5);
/// Reliable, volatile, keep last 10 (rclcpp's default profile).
pub const RELIABLE: QosProfile = base(RELIABLE_, Durability::Volatile, 10);
/// Reliable, volatile, keep last 1: only the newest command matters (`controller/cmd_vel`).
pub const RELIABLE_LAST: QosProfile = base(RELIABLE_, Durability::Volatile, 1);
/// Reliable, transient local, keep last 1: latched state a late joiner must get
/// (`supervisor/state`, `/mavros/state`).
pub const LATCHED: QosProfile = base(RELIABLE_, Durability::TransientLocal, 1);
/// rmw's services default: reliable, volatile, keep last 10.
pub const SERVICES: QosProfile = base(RELIABLE_, Durability::Volatile, 10);
/// rclcpp's `ParameterEventsQoS`: reliable, volatile, keep last 1000.
pub const PARAMETER_EVENTS: QosProfile = base(RELIABLE_, Durability::Volatile, 1000);
/// rclcpp's `ClockQoS`: best effort, volatile, keep last 1.
pub const CLOCK: QosProfile = base(Reliability::BestEffort, Durability::Volatile, 1);

/// rcl's `/rosout` profile: reliable, transient local, keep last 1000, lifespan 10 s.
pub const ROSOUT: QosProfile = base(RELIABLE_, Durability::TransientLocal, 1000).lifespan(Some(Duration::from_secs(10)));

/// The presets by name, for the graph's export (`plume_graph`, the Python ground station).
pub const PRESETS: [(&str, QosProfile); 8] = [
    ("SENSOR", SENSOR),
    ("RELIABLE", RELIABLE),
    ("RELIABLE_LAST", RELIABLE_LAST),
    ("LATCHED", LATCHED),
    ("SERVICES", SERVICES),
    ("PARAMETER_EVENTS", PARAMETER_EVENTS),
    ("CLOCK", CLOCK),
    ("ROSOUT", ROSOUT),
];
