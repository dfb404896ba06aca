//! The node's loop body without DDS or sockets: one physics step of the world, the autopilot fed
//! with the MAVLink messages that arrived, the camera, ground truth and observer metrics on their
//! schedules. The binary (`main.rs`) moves bytes between this and UDP/DDS; tests drive it directly.

use crate::appearance::Look;
use crate::autopilot::{Autopilot, AutopilotEvent, Behaviour, Outgoing, UnknownCommand};
use crate::camera::Intrinsics;
use crate::metrics::{MetricsRun, Sample};
use crate::observer::{ObserverError, TopDown};
use crate::params::SimParams;
use crate::render::Renderer;
use crate::rng::Rng;
use crate::world::{World, WorldError};
use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::MavHeader;
use plume_interfaces::builtin_interfaces::Time;
use plume_interfaces::geometry_msgs::{Point, Vector3};
use plume_interfaces::nav_msgs::OccupancyGrid;
use plume_interfaces::plume_msgs::{SimGroundTruth, TrackingMetrics};
use plume_interfaces::sensor_msgs::{CameraInfo, Image, RegionOfInterest};
use plume_interfaces::std_msgs::Header;
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error(transparent)]
    World(#[from] WorldError),
    #[error("{0}")]
    Invalid(String),
    #[error(transparent)]
    Observer(#[from] ObserverError),
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
}

/// Why a run ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Finished {
    Duration,
    SourceReached,
}

impl Finished {
    pub fn as_str(&self) -> &'static str {
        match self {
            Finished::Duration => "duration reached",
            Finished::SourceReached => "source region reached",
        }
    }
}

/// What one step produced, for the binary to send.
#[derive(Debug, Default)]
pub struct StepOutputs {
    pub mavlink: Vec<Outgoing>,
    /// A camera frame was rendered this step (`SimCore::image`).
    pub frame: bool,
    pub ground_truth: Option<SimGroundTruth>,
    pub metrics: Option<TrackingMetrics>,
    pub plume_map: Option<OccupancyGrid>,
    pub finished: Option<Finished>,
}

pub struct SimCore {
    p: SimParams,
    world: World,
    autopilot: Autopilot,
    renderer: Renderer,
    look: Look,
    intrinsics: Intrinsics,
    metrics: MetricsRun,
    last_sample: Option<Sample>,
    /// The observer samples only while this holds ([`SimCore::set_scoring`]).
    scoring: bool,
    dt_s: f64,
    steps: u64,
    frames: u64,
    camera: FrameSchedule,
    next_truth_s: f64,
    next_map_s: f64,
    rgb: Vec<u8>,
}

/// The camera's frame times: due at t = 0, then every period on a fixed grid; after a gap (a step
/// longer than the period) the grid restarts from the late frame instead of bursting.
#[derive(Debug, Clone)]
pub struct FrameSchedule {
    period_s: f64,
    next_s: f64,
}

impl FrameSchedule {
    pub fn new(rate_hz: f64) -> FrameSchedule {
        FrameSchedule { period_s: 1.0 / rate_hz, next_s: 0.0 }
    }

    /// A new rate from the frame after the next one (the next stays where it was scheduled).
    pub fn set_rate(&mut self, rate_hz: f64) {
        self.period_s = 1.0 / rate_hz;
    }

    /// Whether a frame is due at `t_s` (and if so, the next one is scheduled).
    pub fn due(&mut self, t_s: f64) -> bool {
        if t_s + 1e-9 < self.next_s {
            return false;
        }
        self.next_s += self.period_s;
        if self.next_s < t_s {
            self.next_s = t_s + self.period_s;
        }
        true
    }
}

/// Seed stream of the look, apart from the plume's.
const LOOK_STREAM: u64 = 0x4c4f_4f4b;

