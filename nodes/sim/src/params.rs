//! The `plume_sim` node's parameters: one typed struct, sections per concern, loaded from
//! `params/sim.yaml` plus a scenario file (`params/scenarios/*.yaml`) and `-p` overrides.

use crate::autopilot::AutopilotParams;
use crate::camera::CameraParams;
use crate::geo::Home;
use crate::observer::ObserverParams;
use crate::plume::PlumeParams;
use crate::vehicle::VehicleParams;
use crate::wind::WindParams;
use crate::world::{StartParams, WorldConfig};
use plume_runtime::{NodeParams, ParamSpec};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClockParams {
    /// Publish `/clock` (rosgraph_msgs/Clock) and stamp everything with simulated time; the other
    /// nodes then run with `use_sim_time:=true`.
    pub publish: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MavlinkParams {
    /// UDP address the autopilot listens on (127.0.0.1 only), as ArduPilot SITL's `--serial0 udpin:`.
    pub bind: String,
    /// Where to send until a peer has spoken ("" = wait for a peer), as SITL's `udpclient:`/MAVProxy's `--out`.
    pub remote: String,
}

impl Default for MavlinkParams {
    fn default() -> Self {
        MavlinkParams { bind: "127.0.0.1:14555".into(), remote: String::new() }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RenderParams {
    /// Publish `camera/image_raw` and `camera/camera_info`.
    pub enabled: bool,
    /// 0: the default look; any other value: a randomised look drawn from this seed.
    pub look_seed: i64,
    /// Column density that counts as dense smoke in ground-truth masks, kg/m².
    pub mask_threshold_kgpm2: f64,
    pub frame_id: String,
    /// The smoke's own texture (`Look::smoke_texture`, 0–1) in place of the look's; negative:
    /// the look's (0 for the default look, the one the shipped models were trained on). Optical
    /// flow needs it: smooth puffs give nothing to track.
    pub smoke_texture: f64,
    /// The texture is drawn only while the gimbal's pitch is at or below this, degrees (0: at
    /// every pitch). The full mission uses −45: textured from above for the flow, smooth in the
    /// plume, where the shipped segmentation model (trained on smooth smoke) finds no segment in
    /// textured smoke (docs/results.md, "Full mission").
    pub smoke_texture_max_pitch_deg: f64,
}

impl Default for RenderParams {
    fn default() -> Self {
        RenderParams {
            enabled: true,
            look_seed: 0,
            mask_threshold_kgpm2: crate::render::DEFAULT_MASK_THRESHOLD_KGPM2,
            frame_id: "camera_optical_frame".into(),
            smoke_texture: -1.0,
            smoke_texture_max_pitch_deg: 0.0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunParams {
    /// Stop after this much simulated time, s (0: run until SIGINT/SIGTERM).
    pub duration_s: f64,
    /// Stop when the vehicle is within this horizontal distance of the source, m (0: never) — the
    /// paper's "reached the source region".
    pub stop_at_source_m: f64,
    /// Directory for the run report (`report.json`, `timeseries.csv`, `observer.png`, `observer.json`); "" = none.
    pub report_dir: String,
    /// Controller label written into the report and `sim/metrics` (the sim cannot know it).
    pub controller: String,
    /// "": the observer scores whenever the vehicle is flown (GUIDED/OFFBOARD, airborne).
    /// "TRACKING": from the first `supervisor/state` in TRACKING on — a full mission's in-plume
    /// phase, as `plume_eval --mission full` scores it.
    pub score_from: String,
}

impl Default for RunParams {
    fn default() -> Self {
        RunParams { duration_s: 0.0, stop_at_source_m: 0.0, report_dir: String::new(), controller: String::new(), score_from: String::new() }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimParams {
    /// Label of the wind scenario (the scenario file sets it with the wind).
    pub scenario: String,
    pub seed: i64,
    /// Simulated seconds per wall second (1: real time); 0: as fast as possible (needs clock.publish).
    pub real_time_factor: f64,
    pub physics_rate_hz: f64,
    pub ground_truth_rate_hz: f64,
    /// `sim/plume_map` (the observer image as a map, 64 kB) per second; 0: not published.
    pub plume_map_rate_hz: f64,
    /// Seconds of plume released before t = 0 (negative: one plume lifetime).
    pub spin_up_s: f64,
    pub clock: ClockParams,
    pub run: RunParams,
    pub wind: WindParams,
    pub plume: PlumeParams,
    pub vehicle: VehicleParams,
    pub camera: CameraParams,
    pub home: Home,
    pub start: StartParams,
    pub mavlink: MavlinkParams,
    pub autopilot: AutopilotParams,
    pub render: RenderParams,
    pub observer: ObserverParams,
}

impl Default for SimParams {
    fn default() -> Self {
        SimParams {
            scenario: "S".into(),
            seed: 1,
            real_time_factor: 1.0,
            physics_rate_hz: 100.0,
            ground_truth_rate_hz: 10.0,
            plume_map_rate_hz: 1.0,
            spin_up_s: -1.0,
            clock: ClockParams::default(),
            run: RunParams::default(),
            wind: WindParams::default(),
            plume: PlumeParams::default(),
            vehicle: VehicleParams::default(),
            camera: CameraParams::default(),
            home: Home::default(),
            start: StartParams::default(),
            mavlink: MavlinkParams::default(),
            autopilot: AutopilotParams::default(),
            render: RenderParams::default(),
            observer: ObserverParams::default(),
        }
    }
}

impl SimParams {
    pub fn world_config(&self) -> WorldConfig {
        WorldConfig {
            wind: self.wind.clone(),
            plume: self.plume.clone(),
            vehicle: self.vehicle.clone(),
            camera: self.camera.clone(),
            start: self.start.clone(),
            spin_up_s: self.spin_up_s,
        }
    }
}

fn loopback(key: &str, addr: &str, allow_empty: bool) -> Result<(), (String, String)> {
    if allow_empty && addr.is_empty() {
        return Ok(());
    }
    match addr.parse::<std::net::SocketAddr>() {
        Ok(a) if a.ip().is_loopback() => Ok(()),
        Ok(a) => Err((key.into(), format!("the simulator only talks on loopback (127.0.0.1), got {a}"))),
        Err(_) => Err((key.into(), format!("expected an address like 127.0.0.1:14555, got '{addr}'"))),
    }
}

/// Dotted names of every parameter of `v` (a serialised parameter struct).
fn flat_names(prefix: &str, v: &serde_json::Value, out: &mut Vec<String>) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, v) in m {
                flat_names(&if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") }, v, out);
            }
        }
        _ => out.push(prefix.to_owned()),
    }
}

impl NodeParams for SimParams {
    /// The listed specs, and every other parameter read-only: apart from `real_time_factor`,
    /// `camera.rate_hz` and `ground_truth_rate_hz`, the simulator takes its parameters at
    /// start-up only (they shape the world, the vehicle and the run).
    fn specs() -> Vec<ParamSpec> {
        let mut specs = Self::listed_specs();
        let mut names = Vec::new();
        flat_names("", &serde_json::to_value(SimParams::default()).unwrap_or_default(), &mut names);
        for name in names {
            if !specs.iter().any(|s| s.name == name) {
                let name: &'static str = Box::leak(name.into_boxed_str());
                specs.push(ParamSpec::new(name, "start-up only; see params/sim.yaml and docs/simulator.md").read_only());
            }
        }
        specs
    }

    fn validate(&self) -> Result<(), (String, String)> {
        if !matches!(self.run.score_from.as_str(), "" | "TRACKING") {
            return Err(("run.score_from".into(), format!("expected \"\" or TRACKING, got '{}'", self.run.score_from)));
        }
        if self.real_time_factor == 0.0 && !self.clock.publish {
            return Err((
                "real_time_factor".into(),
                "0 (as fast as possible) needs clock.publish:=true, or the other nodes' time runs away from the simulation".into(),
            ));
        }
        loopback("mavlink.bind", &self.mavlink.bind, false)?;
        loopback("mavlink.remote", &self.mavlink.remote, true)?;
        crate::wind::WindModel::new(&self.wind).map_err(|e| ("wind".into(), e.to_string()))?;
        self.plume.validate().map_err(|e| ("plume".into(), e.to_string()))?;
        self.vehicle.validate().map_err(|e| ("vehicle".into(), e))?;
        self.camera.validate().map_err(|e| ("camera".into(), e))?;
        self.home.validate().map_err(|e| ("home".into(), e))?;
        self.autopilot.validate().map_err(|e| ("autopilot".into(), e))?;
        self.observer.validate().map_err(|e| ("observer".into(), e.to_string()))?;
        Ok(())
    }
}

impl SimParams {
    fn listed_specs() -> Vec<ParamSpec> {
        vec![
            ParamSpec::new("scenario", "label of the wind scenario, written into reports").read_only(),
            ParamSpec::new("seed", "random seed of the plume's turbulence and the look").integer_range(0, i64::MAX).read_only(),
            ParamSpec::new("real_time_factor", "simulated seconds per wall second; 0 = as fast as possible (needs clock.publish)").double_range(0.0, 100.0),
            ParamSpec::new("physics_rate_hz", "vehicle, autopilot and plume step rate").double_range(20.0, 1000.0).read_only(),
            ParamSpec::new("ground_truth_rate_hz", "sim/ground_truth and sim/metrics rate").double_range(0.1, 100.0),
            ParamSpec::new("plume_map_rate_hz", "sim/plume_map rate (the observer image as a nav_msgs/OccupancyGrid); 0: off")
                .double_range(0.0, 10.0)
                .read_only(),
            ParamSpec::new("spin_up_s", "seconds of plume released before t = 0 (negative: one lifetime)").double_range(-1.0, 3600.0).read_only(),
            ParamSpec::new("clock.publish", "publish /clock and stamp with simulated time").read_only(),
            ParamSpec::new("run.duration_s", "stop after this much simulated time (0: until stopped)").double_range(0.0, 1e6).read_only(),
            ParamSpec::new("run.stop_at_source_m", "stop when this close (horizontally) to the source (0: never)").double_range(0.0, 1000.0).read_only(),
            ParamSpec::new("run.report_dir", "directory for report.json, timeseries.csv, observer.png and observer.json (empty: none)").read_only(),
            ParamSpec::new("run.controller", "controller label for the report").read_only(),
            ParamSpec::new("run.score_from", "\"\": score while flown; TRACKING: from the supervisor's first TRACKING on").read_only(),
            ParamSpec::new("wind.base_mps", "constant wind [x, y, z], m/s (ENU)").read_only(),
            ParamSpec::new("wind.sine_x", "crosswind sinusoids [amplitude_mps, frequency_hz, phase_rad, ...]").double_array().read_only(),
            ParamSpec::new("wind.sine_y", "streamwise sinusoids (triples)").double_array().read_only(),
            ParamSpec::new("wind.sine_z", "vertical sinusoids (triples)").double_array().read_only(),
            ParamSpec::new("wind.series.t_s", "time series sample times, s (non-decreasing)").double_array().read_only(),
            ParamSpec::new("wind.series.x_mps", "time series, x (added to the rest)").double_array().read_only(),
            ParamSpec::new("wind.series.y_mps", "time series, y").double_array().read_only(),
            ParamSpec::new("wind.series.z_mps", "time series, z").double_array().read_only(),
            ParamSpec::new("plume.source_m", "source position, ENU m from home").read_only(),
            ParamSpec::new("plume.release_rate_hz", "puffs per second").double_range(0.1, 1000.0).read_only(),
            ParamSpec::new("plume.sigma0_m", "initial puff radius").double_range(0.01, 10.0).read_only(),
            ParamSpec::new("plume.growth_m2ps", "puff variance growth gamma, m^2/s").double_range(0.0, 10.0).read_only(),
            ParamSpec::new("plume.lifetime_s", "puff lifetime").double_range(1.0, 3600.0).read_only(),
            ParamSpec::new("plume.source_kgps", "smoke mass released per second").double_range(1e-6, 100.0).read_only(),
            ParamSpec::new("plume.meander.sigma_mps", "meander OU std per axis [x, y, z], m/s").read_only(),
            ParamSpec::new("plume.meander.tau_s", "meander correlation time").double_range(0.01, 1000.0).read_only(),
            ParamSpec::new("plume.relative.sigma_mps", "relative-dispersion OU std per axis, m/s").read_only(),
            ParamSpec::new("plume.relative.tau_s", "relative-dispersion correlation time").double_range(0.01, 1000.0).read_only(),
            ParamSpec::new("camera.width", "image width, px").integer_range(16, 4096).read_only(),
            ParamSpec::new("camera.height", "image height, px").integer_range(16, 4096).read_only(),
            ParamSpec::new("camera.fx_px", "focal length x, px").double_range(1.0, 1e5).read_only(),
            ParamSpec::new("camera.fy_px", "focal length y, px").double_range(1.0, 1e5).read_only(),
            ParamSpec::new("camera.rate_hz", "frame rate").double_range(0.1, 240.0),
            ParamSpec::new("camera.offset_m", "camera position on the vehicle, body FLU m").read_only(),
            ParamSpec::new("home.latitude_deg", "home latitude").double_range(-89.0, 89.0).read_only(),
            ParamSpec::new("home.longitude_deg", "home longitude").double_range(-180.0, 180.0).read_only(),
            ParamSpec::new("home.altitude_m", "home altitude AMSL").read_only(),
            ParamSpec::new("start.position_m", "start position, ENU m from home").read_only(),
            ParamSpec::new("start.yaw_rad", "start heading, ENU rad").read_only(),
            ParamSpec::new("start.gimbal_pitch_deg", "start gimbal pitch, deg (0 forward, -90 down)").double_range(-90.0, 0.0).read_only(),
            ParamSpec::new("start.airborne", "start hovering, armed, in GUIDED (else disarmed on the ground)").read_only(),
            ParamSpec::new("start.mode", "drawn starts: in_plume (tracking runs) or above (the full mission: high above the plume, gimbal down)").read_only(),
            ParamSpec::new("render.smoke_texture", "the smoke's texture 0-1 in place of the look's (negative: the look's)").double_range(-1.0, 1.0).read_only(),
            ParamSpec::new("render.smoke_texture_max_pitch_deg", "the texture only while the gimbal pitch is at or below this (0: always)")
                .double_range(-90.0, 0.0)
                .read_only(),
            ParamSpec::new("autopilot.airborne_mode", "mode of an airborne start: empty = GUIDED (PX4: AUTO.LOITER), or a hold mode such as LOITER")
                .read_only(),
            ParamSpec::new("mavlink.bind", "UDP address of the autopilot endpoint (loopback)").read_only(),
            ParamSpec::new("mavlink.remote", "UDP address to send to before a peer speaks (empty: none)").read_only(),
            ParamSpec::new("render.enabled", "publish camera/image_raw and camera_info").read_only(),
            ParamSpec::new("render.look_seed", "0: default look; else a randomised look from this seed").integer_range(0, i64::MAX).read_only(),
            ParamSpec::new("render.mask_threshold_kgpm2", "column density of dense smoke in masks, kg/m^2").double_range(1e-9, 10.0).read_only(),
            ParamSpec::new("render.frame_id", "frame_id of camera images").read_only(),
        ]
    }
}
