//! FCU telemetry → MAVROS topics, as pure functions of the messages and a stamp (MAVROS
//! `local_position`, `global_position`, `imu` and the `mount_control` orientation).
//!
//! | MAVLink | topic | notes |
//! |---|---|---|
//! | LOCAL_POSITION_NED | `local_position/pose`, `local_position/velocity_local` | ENU; the pose's orientation is the latest attitude (identity until one came); the twist's angular part is the body rates rotated into ENU |
//! | ATTITUDE_QUATERNION, ATTITUDE | `imu/data` | orientation base_link in ENU, FLU rates; ATTITUDE is used only until an ATTITUDE_QUATERNION arrives (MAVROS prefers the quaternion too) |
//! | HIGHRES_IMU, RAW_IMU (ArduPilot: mG) | `imu/data` linear acceleration | FRD → FLU, m/s²; covariance[0] = −1 ("not provided") until one arrives |
//! | GLOBAL_POSITION_INT | `global_position/global`, `rel_alt`, `compass_hdg` | lat/lon deg, altitude AMSL m; heading only when known |
//! | MOUNT_ORIENTATION, GIMBAL_DEVICE_ATTITUDE_STATUS | `mount_control/orientation` | roll/pitch/yaw deg → quaternion (ZYX), or the gimbal's quaternion as sent |
use mavlink::dialects::ardupilotmega::MavMessage;
use plume_interfaces::builtin_interfaces::Time;
use plume_interfaces::geometry_msgs::{Pose, PoseStamped, QuaternionStamped, Twist, TwistStamped};
use plume_interfaces::sensor_msgs::{Imu, NavSatFix, NavSatStatus};
use plume_interfaces::std_msgs::{Float64, Header};

use plume_frames::{vector_frd_to_flu, Quat, Vec3};

use crate::frames::{attitude_euler_to_enu, attitude_quaternion_to_enu, compass_hdg_deg, local_position_ned_to_enu, rel_alt_m, AttitudeEnu};

/// Standard gravity (m/s²): RAW_IMU from ArduPilot is in milli-g.
const G_MPS2: f64 = 9.80665;

/// Frame ids of the published messages (parameters).
#[derive(Debug, Clone, PartialEq)]
pub struct TelemetryFrames {
    pub local: String,
    pub body: String,
    pub global: String,
    pub imu: String,
    pub mount: String,
}

impl Default for TelemetryFrames {
    fn default() -> Self {
        TelemetryFrames { local: "map".into(), body: "base_link".into(), global: "map".into(), imu: "base_link".into(), mount: "base_link".into() }
    }
}

/// One message to publish.
#[derive(Debug, Clone, PartialEq)]
pub enum TelemetryOutput {
    Pose(PoseStamped),
    VelocityLocal(TwistStamped),
    Imu(Imu),
    Global(NavSatFix),
    RelAlt(Float64),
    CompassHdg(Float64),
    MountOrientation(QuaternionStamped),
}

/// Counters for `/diagnostics`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TelemetryCounters {
    /// Telemetry messages dropped because a field was NaN/inf or a quaternion was zero.
    pub invalid: u64,
}

/// What the telemetry concern remembers between messages.
#[derive(Debug, Clone, Default)]
pub struct Telemetry {
    frames: TelemetryFrames,
    attitude: Option<AttitudeEnu>,
    have_quaternion: bool,
    accel_flu: Option<Vec3>,
    counters: TelemetryCounters,
}

impl Telemetry {
    pub fn new(frames: TelemetryFrames) -> Telemetry {
        Telemetry { frames, ..Telemetry::default() }
    }

    pub fn counters(&self) -> TelemetryCounters {
        self.counters
    }

    fn header(&self, frame_id: &str, stamp: Time) -> Header {
        Header { stamp, frame_id: frame_id.to_owned() }
    }