impl SimCore {
    pub fn new(p: &SimParams) -> Result<SimCore, SimError> {
        let seed = u64::try_from(p.seed).map_err(|_| SimError::Invalid(format!("seed must be >= 0, got {}", p.seed)))?;
        let world = World::new(&p.world_config(), seed)?;
        let mut world = world;
        let mut autopilot = Autopilot::new(&p.autopilot, &p.home).map_err(SimError::Invalid)?;
        // airborne: armed and holding in GUIDED (PX4: AUTO.LOITER) or autopilot.airborne_mode; on the ground: disarmed
        autopilot.reset(0.0, world.vehicle_mut());
        let intrinsics = *world.intrinsics();
        let mut look = if p.render.look_seed == 0 { Look::default() } else { Look::random(&mut Rng::derive(p.render.look_seed as u64, LOOK_STREAM)) };
        if p.render.smoke_texture >= 0.0 {
            look.smoke_texture = p.render.smoke_texture.min(1.0);
        }
        let metrics = MetricsRun::with_params(&p.scenario, &p.run.controller, p.observer.clone())?;
        Ok(SimCore {
            p: p.clone(),
            world,
            autopilot,
            renderer: Renderer::new(intrinsics),
            look,
            intrinsics,
            metrics,
            last_sample: None,
            scoring: true,
            dt_s: 1.0 / p.physics_rate_hz,
            steps: 0,
            frames: 0,
            camera: FrameSchedule::new(p.camera.rate_hz),
            next_truth_s: 0.0,
            next_map_s: 0.0,
            rgb: Vec::new(),
        })
    }

    pub fn params(&self) -> &SimParams {
        &self.p
    }
    pub fn world(&self) -> &World {
        &self.world
    }
    pub fn autopilot(&self) -> &Autopilot {
        &self.autopilot
    }
    pub fn metrics(&self) -> &MetricsRun {
        &self.metrics
    }
    pub fn time_s(&self) -> f64 {
        self.world.time_s()
    }
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// New camera and ground-truth rates at run time (the parameters `camera.rate_hz` and
    /// `ground_truth_rate_hz`), from the next frame and the next ground truth on.
    pub fn set_rates(&mut self, camera_rate_hz: f64, ground_truth_rate_hz: f64) {
        self.camera.set_rate(camera_rate_hz);
        self.p.camera.rate_hz = camera_rate_hz;
        self.p.ground_truth_rate_hz = ground_truth_rate_hz;
    }
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// An incoming MAVLink message; returns the replies.
    pub fn handle_mavlink(&mut self, header: &MavHeader, msg: &MavMessage) -> Vec<Outgoing> {
        let now = self.world.time_s();
        self.autopilot.handle(now, header, msg, self.world.vehicle_mut())
    }

    /// A COMMAND_LONG/INT whose command the dialect does not know (answered UNSUPPORTED).
    pub fn handle_unknown_command(&mut self, header: &MavHeader, c: &UnknownCommand) -> Vec<Outgoing> {
        self.autopilot.handle_unknown_command(header, c)
    }

    /// The autopilot's header for what the simulator sends.
    pub fn mavlink_header(&self) -> MavHeader {
        self.autopilot.header()
    }

    /// Human-readable autopilot events since the last call (mode changes, arming, timeouts).
    pub fn drain_events(&mut self) -> Vec<AutopilotEvent> {
        self.autopilot.drain_events()
    }

    /// Whether the vehicle is being flown by a companion computer now (the tracking phase as the
    /// simulator can see it): armed, airborne, in GUIDED (PX4: OFFBOARD).
    pub fn tracking(&self) -> bool {
        let flown = matches!(self.autopilot.mode().behaviour, Behaviour::Guided | Behaviour::Offboard);
        self.autopilot.armed() && flown && !self.world.vehicle().state().on_ground
    }

    /// Whether the observer scores the run (on by default, while the vehicle is flown): a full
    /// mission's harness turns it on when the supervisor enters TRACKING, so the figures are
    /// the in-plume phase's, as a tracking run's are.
    pub fn set_scoring(&mut self, on: bool) {
        self.scoring = on;
    }

