//! One evaluation run in-process: the simulator (`SimCore`: world, autopilot, renderer, observer
//! metrics) stepped at its physics rate; each camera frame through perception (the shipped ONNX
//! model on the rendered RGB frame, or the ground-truth mask); the segment delivered to the
//! controller and the supervisor after the graph's pipeline latency; the nodes' own handlers
//! (`plume_controller::node`, `mission_supervisor::node`) react as the nodes do — a command for
//! each segment, forwarded by the supervisor at once — and their 20 Hz timers (each with its own
//! phase, as two processes are) repeat when nothing came; the supervisor's ENU setpoint turned into
//! the MAVLink message the bridge sends and handed to the autopilot. No DDS, no sockets: what the graph moves between processes is moved here by value.
//!
//! The full mission (`mission: full` in the supervisor's parameters) adds the descending phase:
//! perception in the mode the supervisor asks for (detect: boxes from the same model, or the
//! ground-truth mask's bounding box; segment as above), the flow node's own library
//! (`smoke_flow::node`) on the rendered frames with the boxes, the height and the heading (or,
//! with ideal perception, the true wind's direction as the flow), the supervisor's gimbal
//! commands as the bridge sends them, and the observer scoring only from TRACKING on.
//!
//! What the graph has and this loop leaves out: DDS transport jitter (its mean is in the latency),
//! frames perception drops when it falls behind (the node keeps up at ~29 of 30 Hz), the bridge's
//! own clamps (the supervisor already limits to the same 2.5 / 4 m/s), and, in a tracking run, the
//! gimbal command on entering tracking (the gimbal already faces forward at the start).
use std::collections::VecDeque;
use std::time::Instant;

use mavlink::dialects::ardupilotmega::{MavCmd, MavMessage, COMMAND_LONG_DATA};
use mavlink::MavHeader;
use mavlink_bridge::frames::{compass_hdg_deg, velocity_setpoint_local_ned};
use mavlink_bridge::mount::mount_message;
use mavlink_wire::modes::arducopter;
use mission_supervisor::machine::{State, DESCENT};
use mission_supervisor::node::{Publish, SupervisorNode};
use mission_supervisor::params::SupervisorParams;
use plume_controller::node::{ControllerNode, Step};
use plume_controller::params::ControllerParams;
use plume_controller::policy::{OnnxPolicy, Policy};
use plume_interfaces::builtin_interfaces::Time;
use plume_interfaces::geometry_msgs::{Point, Pose, PoseStamped, Quaternion, Twist, TwistStamped, Vector3};
use plume_interfaces::mavros_msgs::State as FcuState;
use plume_interfaces::plume_msgs::{SmokeFlow, SmokeSegment};
use plume_interfaces::sensor_msgs::Image;
use plume_interfaces::std_msgs::Header;
use plume_interfaces::vision_msgs::{Detection2D, Detection2DArray};
use plume_sim::autopilot::{heading_cdeg, yaw_enu_to_ned};
use plume_sim::metrics::Summary;
use plume_sim::params::SimParams;
use plume_sim::render::Renderer;
use plume_sim::sim::{FrameSchedule, SimCore};
use plume_sim::world::DrawnStart;
use serde::Serialize;
use smoke_flow::node::SmokeFlowNode;
use smoke_flow::params::FlowParams;
use smoke_perception::decode::{DecodeParams, Mask};
use smoke_perception::onnx::YoloModel;
use smoke_perception::pipeline::{detect_frame, segment_frame};
use smoke_perception::segment::{segment_msg, Chosen, POLICY_MASK_SIDE};

use crate::fidelity::Fidelity;

/// MAVLink ids the harness's "bridge" uses: MAVROS's companion defaults (system 1, component 191).
const BRIDGE_HEADER: MavHeader = MavHeader { system_id: 1, component_id: 191, sequence: 0 };

/// Ground-truth masks are rendered at the camera's resolution divided by this.
const IDEAL_MASK_SCALE: u32 = 2;

/// Seconds past the supervisor's duration after which a run that has not ended is stopped (it
/// should end in DONE at the duration; this only bounds a run that never starts tracking).
const OVERRUN_S: f64 = 30.0;

