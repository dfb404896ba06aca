//! The `mavlink_bridge` node's parameters (MAVROS names where MAVROS has them), and the
//! configuration of every concern built from them, checked once at start-up.
use std::path::Path;

use mavlink::dialects::ardupilotmega::MavType;
use mavlink_wire::modes::VersionPolicy;
use mavlink_wire::signing::SigningKey;
use plume_runtime::{NodeParams, ParamSpec};
use serde::{Deserialize, Serialize};

use crate::commands::CommandConfig;
use crate::frames::SetpointFrame;
use crate::guard::GuardParams;
use crate::system::SystemConfig;
use crate::telemetry::TelemetryFrames;
use crate::url::ConnectionUrl;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ConnParams {
    /// Seconds without an FCU heartbeat until `connected: false` (MAVROS `conn/timeout`).
    pub timeout: f64,
    /// Companion HEARTBEAT rate, Hz; 0: none (MAVROS `conn/heartbeat_rate`).
    pub heartbeat_rate: f64,
    /// MAV_TYPE of the companion heartbeat, without `MAV_TYPE_` (MAVROS `conn/heartbeat_mav_type`).
    pub heartbeat_mav_type: String,
}

impl Default for ConnParams {
    fn default() -> Self {
        ConnParams { timeout: 10.0, heartbeat_rate: 1.0, heartbeat_mav_type: "ONBOARD_CONTROLLER".into() }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CmdParams {
    /// Seconds to wait for a COMMAND_ACK (MAVROS `cmd/command_ack_timeout`).
    pub command_ack_timeout: f64,
    /// Send commands to component 250, SYSTEM_CONTROL (MAVROS `cmd/use_comp_id_system_control`).
    pub use_comp_id_system_control: bool,
}

impl Default for CmdParams {
    fn default() -> Self {
        CmdParams { command_ack_timeout: 5.0, use_comp_id_system_control: false }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SetpointVelocityParams {
    /// MAV_FRAME of velocity setpoints (MAVROS `setpoint_velocity/mav_frame`).
    pub mav_frame: String,
}

impl Default for SetpointVelocityParams {
    fn default() -> Self {
        SetpointVelocityParams { mav_frame: "LOCAL_NED".into() }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LocalPositionParams {
    pub frame_id: String,
    pub child_frame_id: String,
}

impl Default for LocalPositionParams {
    fn default() -> Self {
        LocalPositionParams { frame_id: "map".into(), child_frame_id: "base_link".into() }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FrameIdParams {
    pub frame_id: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MountParams {
    pub frame_id: String,
    /// Send GIMBAL_MANAGER_SET_PITCHYAW instead of DO_MOUNT_CONTROL.
    pub gimbal_manager: bool,
}

impl Default for MountParams {
    fn default() -> Self {
        MountParams { frame_id: "base_link".into(), gimbal_manager: false }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct SigningParams {
    /// File with the 32-byte MAVLink 2 secret key (64 hex digits, or 32 raw bytes); "" = off.
    pub key_file: String,
    /// Link id written into outgoing signatures.
    pub link_id: i64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DiagnosticsParams {
    pub period_s: f64,
}

impl Default for DiagnosticsParams {
    fn default() -> Self {
        DiagnosticsParams { period_s: 1.0 }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BridgeParams {
    pub fcu_url: String,
    pub gcs_url: String,
    pub system_id: i64,
    pub component_id: i64,
    pub tgt_system: i64,
    pub tgt_component: i64,
    /// 0: auto (MAVLink 1 until 2 is heard), 1 or 2.
    pub mavlink_version: i64,
    pub conn: ConnParams,
    pub cmd: CmdParams,
    pub setpoint_velocity: SetpointVelocityParams,
    pub safety: GuardParams,
    pub local_position: LocalPositionParams,
    pub global_position: FrameIdParams,
    pub imu: FrameIdParams,
    pub mount: MountParams,
    pub signing: SigningParams,
    pub diagnostics: DiagnosticsParams,
}

/// The default FCU link: bind 127.0.0.1:14550, talk to an autopilot (SITL, `plume_sim`) on
/// 127.0.0.1:14555.
pub const DEFAULT_FCU_URL: &str = "udp://127.0.0.1:14550@127.0.0.1:14555";

impl Default for BridgeParams {
    fn default() -> Self {
        BridgeParams {
            fcu_url: DEFAULT_FCU_URL.into(),
            gcs_url: String::new(),
            system_id: 1,
            component_id: 191,
            tgt_system: 1,
            tgt_component: 1,
            mavlink_version: 0,
            conn: ConnParams::default(),
            cmd: CmdParams::default(),
            setpoint_velocity: SetpointVelocityParams::default(),
            safety: GuardParams::default(),
            local_position: LocalPositionParams::default(),
            global_position: FrameIdParams { frame_id: "map".into() },
            imu: FrameIdParams { frame_id: "base_link".into() },
            mount: MountParams::default(),
            signing: SigningParams::default(),
            diagnostics: DiagnosticsParams::default(),
        }
    }
}

impl Default for FrameIdParams {
    fn default() -> Self {
        FrameIdParams { frame_id: "base_link".into() }
    }
}

/// MAV_TYPE by name (the ones a companion heartbeat plausibly uses).
pub fn mav_type_from_name(name: &str) -> Option<MavType> {
    let up = name.trim().to_ascii_uppercase();
    Some(match up.strip_prefix("MAV_TYPE_").unwrap_or(&up) {
        "GENERIC" => MavType::MAV_TYPE_GENERIC,
        "FIXED_WING" => MavType::MAV_TYPE_FIXED_WING,
        "QUADROTOR" => MavType::MAV_TYPE_QUADROTOR,
        "HELICOPTER" => MavType::MAV_TYPE_HELICOPTER,
        "GCS" => MavType::MAV_TYPE_GCS,
        "HEXAROTOR" => MavType::MAV_TYPE_HEXAROTOR,
        "OCTOROTOR" => MavType::MAV_TYPE_OCTOROTOR,
        "ONBOARD_CONTROLLER" => MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        _ => return None,
    })
}

/// Everything the node needs, checked.
#[derive(Debug, Clone)]
pub struct BridgeConfig {
    pub fcu: ConnectionUrl,
    pub gcs: Option<ConnectionUrl>,
    /// Own ids on the FCU link (`?ids=` overrides the parameters).
    pub system_id: u8,
    pub component_id: u8,
    pub version: VersionPolicy,
    pub system: SystemConfig,
    pub commands: CommandConfig,
    pub setpoint_frame: SetpointFrame,
    pub guard: GuardParams,
    pub frames: TelemetryFrames,
    pub gimbal_manager: bool,
    pub signing: Option<(SigningKey, u8)>,
    pub diagnostics_period_s: f64,
}

fn id(key: &str, v: i64) -> Result<u8, (String, String)> {
    u8::try_from(v).ok().filter(|&i| i > 0).ok_or_else(|| (key.to_owned(), format!("expected a MAVLink id in 1..=255, got {v}")))
}

impl BridgeParams {
    /// The checked configuration; `Err((parameter, what was expected))`.
    pub fn config(&self) -> Result<BridgeConfig, (String, String)> {
        let fcu = ConnectionUrl::parse(&self.fcu_url).map_err(|e| ("fcu_url".to_owned(), e.to_string()))?;
        let gcs =
            if self.gcs_url.trim().is_empty() { None } else { Some(ConnectionUrl::parse(&self.gcs_url).map_err(|e| ("gcs_url".to_owned(), e.to_string()))?) };
        let (mut system_id, mut component_id) = (id("system_id", self.system_id)?, id("component_id", self.component_id)?);
        if let Some(ids) = fcu.ids {
            system_id = ids.system;
            component_id = ids.component;
        }
        let tgt_system = id("tgt_system", self.tgt_system)?;
        let tgt_component = id("tgt_component", self.tgt_component)?;
        let version = VersionPolicy::from_param(self.mavlink_version).map_err(|e| ("mavlink_version".to_owned(), e))?;
        let heartbeat_mav_type = mav_type_from_name(&self.conn.heartbeat_mav_type).ok_or_else(|| {
            (
                "conn.heartbeat_mav_type".to_owned(),
                format!("expected a MAV_TYPE such as ONBOARD_CONTROLLER, GCS, GENERIC; got '{}'", self.conn.heartbeat_mav_type),
            )
        })?;
        let system = SystemConfig {
            tgt_system,
            tgt_component,
            conn_timeout_s: self.conn.timeout,
            heartbeat_rate_hz: self.conn.heartbeat_rate,
            heartbeat_mav_type,
            ..SystemConfig::default()
        };
        system.validate().map_err(|e| ("conn".to_owned(), e.to_string()))?;
        let commands = CommandConfig {
            timeout_s: self.cmd.command_ack_timeout,
            use_comp_id_system_control: self.cmd.use_comp_id_system_control,
            tgt_system,
            tgt_component,
        };
        let setpoint_frame =
            SetpointFrame::from_param(&self.setpoint_velocity.mav_frame).map_err(|e| ("setpoint_velocity.mav_frame".to_owned(), e.to_string()))?;
        self.safety.validate().map_err(|e| ("safety".to_owned(), e))?;
        let signing = if self.signing.key_file.is_empty() {
            None
        } else {
            let key = SigningKey::from_file(Path::new(&self.signing.key_file)).map_err(|e| ("signing.key_file".to_owned(), e.to_string()))?;
            let link_id =
                u8::try_from(self.signing.link_id).map_err(|_| ("signing.link_id".to_owned(), format!("expected 0..=255, got {}", self.signing.link_id)))?;
            Some((key, link_id))
        };
        if signing.is_some() && version == VersionPolicy::V1 {
            return Err(("mavlink_version".to_owned(), "signing needs MAVLink 2: set mavlink_version to 2 or 0 (auto)".to_owned()));
        }
        Ok(BridgeConfig {
            fcu,
            gcs,
            system_id,
            component_id,
            version,
            system,
            commands,
            setpoint_frame,
            guard: self.safety.clone(),
            frames: TelemetryFrames {
                local: self.local_position.frame_id.clone(),
                body: self.local_position.child_frame_id.clone(),
                global: self.global_position.frame_id.clone(),
                imu: self.imu.frame_id.clone(),
                mount: self.mount.frame_id.clone(),
            },
            gimbal_manager: self.mount.gimbal_manager,
            signing,
            diagnostics_period_s: self.diagnostics.period_s,
        })
    }
}

impl NodeParams for BridgeParams {
    /// Read at start-up, and read-only: a link cannot be re-opened under a running flight. Live:
    /// the setpoint guard's `safety.*`, its limits and timeout only down from (and back up to)
    /// their start-up values, the vehicle's envelope.
    fn specs() -> Vec<ParamSpec> {
        vec![
            ParamSpec::new("fcu_url", "MAVROS-style URL of the flight controller link (udp://, udp-b://, tcp://, tcp-l://, serial://, /dev/...)").read_only(),
            ParamSpec::new("gcs_url", "URL of a ground station to forward all traffic to (empty: none)").read_only(),
            ParamSpec::new("system_id", "own MAVLink system id").integer_range(1, 255).read_only(),
            ParamSpec::new("component_id", "own MAVLink component id (191: onboard computer)").integer_range(1, 255).read_only(),
            ParamSpec::new("tgt_system", "the FCU's system id").integer_range(1, 255).read_only(),
            ParamSpec::new("tgt_component", "the FCU's component id").integer_range(1, 255).read_only(),
            ParamSpec::new("mavlink_version", "what is sent: 0 = auto (1 until 2 is heard), 1 or 2").integer_range(0, 2).read_only(),
            ParamSpec::new("conn.timeout", "seconds without a heartbeat until connected = false").double_range(0.1, 600.0).read_only(),
            ParamSpec::new("conn.heartbeat_rate", "companion heartbeat rate, Hz (0: none)").double_range(0.0, 50.0).read_only(),
            ParamSpec::new("conn.heartbeat_mav_type", "MAV_TYPE of the companion heartbeat").read_only(),
            ParamSpec::new("cmd.command_ack_timeout", "seconds to wait for a COMMAND_ACK").double_range(0.1, 60.0).read_only(),
            ParamSpec::new("cmd.use_comp_id_system_control", "send commands to component 250").read_only(),
            ParamSpec::new("setpoint_velocity.mav_frame", "LOCAL_NED (cmd_vel in ENU) or BODY_NED (cmd_vel in FLU)").read_only(),
            ParamSpec::new("safety.timeout_s", "setpoint watchdog, s").double_range(0.01, 3.0).capped_at_startup(),
            ParamSpec::new("safety.max_horizontal_mps", "horizontal speed limit (norm), m/s").double_range(0.01, 50.0).capped_at_startup(),
            ParamSpec::new("safety.max_vertical_mps", "vertical speed limit, m/s").double_range(0.01, 50.0).capped_at_startup(),
            ParamSpec::new("safety.max_yaw_rate_radps", "yaw-rate limit, rad/s").double_range(0.001, 20.0).capped_at_startup(),
            ParamSpec::new("safety.stream_rate_hz", "setpoint re-send rate, Hz").double_range(2.01, 100.0),
            ParamSpec::new("local_position.frame_id", "frame of local_position/pose and velocity_local").read_only(),
            ParamSpec::new("local_position.child_frame_id", "the body frame").read_only(),
            ParamSpec::new("global_position.frame_id", "frame of global_position/global").read_only(),
            ParamSpec::new("imu.frame_id", "frame of imu/data").read_only(),
            ParamSpec::new("mount.frame_id", "frame of mount_control/orientation").read_only(),
            ParamSpec::new("mount.gimbal_manager", "send GIMBAL_MANAGER_SET_PITCHYAW instead of DO_MOUNT_CONTROL").read_only(),
            ParamSpec::new("signing.key_file", "MAVLink 2 signing key file (64 hex digits); empty: no signing").read_only(),
            ParamSpec::new("signing.link_id", "link id of outgoing signatures").integer_range(0, 255).read_only(),
            ParamSpec::new("diagnostics.period_s", "/diagnostics period, s").double_range(0.1, 60.0).read_only(),
        ]
    }

    fn validate(&self) -> Result<(), (String, String)> {
        self.config().map(|_| ())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_mavros_like() {
        let c = BridgeParams::default().config().unwrap();
        assert_eq!((c.system_id, c.component_id), (1, 191));
        assert_eq!((c.system.tgt_system, c.system.tgt_component), (1, 1));
        assert!(c.fcu.is_loopback_only());
        assert!(c.gcs.is_none() && c.signing.is_none());
        assert_eq!(c.version, VersionPolicy::Auto);
        assert_eq!(c.setpoint_frame, SetpointFrame::LocalNed);
    }

    #[test]
    fn errors_name_the_parameter() {
        let bad = |f: fn(&mut BridgeParams)| {
            let mut p = BridgeParams::default();
            f(&mut p);
            p.config().unwrap_err().0
        };
        assert_eq!(bad(|p| p.fcu_url = "udp://127.0.0.1:14551@14555".into()), "fcu_url");
        assert_eq!(bad(|p| p.gcs_url = "bogus://x".into()), "gcs_url");
        assert_eq!(bad(|p| p.tgt_system = 0), "tgt_system");
        assert_eq!(bad(|p| p.mavlink_version = 3), "mavlink_version");
        assert_eq!(bad(|p| p.conn.heartbeat_mav_type = "SUBMARINE".into()), "conn.heartbeat_mav_type");
        assert_eq!(bad(|p| p.setpoint_velocity.mav_frame = "GLOBAL".into()), "setpoint_velocity.mav_frame");
        assert_eq!(bad(|p| p.signing.key_file = "/nonexistent/key".into()), "signing.key_file");
        assert_eq!(bad(|p| p.safety.timeout_s = 5.0), "safety");
    }

    #[test]
    fn url_ids_override_own_ids() {
        let p = BridgeParams { fcu_url: "udp://127.0.0.1:14550@127.0.0.1:14555/?ids=2,195".into(), ..BridgeParams::default() };
        let c = p.config().unwrap();
        assert_eq!((c.system_id, c.component_id), (2, 195));
    }
}