    /// A message from the FCU (target system already checked by the caller).
    pub fn handle(&mut self, msg: &MavMessage, is_ardupilot: bool, stamp: Time) -> Vec<TelemetryOutput> {
        match msg {
            MavMessage::LOCAL_POSITION_NED(m) => match local_position_ned_to_enu(m) {
                Some(lp) => {
                    let q = self.attitude.map_or(Quat::IDENTITY, |a| a.orientation);
                    let rates_enu = self.attitude.map_or([0.0; 3], |a| a.orientation.rotate(a.angular_velocity_flu));
                    vec![
                        TelemetryOutput::Pose(PoseStamped {
                            header: self.header(&self.frames.local, stamp),
                            pose: Pose { position: lp.position_m.into(), orientation: q.into() },
                        }),
                        TelemetryOutput::VelocityLocal(TwistStamped {
                            header: self.header(&self.frames.local, stamp),
                            twist: Twist { linear: lp.velocity_mps.into(), angular: rates_enu.into() },
                        }),
                    ]
                }
                None => self.invalid(),
            },
            MavMessage::ATTITUDE_QUATERNION(m) => match attitude_quaternion_to_enu(m) {
                Some(a) => {
                    self.have_quaternion = true;
                    self.attitude = Some(a);
                    vec![TelemetryOutput::Imu(self.imu(a, stamp))]
                }
                None => self.invalid(),
            },
            MavMessage::ATTITUDE(m) if !self.have_quaternion => match attitude_euler_to_enu(m) {
                Some(a) => {
                    self.attitude = Some(a);
                    vec![TelemetryOutput::Imu(self.imu(a, stamp))]
                }
                None => self.invalid(),
            },
            MavMessage::HIGHRES_IMU(m) => {
                let a = [f64::from(m.xacc), f64::from(m.yacc), f64::from(m.zacc)];
                self.set_accel_frd(a);
                Vec::new()
            }
            MavMessage::RAW_IMU(m) if is_ardupilot => {
                let k = G_MPS2 / 1000.0;
                self.set_accel_frd([f64::from(m.xacc) * k, f64::from(m.yacc) * k, f64::from(m.zacc) * k]);
                Vec::new()
            }
            MavMessage::GLOBAL_POSITION_INT(m) => {
                let mut out = vec![
                    TelemetryOutput::Global(NavSatFix {
                        header: self.header(&self.frames.global, stamp),
                        status: NavSatStatus { status: NavSatStatus::STATUS_FIX, service: NavSatStatus::SERVICE_GPS },
                        latitude: f64::from(m.lat) / 1e7,
                        longitude: f64::from(m.lon) / 1e7,
                        altitude: f64::from(m.alt) / 1e3,
                        position_covariance: [0.0; 9],
                        position_covariance_type: NavSatFix::COVARIANCE_TYPE_UNKNOWN,
                    }),
                    TelemetryOutput::RelAlt(Float64 { data: rel_alt_m(m.relative_alt) }),
                ];
                if let Some(h) = compass_hdg_deg(m.hdg) {
                    out.push(TelemetryOutput::CompassHdg(Float64 { data: h }));
                }
                out
            }
            #[allow(deprecated)]
            MavMessage::MOUNT_ORIENTATION(m) => {
                let rpy = [f64::from(m.roll), f64::from(m.pitch), f64::from(m.yaw)].map(f64::to_radians);
                if !rpy.iter().all(|v| v.is_finite()) {
                    return self.invalid();
                }
                vec![TelemetryOutput::MountOrientation(QuaternionStamped {
                    header: self.header(&self.frames.mount, stamp),
                    quaternion: Quat::from_rpy(rpy[0], rpy[1], rpy[2]).into(),
                })]
            }
            MavMessage::GIMBAL_DEVICE_ATTITUDE_STATUS(m) => {
                let q = Quat::from_wxyz(m.q.map(f64::from));
                if !q.is_finite() {
                    return self.invalid();
                }
                vec![TelemetryOutput::MountOrientation(QuaternionStamped { header: self.header(&self.frames.mount, stamp), quaternion: q.into() })]
            }
            _ => Vec::new(),
        }
    }

    fn invalid(&mut self) -> Vec<TelemetryOutput> {
        self.counters.invalid += 1;
        Vec::new()
    }

    fn set_accel_frd(&mut self, a: Vec3) {
        if a.iter().all(|v| v.is_finite()) {
            self.accel_flu = Some(vector_frd_to_flu(a));
        } else {
            self.counters.invalid += 1;
        }
    }