/// A full mission's allowance for the descent besides the search's and the survey's own limits, s
/// (the duration counts from TRACKING).
const DESCENT_ALLOWANCE_S: f64 = 120.0;

/// How camera frames become segments.
pub enum Perception<'a> {
    /// The rendered RGB frame through a YOLOv8 segmentation model, as `smoke_perception` does.
    Model { model: &'a mut YoloModel, decode: DecodeParams, detect: DecodeParams, min_area_px: usize },
    /// The simulator's ground-truth dense-smoke mask (`render.mask_threshold_kgpm2`), taken whole
    /// as one segment when it reaches `min_area_px` (of the camera's resolution). Rendered at half
    /// the camera's resolution (`IDEAL_MASK_SCALE`): a quarter of the cost, and the centroid of a
    /// segment of ≥ 200 px moves by well under a pixel of the camera image.
    Ideal { min_area_px: usize },
}

impl Perception<'_> {
    pub fn name(&self) -> &'static str {
        match self {
            Perception::Model { .. } => "model",
            Perception::Ideal { .. } => "ideal",
        }
    }
}

/// What a run needs besides its perception.
#[derive(Debug, Clone)]
pub struct RunSetup {
    pub sim: SimParams,
    pub controller: ControllerParams,
    pub supervisor: SupervisorParams,
    /// The flow node's (full mission, model perception).
    pub flow: FlowParams,
    /// Camera frame stamp → segment delivered to the controller and supervisor, s.
    pub latency_s: f64,
    /// The pilot's hand-over, s: 0 starts in GUIDED; later, the vehicle holds in LOITER until
    /// then and is switched to GUIDED (COMMAND_LONG DO_SET_MODE, as the bridge sends it) — what
    /// `launch_sim.sh` does once the graph is up (ArduPilot flavour only).
    pub handover_s: f64,
    /// With the model: also compare each frame's `smoke/mask` with the ground truth
    /// ([`crate::fidelity`]).
    pub mask_fidelity: bool,
}

/// Why a run ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum End {
    /// The supervisor ended the run (DONE): its duration, or smoke lost too long.
    Done(String),
    Failsafe(String),
    /// The simulator's stop at the source.
    SourceReached,
    /// Neither within the duration plus `OVERRUN_S`.
    Timeout,
}

impl End {
    /// The end's name, as results.json's key spells it.
    pub fn name(&self) -> &'static str {
        match self {
            End::Done(_) => "done",
            End::Failsafe(_) => "failsafe",
            End::SourceReached => "source_reached",
            End::Timeout => "timeout",
        }
    }
}

/// One observer's figures for the run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObserverSummary {
    pub method: &'static str,
    /// "τ 1.0" for a column observer, "photo" for the authors' method.
    pub label: String,
    /// Column observers: the threshold and its optical depth; the photo: none (Otsu per photo).
    pub threshold_kgpm2: Option<f64>,
    pub optical_depth: Option<f64>,
    /// The photo observer: the mean of its photos' Otsu thresholds, grey levels.
    pub otsu_threshold_grey: Option<f64>,
    pub summary: Summary,
}

/// Where one run's wall time went, s.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Timing {
    pub wall_s: f64,
    /// Physics, autopilot, observer and the camera's RGB rendering (`SimCore::step`).
    pub sim_s: f64,
    /// Ground-truth mask rendering (ideal perception).
    pub mask_s: f64,
    /// Model: letterbox + inference + decoding.
    pub perception_s: f64,
    pub inference_s: f64,
    /// Controller, supervisor and the setpoint hand-over.
    pub rest_s: f64,
}

impl std::ops::AddAssign for Timing {
    fn add_assign(&mut self, r: Timing) {
        self.wall_s += r.wall_s;
        self.sim_s += r.sim_s;
        self.mask_s += r.mask_s;
        self.perception_s += r.perception_s;
        self.inference_s += r.inference_s;
        self.rest_s += r.rest_s;
    }
}

