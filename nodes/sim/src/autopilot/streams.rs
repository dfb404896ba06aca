//! The telemetry streams and their intervals (SET_MESSAGE_INTERVAL, REQUEST_DATA_STREAM).

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum StreamId {
    Heartbeat,
    SysStatus,
    ExtendedSysState,
    LocalPositionNed,
    GlobalPositionInt,
    Attitude,
    AttitudeQuaternion,
    MountOrientation,
}

pub(super) const STREAMS: [(StreamId, u32); 8] = [
    (StreamId::Heartbeat, 0),
    (StreamId::SysStatus, 1),
    (StreamId::ExtendedSysState, 245),
    (StreamId::LocalPositionNed, 32),
    (StreamId::GlobalPositionInt, 33),
    (StreamId::Attitude, 30),
    (StreamId::AttitudeQuaternion, 31),
    (StreamId::MountOrientation, 265),
];

pub(super) const MSG_AUTOPILOT_VERSION: u32 = 148;
pub(super) const MSG_HOME_POSITION: u32 = 242;

#[derive(Debug, Clone, Copy)]
pub(super) struct Stream {
    pub(super) id: StreamId,
    pub(super) msg_id: u32,
    pub(super) default_interval_s: Option<f64>,
    pub(super) interval_s: Option<f64>,
    pub(super) next_due_s: f64,
}

pub(super) fn interval_of(rate_hz: f64) -> Option<f64> {
    (rate_hz > 0.0).then(|| 1.0 / rate_hz)
}