    /// One physics step.
    pub fn step(&mut self, stamp: Time) -> StepOutputs {
        let mut out = StepOutputs::default();
        let now = self.world.time_s();
        out.mavlink = self.autopilot.tick(now, self.world.vehicle_mut());
        self.world.step(self.dt_s);
        self.steps += 1;
        let t = self.world.time_s();
        if self.p.render.enabled && self.camera.due(t) {
            let pose = self.world.camera_pose();
            let pitch = self.world.vehicle().state().gimbal_pitch_deg;
            if self.look.smoke_texture > 0.0 && pitch > self.p.render.smoke_texture_max_pitch_deg {
                let smooth = Look { smoke_texture: 0.0, ..self.look.clone() };
                self.renderer.render_rgb(self.world.plume(), &pose, &smooth, self.frames, &mut self.rgb);
            } else {
                self.renderer.render_rgb(self.world.plume(), &pose, &self.look, self.frames, &mut self.rgb);
            }
            self.frames += 1;
            out.frame = true;
        }
        if self.scoring && self.tracking() && self.metrics.is_due(t) {
            let pos = self.world.vehicle().state().pos;
            self.last_sample = Some(self.metrics.sample(t, pos, self.world.plume(), self.world.wind().mean_velocity()));
        }
        if t + 1e-9 >= self.next_truth_s {
            self.next_truth_s = t + 1.0 / self.p.ground_truth_rate_hz;
            out.ground_truth = Some(self.ground_truth(stamp));
            out.metrics = Some(self.metrics.to_msg(Header { stamp, frame_id: "map".into() }));
        }
        if self.p.plume_map_rate_hz > 0.0 && t + 1e-9 >= self.next_map_s {
            self.next_map_s = t + 1.0 / self.p.plume_map_rate_hz;
            let image = TopDown::from_plume(self.world.plume(), self.world.wind().mean_velocity(), &self.p.observer);
            out.plume_map = Some(image.occupancy(self.p.observer.threshold_kgpm2, Header { stamp, frame_id: "map".into() }));
        }
        let d = self.p.run.duration_s;
        if d > 0.0 && t + 1e-9 >= d {
            out.finished = Some(Finished::Duration);
        } else if self.p.run.stop_at_source_m > 0.0 && self.tracking() && self.distance_to_source_m() < self.p.run.stop_at_source_m {
            out.finished = Some(Finished::SourceReached);
        }
        out
    }

    /// The vehicle's horizontal distance to the source, m.
    pub fn distance_to_source_m(&self) -> f64 {
        let pos = self.world.vehicle().state().pos;
        let src = self.world.plume().source();
        (pos[0] - src[0]).hypot(pos[1] - src[1])
    }

    fn ground_truth(&self, stamp: Time) -> SimGroundTruth {
        let s = self.world.vehicle().state();
        let src = self.world.plume().source();
        let w = self.world.wind_now();
        let flow = self.world.flow_truth();
        let sample = self.last_sample.as_ref();
        SimGroundTruth {
            header: Header { stamp, frame_id: "map".into() },
            scenario: self.p.scenario.clone(),
            position: Point { x: s.pos[0], y: s.pos[1], z: s.pos[2] },
            velocity: Vector3 { x: s.vel[0], y: s.vel[1], z: s.vel[2] },
            yaw_rad: s.yaw,
            gimbal_pitch_deg: s.gimbal_pitch_deg,
            flight_mode: self.autopilot.mode_name().to_string(),
            armed: self.autopilot.armed(),
            source: Point { x: src[0], y: src[1], z: src[2] },
            wind: Vector3 { x: w[0], y: w[1], z: w[2] },
            flow_direction_enu_rad: flow.enu_rad,
            flow_direction_image_rad: flow.image_rad,
            puff_count: u32::try_from(self.world.plume().puffs().len()).unwrap_or(u32::MAX),
            concentration_kgpm3: self.world.plume().concentration(s.pos),
            inside_plume: sample.is_some_and(|x| x.inside),
            distance_to_mean_line_m: sample.and_then(|x| x.d_m_m).unwrap_or(f64::NAN),
        }
    }

    /// The last rendered frame as `sensor_msgs/Image` (rgb8).
    pub fn image(&self, stamp: Time) -> Image {
        let k = &self.intrinsics;
        Image {
            header: Header { stamp, frame_id: self.p.render.frame_id.clone() },
            height: k.height,
            width: k.width,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: k.width * 3,
            data: self.rgb.clone(),
        }
    }