/// A full mission's descending phase.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MissionFigures {
    /// The supervisor entered TRACKING from the descent.
    pub reached_tracking: bool,
    /// Simulated time of that, s.
    pub time_to_tracking_s: Option<f64>,
    /// The observer's first sample in TRACKING found the drone inside the plume.
    pub inside_at_tracking: Option<bool>,
    /// Time spent in each descending state, s, in `machine::DESCENT`'s order: search, survey,
    /// align, descend, reacquire.
    pub phase_s: [f64; 5],
    /// The upwind heading the survey found, and the true one (against the mean wind), ENU rad.
    pub upwind_rad: Option<f64>,
    pub true_upwind_rad: f64,
    /// Flow samples the supervisor took.
    pub flow_samples: u64,
}

/// One run's outcome.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunResult {
    pub scenario: String,
    pub controller: String,
    pub perception: &'static str,
    pub seed: u64,
    pub start: Option<DrawnStart>,
    pub end: End,
    /// Simulated time at the end, s.
    pub sim_time_s: f64,
    pub frames: u64,
    pub valid_segments: u64,
    /// Camera frame stamp → the first setpoint made from it handed to the autopilot, ms (p50, p99).
    pub frame_to_setpoint_ms: [f64; 2],
    /// The default observer.
    pub observer: ObserverSummary,
    /// The comparison observers (`observer.compare_thresholds_kgpm2`), then the photo observer.
    pub comparison: Vec<ObserverSummary>,
    /// The observer samples' drone positions and whether inside: `[t_s, x_m, y_m, inside 0/1]`.
    pub trajectory: Vec<[f64; 4]>,
    /// Supervisor transitions: `[t_s, from, to, reason]`.
    pub transitions: Vec<(f64, String, String, String)>,
    /// `auto`'s unsteadiness signal (the controller's RMS of eh), once a second while defined:
    /// `[t_s, signal]`.
    pub unsteadiness: Vec<[f64; 2]>,
    /// `auto`'s lateral motion (the RMS of the smoothed lateral command, m/s), once a second
    /// while defined: `[t_s, m/s]`.
    pub lateral_motion: Vec<[f64; 2]>,
    /// The controller's switches: `[t_s, from, to, reason]`.
    pub switches: Vec<(f64, String, String, String)>,
    /// The full mission's descending phase (`None` in a tracking run).
    pub mission: Option<MissionFigures>,
    #[serde(skip)]
    pub timing: Timing,
    /// The observer image at the end of the run (for the figures: `observer::write_snapshot`).
    #[serde(skip)]
    pub final_image: Option<plume_sim::observer::TopDown>,
    /// The photo observer's last photo.
    #[serde(skip)]
    pub final_photo: Option<plume_sim::photo::Photo>,
    /// The model's masks against the ground truth (`RunSetup::mask_fidelity`).
    #[serde(skip)]
    pub fidelity: Option<Fidelity>,
}

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("simulator: {0}")]
    Sim(#[from] plume_sim::sim::SimError),
    #[error("perception: {0}")]
    Perception(#[from] smoke_perception::pipeline::FrameError),
    #[error("controller: {0}")]
    Controller(String),
}

fn ns(t_s: f64) -> i64 {
    (t_s * 1e9).round() as i64
}

fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

/// A deterministic phase in [0, period) for a timer, from the seed and a salt: two processes
/// started one after the other tick out of step by an arbitrary fraction of their period.
fn phase_ns(seed: u64, salt: u64, period_ns: i64) -> i64 {
    let mut x = seed ^ salt.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    x ^= x >> 33;
    x = x.wrapping_mul(0xff51_afd7_ed55_8ccd);
    x ^= x >> 33;
    (x % period_ns.max(1) as u64) as i64
}

fn observer_summary(m: &plume_sim::metrics::MetricsRun) -> ObserverSummary {
    let od = m.params().optical_depth();
    ObserverSummary {
        method: "column",
        label: format!("τ {od:.1}"),
        threshold_kgpm2: Some(m.params().threshold_kgpm2),
        optical_depth: Some(od),
        otsu_threshold_grey: None,
        summary: m.summary(),
    }
}

fn photo_summary(p: &plume_sim::metrics::PhotoRun) -> ObserverSummary {
    ObserverSummary {
        method: "photo",
        label: "photo".into(),
        threshold_kgpm2: None,
        optical_depth: None,
        otsu_threshold_grey: p.mean_threshold(),
        summary: p.run.summary(),
    }
}

/// The controller and the supervisor, and what the harness records of what passes between them
/// and the vehicle.
struct Graph {
    ctrl: ControllerNode,
    sup: SupervisorNode,
    /// The newest valid segment's frame stamp the controller's command rests on, the one the
    /// supervisor holds, and the one last sent to the vehicle.
    ctrl_basis: Option<i64>,
    cmd_basis: Option<i64>,
    sent_basis: Option<i64>,
    latencies: Vec<f64>,
    transitions: Vec<(f64, String, String, String)>,
    sequence: u8,
    /// Perception's mode: `segment` in a tracking run, as the supervisor sets it in a full one.
    mode: &'static str,
}

/// The bounding box of a ground-truth mask's smoke as `smoke/detections` would give it (score 1,
/// pixels of the camera's image, `scale` its size over the mask's), if it has `min_area` pixels.
fn truth_detection(mask: &Mask, scale: f64, min_area: usize, header: &Header) -> Detection2DArray {
    let mut b = [usize::MAX, usize::MAX, 0, 0];
    let mut n = 0;
    for (i, _) in mask.data.iter().enumerate().filter(|(_, &v)| v) {
        let (x, y) = (i % mask.width, i / mask.width);
        b = [b[0].min(x), b[1].min(y), b[2].max(x + 1), b[3].max(y + 1)];
        n += 1;
    }
    let detections =
        if n >= min_area.max(1) { vec![Detection2D::from_corners(header.clone(), "0".into(), 1.0, b.map(|v| v as f64 * scale))] } else { Vec::new() };
    Detection2DArray { header: header.clone(), detections }
}

/// Period of the ideal flow samples (the flow node pairs frames 0.1 s apart), s.
const IDEAL_FLOW_PERIOD_S: f64 = 0.1;

impl Graph {
    /// The vehicle's state as the bridge gives it (`/mavros/state`, `local_position/pose`).
    fn vehicle(&mut self, core: &SimCore, now: i64) {
        let ap = core.autopilot();
        self.sup.on_fcu_state(&FcuState { connected: true, armed: ap.armed(), guided: true, mode: ap.mode_name().to_owned(), ..FcuState::default() });
        let v = *core.world().vehicle().state();
        let pose = PoseStamped {
            header: Header::new(Time::from_nanos(now), "map"),
            pose: Pose { position: Point { x: v.pos[0], y: v.pos[1], z: v.pos[2] }, orientation: Quaternion::from_yaw(v.yaw) },
        };
        let _ = self.sup.on_pose(&pose, now);
    }

    /// A controller command: to the supervisor, which forwards it at once.
    fn command(&mut self, step: Step, now: i64, core: &mut SimCore, t_s: f64) {
        let c = step.command;
        let twist = Twist { linear: Vector3 { x: c.forward_mps, y: c.left_mps, z: c.up_mps }, angular: Vector3::default() };
        let cmd = TwistStamped { header: Header::new(Time::from_nanos(now), "base_link"), twist };
        self.sup.on_controller(&self.ctrl.action(&step));
        self.vehicle(core, now);
        if let Ok(o) = self.sup.on_command(&cmd, now) {
            self.cmd_basis = self.ctrl_basis;
            self.setpoint(o, now, core, t_s);
        }
    }

    /// What the supervisor published: transitions recorded, the gimbal command and the setpoint
    /// to the autopilot, perception's mode set (and answered at once, as the node's service does).
    fn setpoint(&mut self, o: Publish, now: i64, core: &mut SimCore, t_s: f64) {
        if let Some(tr) = &o.transition {
            self.transitions.push((t_s, tr.from.name().to_owned(), tr.to.name().to_owned(), tr.reason.clone()));
        }
        if let Some(m) = &o.mount {
            if let Ok(msg) = mount_message(m, false, 1, 1) {
                core.handle_mavlink(&BRIDGE_HEADER, &msg);
            }
        }
        if let Some(mode) = o.perception_mode {
            self.mode = mode;
            self.sup.on_mode_reply(mode, Ok(()));
        }
        if let Some(tw) = o.setpoint {
            let sp = velocity_setpoint_local_ned([tw.linear.x, tw.linear.y, tw.linear.z], tw.angular.z);
            if let Some(m) = sp.to_mavlink(1, 1, (now / 1_000_000) as u32) {
                let header = MavHeader { sequence: self.sequence, ..BRIDGE_HEADER };
                self.sequence = self.sequence.wrapping_add(1);
                core.handle_mavlink(&header, &MavMessage::SET_POSITION_TARGET_LOCAL_NED(m));
            }
            if let Some(b) = self.cmd_basis.filter(|b| self.sent_basis != Some(*b)) {
                self.latencies.push((now - b) as f64 * 1e-6);
                self.sent_basis = Some(b);
            }
        }
    }
}

/// Runs one tracking run of `setup` with `perception`; `seed` is the simulator's seed (plume,
/// drawn start, timer phases).
pub fn run(setup: &RunSetup, mut perception: Perception<'_>, seed: u64) -> Result<RunResult, RunError> {
    let wall = Instant::now();
    let mut timing = Timing::default();
    let mut sim = setup.sim.clone();
    sim.seed = seed as i64;
    sim.render.enabled = matches!(perception, Perception::Model { .. });
    let mut handed_over = setup.handover_s <= 0.0;
    if !handed_over {
        sim.autopilot.airborne_mode = "LOITER".into();
    }
    let mut core = SimCore::new(&sim)?;
    let intrinsics = *core.world().intrinsics();
    let mask_k = intrinsics.scaled(intrinsics.width / IDEAL_MASK_SCALE, intrinsics.height / IDEAL_MASK_SCALE);
    let mut renderer = Renderer::new(mask_k);
    let mut mask_buf = Vec::new();
    // the ground-truth masks' frames, on the schedule SimCore renders the camera's on
    let mut ideal_frames = FrameSchedule::new(sim.camera.rate_hz);
    // the ground truth as `smoke/mask` would show it: the fidelity figures' reference, and the
    // policy's input with ideal perception
    let truth_k = intrinsics.scaled(POLICY_MASK_SIDE as u32, POLICY_MASK_SIDE as u32);
    let mut truth_renderer = Renderer::new(truth_k);
    let mut truth_buf = Vec::new();
    let mut fidelity = (setup.mask_fidelity && matches!(perception, Perception::Model { .. })).then(Fidelity::default);
    let mut sup_params = setup.supervisor.clone();
    sup_params.autostart = true;
    let full = sup_params.mission_full() == Some(true);
    if full {
        // the observer scores the in-plume phase only, from TRACKING on
        core.set_scoring(false);
    }
    let mut flow = full.then(|| SmokeFlowNode::new(setup.flow.clone(), "smoke_flow"));
    let mut next_ideal_flow_s = 0.0;
    let mut descent = MissionFigures {
        reached_tracking: false,
        time_to_tracking_s: None,
        inside_at_tracking: None,
        phase_s: [0.0; 5],
        upwind_rad: None,
        true_upwind_rad: {
            let w = core.world().wind().mean_velocity();
            (-w[1]).atan2(-w[0])
        },
        flow_samples: 0,
    };
    let mut detections: VecDeque<(i64, Detection2DArray)> = VecDeque::new();
    // the policy, for drl and auto (each run its own session, as each worker has its own model)
    let policy: Result<Box<dyn Policy + Send>, String> = if setup.controller.controller == "pid" {
        Err("pid run".into())
    } else {
        OnnxPolicy::load(&setup.controller.onnxruntime.library, std::path::Path::new(&setup.controller.drl.model))
            .map(|p| Box::new(p) as Box<dyn Policy + Send>)
            .map_err(|e| e.to_string())
    };
    let ctrl = ControllerNode::new(setup.controller.clone(), "plume_controller", policy).map_err(RunError::Controller)?;
    let uses_masks = ctrl.policy_input().is_some();
    let mut g = Graph {
        ctrl,
        sup: SupervisorNode::new(sup_params.clone(), 0, "mission_supervisor"),
        ctrl_basis: None,
        cmd_basis: None,
        sent_basis: None,
        latencies: Vec::new(),
        transitions: Vec::new(),
        sequence: 0,
        mode: "segment",
    };
    g.sup.on_camera_info(&core.camera_info(Time::from_nanos(0)));
    let ctrl_period = ns(1.0 / setup.controller.rate_hz);
    let decision_period = ns(1.0 / setup.controller.drl.rate_hz);
    let mut next_decision = phase_ns(seed, 3, decision_period);
    let sup_period = ns(1.0 / sup_params.rate_hz);
    let mut next_ctrl = phase_ns(seed, 1, ctrl_period);
    let mut next_sup = phase_ns(seed, 2, sup_period);
    let latency_ns = ns(setup.latency_s);
    let mut pending: VecDeque<(i64, SmokeSegment, Option<Image>)> = VecDeque::new();
    let (mut frames, mut valid) = (0u64, 0u64);
    let mut unsteadiness = Vec::new();
    let mut lateral_motion = Vec::new();
    let mut next_signal_s = 1.0;
    let mut switches = Vec::new();
    let mut label = g.ctrl.label();
    let descent_s = if full { sup_params.search.max_time_s + sup_params.survey.max_time_s + DESCENT_ALLOWANCE_S } else { 0.0 };
    let limit_s = setup.handover_s.max(0.0) + descent_s + if sup_params.duration_s > 0.0 { sup_params.duration_s + OVERRUN_S } else { OVERRUN_S };
    let end = loop {
        if !handed_over && core.time_s() + 1e-9 >= setup.handover_s {
            handed_over = true;
            let set_mode = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
                command: MavCmd::MAV_CMD_DO_SET_MODE,
                param1: 1.0,
                param2: arducopter::GUIDED as f32,
                target_system: 1,
                target_component: 1,
                ..Default::default()
            });
            core.handle_mavlink(&BRIDGE_HEADER, &set_mode);
        }
        let t0 = Instant::now();
        let out = core.step(Time::from_nanos(ns(core.time_s())));
        timing.sim_s += t0.elapsed().as_secs_f64();
        let t_s = core.time_s();
        let now = ns(t_s);
        let frame_due = match perception {
            Perception::Model { .. } => out.frame,
            Perception::Ideal { .. } => ideal_frames.due(t_s),
        };
        if frame_due && g.mode == "detect" {
            frames += 1;
            let stamp = Time::from_nanos(now);
            let header = Header::new(stamp, &sim.render.frame_id);
            let surveying = g.sup.supervisor().state() == State::FlowSurvey;
            let t1 = Instant::now();
            let dets = match &mut perception {
                Perception::Model { model, detect, .. } => {
                    let img = core.image(stamp);
                    let (d, t) = detect_frame(model, &img, *detect)?;
                    timing.inference_s += t.infer_ms * 1e-3;
                    if let (true, Some(f)) = (surveying, flow.as_mut()) {
                        let v = core.world().vehicle().state();
                        f.on_camera_info(&core.camera_info(stamp));
                        f.on_height(v.pos[2], now);
                        // compass_hdg as the bridge gives it from the autopilot's GLOBAL_POSITION_INT
                        let hdg = heading_cdeg(yaw_enu_to_ned(v.yaw));
                        if let Some(deg) = compass_hdg_deg(hdg) {
                            f.on_heading(deg, now);
                        }
                        f.on_detections(&d);
                        f.on_image(img);
                        if let Some(m) = f.process(now) {
                            g.sup.on_flow(&m);
                            descent.flow_samples += 1;
                        }
                    }
                    d
                }
                Perception::Ideal { min_area_px } => {
                    let pose = core.world().camera_pose();
                    renderer.render_mask(core.world().plume(), &pose, &mask_k, sim.render.mask_threshold_kgpm2, &mut mask_buf);
                    let mask = Mask { width: mask_k.width as usize, height: mask_k.height as usize, data: mask_buf.iter().map(|&v| v > 0).collect() };
                    truth_detection(&mask, f64::from(IDEAL_MASK_SCALE), min_area_px.div_ceil((IDEAL_MASK_SCALE * IDEAL_MASK_SCALE) as usize), &header)
                }
            };
            timing.perception_s += t1.elapsed().as_secs_f64();
            detections.push_back((now + latency_ns, dets));
        }
        if matches!(perception, Perception::Ideal { .. }) && g.sup.supervisor().state() == State::FlowSurvey && t_s + 1e-9 >= next_ideal_flow_s {
            // the truth as smoke_flow would measure it: the smoke travels with the wind
            next_ideal_flow_s = t_s + IDEAL_FLOW_PERIOD_S;
            let m = SmokeFlow {
                header: Header::new(Time::from_nanos(now), &sim.render.frame_id),
                direction_enu_rad: core.world().flow_truth().enu_rad as f32,
                ..SmokeFlow::default()
            };
            g.sup.on_flow(&m);
            descent.flow_samples += 1;
        }
        while detections.front().is_some_and(|(due, _)| *due <= now) {
            let Some((_, d)) = detections.pop_front() else { break };
            g.sup.on_detections(&d);
        }
        if frame_due && g.mode == "segment" {
            frames += 1;
            let stamp = Time::from_nanos(now);
            let (seg, mask) = match &mut perception {
                Perception::Model { model, decode, min_area_px, .. } => {
                    let t1 = Instant::now();
                    let (seg, mask, t) = segment_frame(model, &core.image(stamp), *decode, *min_area_px, POLICY_MASK_SIDE)?;
                    timing.perception_s += t1.elapsed().as_secs_f64();
                    timing.inference_s += t.infer_ms * 1e-3;
                    if let Some(f) = fidelity.as_mut() {
                        let pose = core.world().camera_pose();
                        truth_renderer.render_mask(core.world().plume(), &pose, &truth_k, sim.render.mask_threshold_kgpm2, &mut truth_buf);
                        // min_area_px is of the camera's image; in the square mask's pixels
                        let k = (POLICY_MASK_SIDE * POLICY_MASK_SIDE) as f64 / (intrinsics.width * intrinsics.height) as f64;
                        f.add(&mask.data, &truth_buf, POLICY_MASK_SIDE, (*min_area_px as f64 * k).ceil() as usize);
                    }
                    (seg, uses_masks.then_some(mask))
                }
                Perception::Ideal { min_area_px } => {
                    let t1 = Instant::now();
                    let pose = core.world().camera_pose();
                    renderer.render_mask(core.world().plume(), &pose, &mask_k, sim.render.mask_threshold_kgpm2, &mut mask_buf);
                    let mask = Mask { width: mask_k.width as usize, height: mask_k.height as usize, data: mask_buf.iter().map(|&v| v > 0).collect() };
                    let min_area = min_area_px.div_ceil((IDEAL_MASK_SCALE * IDEAL_MASK_SCALE) as usize);
                    let chosen = (mask.count() >= min_area).then_some(Chosen { mask: &mask, confidence: 1.0 });
                    let seg = segment_msg(chosen.as_ref(), mask.width, mask.height, stamp, &sim.render.frame_id);
                    // the policy's input: the ground truth as smoke/mask shows it (320 x 320)
                    let policy_mask = uses_masks.then(|| {
                        truth_renderer.render_mask(core.world().plume(), &pose, &truth_k, sim.render.mask_threshold_kgpm2, &mut truth_buf);
                        Image {
                            header: seg.header.clone(),
                            height: POLICY_MASK_SIDE as u32,
                            width: POLICY_MASK_SIDE as u32,
                            encoding: "mono8".into(),
                            is_bigendian: 0,
                            step: POLICY_MASK_SIDE as u32,
                            data: truth_buf.clone(),
                        }
                    });
                    timing.mask_s += t1.elapsed().as_secs_f64();
                    (seg, policy_mask)
                }
            };
            valid += u64::from(seg.valid);
            pending.push_back((now + latency_ns, seg, mask));
        }
        let t2 = Instant::now();
        while pending.front().is_some_and(|(due, _, _)| *due <= now) {
            let Some((_, seg, mask)) = pending.pop_front() else { break };
            g.sup.on_segment(&seg);
            // the library refuses what the node would refuse; nothing here is malformed
            if let Some(m) = &mask {
                let _ = g.ctrl.on_mask(m);
            }
            if let Ok(step) = g.ctrl.on_segment(&seg, now) {
                if seg.valid {
                    g.ctrl_basis = Some(seg.header.stamp.as_nanos());
                }
                if let Some(step) = step {
                    g.command(step, now, &mut core, t_s);
                }
            }
        }
        if now >= next_decision {
            next_decision += decision_period;
            match g.ctrl.on_decision_timer(now) {
                Ok(Some(step)) => {
                    g.ctrl_basis = step.decision.map(|d| d.stamp_ns).or(g.ctrl_basis);
                    g.command(step, now, &mut core, t_s);
                }
                Ok(None) => {}
                Err(e) => return Err(RunError::Controller(e.to_string())),
            }
        }
        if now >= next_ctrl {
            next_ctrl += ctrl_period;
            if let Some(step) = g.ctrl.on_timer(now) {
                g.command(step, now, &mut core, t_s);
            }
        }
        if now >= next_sup {
            next_sup += sup_period;
            g.vehicle(&core, now);
            let o = g.sup.on_timer(now);
            g.setpoint(o, now, &mut core, t_s);
        }
        timing.rest_s += t2.elapsed().as_secs_f64();
        if t_s >= next_signal_s {
            next_signal_s += 1.0;
            if let Some(v) = g.ctrl.unsteadiness() {
                unsteadiness.push([t_s, v]);
            }
            if let Some(v) = g.ctrl.lateral_motion(now) {
                lateral_motion.push([t_s, v]);
            }
        }
        if g.ctrl.label() != label {
            let now_label = g.ctrl.label();
            switches.push((t_s, std::mem::replace(&mut label, now_label.clone()), now_label, g.ctrl.reason().to_owned()));
        }
        let sup = g.sup.supervisor();
        if full {
            if let Some(i) = DESCENT.iter().position(|s| *s == sup.state()) {
                descent.phase_s[i] += core.dt_s();
            }
            if !descent.reached_tracking && sup.state() == State::Tracking {
                descent.reached_tracking = true;
                descent.time_to_tracking_s = Some(t_s);
                let u = sup.state_msg(now).upwind_heading_rad;
                descent.upwind_rad = u.is_finite().then_some(f64::from(u));
                core.set_scoring(true);
            }
            if descent.reached_tracking && descent.inside_at_tracking.is_none() {
                descent.inside_at_tracking = core.metrics().samples().first().map(|s| s.inside);
            }
        }
        match sup.state() {
            State::Done => break End::Done(sup.reason().to_owned()),
            State::Failsafe => break End::Failsafe(sup.reason().to_owned()),
            _ => {}
        }
        if out.finished.is_some() {
            break End::SourceReached;
        }
        if t_s >= limit_s {
            break End::Timeout;
        }
    };
    let mut latencies = g.latencies;
    latencies.sort_by(f64::total_cmp);
    let metrics = core.metrics();
    let final_image = plume_sim::observer::TopDown::from_plume(core.world().plume(), core.world().wind().mean_velocity(), metrics.params());
    timing.wall_s = wall.elapsed().as_secs_f64();
    Ok(RunResult {
        scenario: sim.scenario.clone(),
        controller: setup.controller.controller.clone(),
        perception: perception.name(),
        seed,
        start: core.world().drawn_start(),
        end,
        sim_time_s: core.time_s(),
        frames,
        valid_segments: valid,
        frame_to_setpoint_ms: [percentile(&latencies, 0.5), percentile(&latencies, 0.99)],
        observer: observer_summary(metrics),
        comparison: metrics.comparison().iter().map(observer_summary).chain(metrics.photo().map(photo_summary)).collect(),
        trajectory: metrics.samples().iter().map(|s| [s.t_s, s.drone_enu_m[0], s.drone_enu_m[1], f64::from(u8::from(s.inside))]).collect(),
        transitions: g.transitions,
        unsteadiness,
        lateral_motion,
        switches,
        mission: full.then_some(descent),
        timing,
        final_image: Some(final_image),
        final_photo: metrics.photo().and_then(|p| p.last.clone()),
        fidelity,
    })
}