    fn imu(&self, a: AttitudeEnu, stamp: Time) -> Imu {
        let mut accel_cov = [0.0; 9];
        if self.accel_flu.is_none() {
            accel_cov[0] = -1.0;
        }
        Imu {
            header: self.header(&self.frames.imu, stamp),
            orientation: a.orientation.into(),
            orientation_covariance: [0.0; 9],
            angular_velocity: a.angular_velocity_flu.into(),
            angular_velocity_covariance: [0.0; 9],
            linear_acceleration: self.accel_flu.unwrap_or([0.0; 3]).into(),
            linear_acceleration_covariance: accel_cov,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega as apm;
    use std::f64::consts::FRAC_PI_2;

    fn t() -> Time {
        Time { sec: 5, nanosec: 0 }
    }

    #[test]
    fn local_position_with_attitude() {
        let mut tm = Telemetry::new(TelemetryFrames::default());
        // yaw 90° NED (facing east), yawing at 0.1 rad/s (FRD z down = clockwise)
        let q = Quat::from_rpy(0.0, 0.0, FRAC_PI_2);
        let att = MavMessage::ATTITUDE_QUATERNION(apm::ATTITUDE_QUATERNION_DATA {
            q1: q.w as f32,
            q2: q.x as f32,
            q3: q.y as f32,
            q4: q.z as f32,
            yawspeed: 0.1,
            ..Default::default()
        });
        let out = tm.handle(&att, true, t());
        let TelemetryOutput::Imu(imu) = &out[0] else { panic!("{out:?}") };
        assert_eq!(imu.header.frame_id, "base_link");
        // facing east in ENU = yaw 0
        assert!(imu.orientation.z.abs() < 1e-6 && (imu.orientation.w.abs() - 1.0).abs() < 1e-6, "{:?}", imu.orientation);
        assert!((imu.angular_velocity.z + 0.1).abs() < 1e-6, "FRD yaw rate +0.1 is FLU -0.1");
        assert_eq!(imu.linear_acceleration_covariance[0], -1.0);
        let lp = MavMessage::LOCAL_POSITION_NED(apm::LOCAL_POSITION_NED_DATA { x: 1.0, y: 2.0, z: -3.0, vx: 0.5, vy: -0.25, vz: -1.0, ..Default::default() });
        let out = tm.handle(&lp, true, t());
        let (TelemetryOutput::Pose(p), TelemetryOutput::VelocityLocal(v)) = (&out[0], &out[1]) else { panic!("{out:?}") };
        assert_eq!((p.pose.position.x, p.pose.position.y, p.pose.position.z), (2.0, 1.0, 3.0));
        assert_eq!((v.twist.linear.x, v.twist.linear.y, v.twist.linear.z), (-0.25, 0.5, 1.0));
        assert_eq!(p.header.frame_id, "map");
        assert!((v.twist.angular.z + 0.1).abs() < 1e-6);
        assert_eq!(p.pose.orientation, imu.orientation);
        // NaN position: dropped and counted
        let bad = MavMessage::LOCAL_POSITION_NED(apm::LOCAL_POSITION_NED_DATA { x: f32::NAN, ..Default::default() });
        assert!(tm.handle(&bad, true, t()).is_empty());
        assert_eq!(tm.counters().invalid, 1);
        // ATTITUDE is ignored once quaternions come
        let e = MavMessage::ATTITUDE(apm::ATTITUDE_DATA { yaw: 1.0, ..Default::default() });
        assert!(tm.handle(&e, true, t()).is_empty());
    }

    #[test]
    fn accelerations() {
        let mut tm = Telemetry::new(TelemetryFrames::default());
        let raw = MavMessage::RAW_IMU(apm::RAW_IMU_DATA { xacc: 100, zacc: -1000, ..Default::default() });
        assert!(tm.handle(&raw, true, t()).is_empty());
        let e = MavMessage::ATTITUDE(apm::ATTITUDE_DATA::default());
        let out = tm.handle(&e, true, t());
        let TelemetryOutput::Imu(imu) = &out[0] else { panic!() };
        assert!((imu.linear_acceleration.x - 0.980665).abs() < 1e-9);
        assert!((imu.linear_acceleration.z - 9.80665).abs() < 1e-9, "FRD -1 g (up) is FLU +g");
        assert_eq!(imu.linear_acceleration_covariance[0], 0.0);
        // PX4's RAW_IMU is raw sensor counts: ignored
        let mut px4 = Telemetry::new(TelemetryFrames::default());
        px4.handle(&raw, false, t());
        let TelemetryOutput::Imu(imu) = &px4.handle(&e, false, t())[0] else { panic!() };
        assert_eq!(imu.linear_acceleration_covariance[0], -1.0);
    }

    #[test]
    fn global_and_mount() {
        let mut tm = Telemetry::new(TelemetryFrames::default());
        let g = MavMessage::GLOBAL_POSITION_INT(apm::GLOBAL_POSITION_INT_DATA {
            lat: 447_275_000,
            lon: -930_975_000,
            alt: 295_500,
            relative_alt: 5_500,
            hdg: 9_000,
            ..Default::default()
        });
        let out = tm.handle(&g, true, t());
        assert_eq!(out.len(), 3);
        let TelemetryOutput::Global(f) = &out[0] else { panic!() };
        assert!((f.latitude - 44.7275).abs() < 1e-9 && (f.longitude + 93.0975).abs() < 1e-9 && (f.altitude - 295.5).abs() < 1e-9);
        assert_eq!(out[1], TelemetryOutput::RelAlt(Float64 { data: 5.5 }));
        assert_eq!(out[2], TelemetryOutput::CompassHdg(Float64 { data: 90.0 }));
        let unknown = MavMessage::GLOBAL_POSITION_INT(apm::GLOBAL_POSITION_INT_DATA { hdg: u16::MAX, ..Default::default() });
        assert_eq!(tm.handle(&unknown, true, t()).len(), 2, "no heading when unknown");
        #[allow(deprecated)]
        let m = MavMessage::MOUNT_ORIENTATION(apm::MOUNT_ORIENTATION_DATA { pitch: -90.0, ..Default::default() });
        let TelemetryOutput::MountOrientation(q) = &tm.handle(&m, true, t())[0] else { panic!() };
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert!((q.quaternion.y + h).abs() < 1e-9 && (q.quaternion.w - h).abs() < 1e-9, "{:?}", q.quaternion);
    }
}