    /// `sensor_msgs/CameraInfo` of the camera (plumb-bob, no distortion).
    pub fn camera_info(&self, stamp: Time) -> CameraInfo {
        let k = &self.intrinsics;
        CameraInfo {
            header: Header { stamp, frame_id: self.p.render.frame_id.clone() },
            height: k.height,
            width: k.width,
            distortion_model: "plumb_bob".into(),
            d: vec![0.0; 5],
            k: [k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0],
            r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p: [k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0],
            binning_x: 0,
            binning_y: 0,
            roi: RegionOfInterest::default(),
        }
    }

    /// Writes `report.json`, `timeseries.csv` and the observer's view at the end of the run
    /// (`observer.png`, `observer.json`: `observer::write_snapshot`) into `dir` (created if
    /// missing); `scripts/plot_eval.py run DIR` draws them as `topdown.png`.
    pub fn write_report(&self, dir: &Path) -> Result<(), SimError> {
        std::fs::create_dir_all(dir).map_err(|source| SimError::Io { path: dir.display().to_string(), source })?;
        self.metrics.write_report(&dir.join("report.json"))?;
        self.metrics.write_csv(&dir.join("timeseries.csv"))?;
        let w = self.world.wind().mean_velocity();
        let image = crate::observer::TopDown::from_plume(self.world.plume(), w, &self.p.observer);
        let photo = self.metrics.photo().and_then(|p| p.last.as_ref());
        crate::observer::write_snapshot(dir, &image, photo, &self.p.observer)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::{self as apm, MavFrame, PositionTargetTypemask};

    fn params(duration_s: f64) -> SimParams {
        let mut p = SimParams::default();
        p.run.duration_s = duration_s;
        p.camera.width = 64;
        p.camera.height = 48;
        p.camera.fx_px = 41.7;
        p.camera.fy_px = 41.7;
        p
    }

    fn run(core: &mut SimCore, seconds: f64) -> (usize, usize, Option<Finished>) {
        let (mut frames, mut truths) = (0, 0);
        for _ in 0..(seconds / core.dt_s()).round() as usize {
            let out = core.step(Time::default());
            frames += usize::from(out.frame);
            truths += usize::from(out.ground_truth.is_some());
            if out.finished.is_some() {
                return (frames, truths, out.finished);
            }
        }
        (frames, truths, None)
    }

    /// The first frame of a vehicle 20 m above the plume with the gimbal at `pitch_deg`.
    fn first_frame(texture: f64, max_pitch_deg: f64, pitch_deg: f64) -> Vec<u8> {
        let mut p = params(0.0);
        p.start.position_m = vec![0.0, 40.0, 20.0];
        p.start.gimbal_pitch_deg = pitch_deg;
        p.render.smoke_texture = texture;
        p.render.smoke_texture_max_pitch_deg = max_pitch_deg;
        let mut core = SimCore::new(&p).unwrap();
        while !core.step(Time::default()).frame {}
        core.image(Time::default()).data
    }

    #[test]
    fn the_smoke_texture_is_drawn_only_at_or_below_its_gimbal_pitch() {
        let smooth_down = first_frame(0.0, -45.0, -90.0);
        assert_ne!(first_frame(0.5, -45.0, -90.0), smooth_down, "looking down: textured");
        assert_ne!(first_frame(0.5, 0.0, -90.0), smooth_down, "0: at every pitch");
        assert_eq!(first_frame(0.5, -45.0, -30.0), first_frame(0.0, -45.0, -30.0), "above the limit: the look's smooth smoke");
        assert_ne!(first_frame(0.5, 0.0, -30.0), first_frame(0.0, 0.0, -30.0));
    }

    #[test]
    fn camera_and_ground_truth_rates_change_at_run_time() {
        let mut core = SimCore::new(&params(0.0)).unwrap();
        let (frames, truths, _) = run(&mut core, 1.0);
        assert!((29..=31).contains(&frames) && (9..=11).contains(&truths), "{frames} frames, {truths} ground truths in 1 s at 30 / 10 Hz");
        core.set_rates(10.0, 2.0);
        let (frames, truths, _) = run(&mut core, 2.0);
        assert!((19..=21).contains(&frames), "{frames} frames in 2 s at 10 Hz");
        assert!((3..=5).contains(&truths), "{truths} ground truths in 2 s at 2 Hz");
    }

    fn velocity_east(v: f32) -> MavMessage {
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(apm::SET_POSITION_TARGET_LOCAL_NED_DATA {
            vy: v,
            type_mask: PositionTargetTypemask::from_bits_retain(0x5C7),
            target_system: 1,
            target_component: 1,
            coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
            ..Default::default()
        })
    }

    #[test]
    fn schedules_camera_truth_metrics_and_the_end_of_a_run() {
        let mut core = SimCore::new(&params(2.0)).unwrap();
        assert!(core.tracking(), "starts hovering armed in GUIDED");
        let (frames, truths, end) = run(&mut core, 10.0);
        assert_eq!(end, Some(Finished::Duration));
        assert!((core.time_s() - 2.0).abs() < 1e-6);
        // frames are due at k/30 s, k = 0..=60 (both ends of the 2 s); ground truth every 0.1 s
        assert_eq!((frames, truths), (61, 20), "30 Hz camera, 10 Hz ground truth");
        assert_eq!(core.metrics().samples().len(), 10, "5 Hz observer while tracking");
        let img = core.image(Time::default());
        assert_eq!((img.width, img.height, img.step, img.data.len()), (64, 48, 192, 64 * 48 * 3));
        assert_eq!(core.camera_info(Time::default()).k, [41.7, 0.0, 32.0, 0.0, 41.7, 24.0, 0.0, 0.0, 1.0]);
    }

    #[test]
    fn an_airborne_start_in_a_hold_mode_is_not_tracked_until_guided() {
        let mut p = params(2.0);
        p.autopilot.airborne_mode = "LOITER".into();
        let mut core = SimCore::new(&p).unwrap();
        assert_eq!(core.autopilot.mode_name(), "LOITER");
        assert!(core.autopilot.armed() && !core.tracking(), "armed, hovering, not flown by the companion");
        run(&mut core, 1.0);
        assert!(core.metrics().samples().is_empty(), "no metrics before GUIDED");
        for (mode, why) in [("AUTO", "not a mode that holds"), ("WARP", "no such ardupilot mode"), ("RTL", "not a mode that holds")] {
            p.autopilot.airborne_mode = mode.into();
            let e = p.autopilot.validate().unwrap_err();
            assert!(e.contains(why), "{mode}: {e}");
        }
        p.autopilot.flavour = crate::autopilot::Flavour::Px4;
        p.autopilot.airborne_mode = "POSCTL".into();
        p.autopilot.validate().unwrap();
    }

    #[test]
    fn mavlink_setpoints_fly_the_vehicle_and_the_run_stops_at_the_source() {
        let mut p = params(0.0);
        p.start.position_m = vec![8.0, 0.0, 3.0];
        p.run.stop_at_source_m = 5.0;
        let mut core = SimCore::new(&p).unwrap();
        let header = MavHeader { system_id: 255, component_id: 190, sequence: 0 };
        let mut end = None;
        for _ in 0..600 {
            core.handle_mavlink(&header, &velocity_east(-2.0));
            let (_, _, e) = run(&mut core, 0.05);
            if e.is_some() {
                end = e;
                break;
            }
        }
        assert_eq!(end, Some(Finished::SourceReached));
        assert!(core.distance_to_source_m() < 5.0);
        assert!(core.world().vehicle().state().vel[0] < -1.0, "flying west");
    }

    #[test]
    fn same_seed_same_run() {
        let trace = || {
            let mut core = SimCore::new(&params(3.0)).unwrap();
            let mut out = vec![];
            for _ in 0..300 {
                if let Some(g) = core.step(Time::default()).ground_truth {
                    out.push((g.position.x, g.position.y, g.concentration_kgpm3, g.wind.x));
                }
            }
            out
        };
        assert_eq!(trace(), trace());
    }
}
