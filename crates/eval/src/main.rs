//! `plume_eval`: scenarios × seeds × controllers through the in-process pipeline (crate docs).
//!
//!   plume_eval [--scenario S|UL|UH|U3D ...] [--scenario-file PATH ...] [--seeds N | --seed-list 1,2,3]
//!              [--controller pid ...] [--perception model|ideal] [--model PATH] [--duration S]
//!              [--latency-ms MS] [--handover-s S] [--fixed-start] [--jobs N] [--params DIR] [--sim-param NAME:=VALUE ...]
//!              [--policy PATH] [--mask-fidelity] [--mission tracking|full] [--out DIR]
//!   plume_eval --check-scenario PATH     (checks a scenario file; prints its name, or one line naming the file and key)
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{bail, Context};
use plume_eval::config::{ParamFiles, Scenario};
use plume_eval::run::{RunResult, RunSetup, Timing};
use plume_eval::table::{cells, observer_comparison, runs_csv, table1};
use plume_eval::{run_all, Job, PerceptionChoice};
use plume_runtime::params::ParamValue;
use smoke_perception::decode::DecodeParams;

/// Camera frame stamp → `smoke/segment` at a DDS reader, p50, measured through the process graph
/// (docs/results.md, `scripts/bench_perception_node.py`: 50.1 ms): rendering, image transport,
/// inference and the segment's transport. The controller and supervisor handlers that follow run
/// in-process, so the harness's frame → setpoint figure can be set beside `bench_closed_loop.py`'s
/// (p50 43 ms since the nodes react to their inputs).
const DEFAULT_LATENCY_MS: f64 = 50.0;

const USAGE: &str = "usage: plume_eval [--scenario NAME ...] [--scenario-file PATH ...] [--seeds N | --seed-list A,B,...] \
[--controller pid ...] [--perception model|ideal] [--model PATH] [--duration S] [--latency-ms MS] [--handover-s S] [--fixed-start] \
[--jobs N] [--params DIR] [--sim-param NAME:=VALUE ...] [--policy PATH] [--mask-fidelity] [--mission tracking|full] [--out DIR] | --check-scenario PATH";

/// The full mission's smoke texture (`render.smoke_texture`): optical flow needs texture in the
/// smoke (docs/results.md, "Smoke flow": 0.5 meets the flow's targets, smooth smoke does not).
const FULL_MISSION_SMOKE_TEXTURE: f64 = 0.5;
/// ... drawn while the camera looks down (the descent), not in the plume: the shipped segmentation
/// model was trained on smooth smoke and finds no segment in textured smoke.
const FULL_MISSION_TEXTURE_MAX_PITCH_DEG: f64 = -45.0;

struct Args {
    scenarios: Vec<String>,
    scenario_files: Vec<PathBuf>,
    seeds: Vec<u64>,
    controllers: Vec<String>,
    perception: String,
    model: Option<String>,
    duration_s: f64,
    latency_ms: f64,
    handover_s: f64,
    fixed_start: bool,
    jobs: usize,
    params: PathBuf,
    sim_params: Vec<(String, ParamValue)>,
    out: Option<PathBuf>,
    check: Option<PathBuf>,
    mask_fidelity: bool,
    /// The PPO policy for drl and auto (plume_controller's drl.model).
    policy: Option<String>,
    /// `full`: starts high above the plume and the supervisor's whole mission.
    mission: String,
}

fn number<T: std::str::FromStr>(flag: &str, v: &str) -> anyhow::Result<T> {
    v.parse().map_err(|_| anyhow::anyhow!("{flag} wants a number, got '{v}'"))
}

fn parse(argv: &[String]) -> anyhow::Result<Args> {
    let mut a = Args {
        scenarios: Vec::new(),
        scenario_files: Vec::new(),
        seeds: (1..=5).collect(),
        controllers: Vec::new(),
        perception: "model".into(),
        model: None,
        duration_s: 60.0,
        latency_ms: DEFAULT_LATENCY_MS,
        handover_s: 0.0,
        fixed_start: false,
        jobs: std::thread::available_parallelism().map_or(1, |n| n.get()),
        params: PathBuf::from("params"),
        sim_params: Vec::new(),
        out: None,
        check: None,
        mask_fidelity: false,
        policy: None,
        mission: "tracking".into(),
    };
    let mut it = argv.iter();
    while let Some(flag) = it.next() {
        let mut value = || it.next().cloned().ok_or_else(|| anyhow::anyhow!("{flag} needs a value"));
        match flag.as_str() {
            "--scenario" => a.scenarios.push(value()?),
            "--scenario-file" => a.scenario_files.push(PathBuf::from(value()?)),
            "--seeds" => {
                let n: u64 = number(flag, &value()?)?;
                if n == 0 {
                    bail!("--seeds wants at least 1");
                }
                a.seeds = (1..=n).collect();
            }
            "--seed-list" => a.seeds = value()?.split(',').map(|s| number(flag, s.trim())).collect::<anyhow::Result<_>>()?,
            "--controller" => a.controllers.push(value()?),
            "--perception" => a.perception = value()?,
            "--model" => a.model = Some(value()?),
            "--duration" => a.duration_s = number(flag, &value()?)?,
            "--latency-ms" => a.latency_ms = number(flag, &value()?)?,
            "--fixed-start" => a.fixed_start = true,
            "--handover-s" => a.handover_s = number(flag, &value()?)?,
            "--jobs" => a.jobs = number(flag, &value()?)?,
            "--params" => a.params = PathBuf::from(value()?),
            "--sim-param" => {
                let v = value()?;
                let (k, raw) = v.split_once(":=").ok_or_else(|| anyhow::anyhow!("--sim-param wants NAME:=VALUE, got '{v}'"))?;
                a.sim_params.push((k.to_owned(), ParamValue::parse_cli(raw).map_err(|e| anyhow::anyhow!("--sim-param {k}: {e}"))?));
            }
            "--out" => a.out = Some(PathBuf::from(value()?)),
            "--check-scenario" => a.check = Some(PathBuf::from(value()?)),
            "--mask-fidelity" => a.mask_fidelity = true,
            "--policy" => a.policy = Some(value()?),
            "--mission" => a.mission = value()?,
            "-h" | "--help" => {
                println!("{USAGE}");
                std::process::exit(0);
            }
            other => bail!("unknown argument '{other}'\n{USAGE}"),
        }
    }
    if !(a.duration_s > 0.0 && a.duration_s.is_finite()) {
        bail!("--duration wants seconds > 0, got {}", a.duration_s);
    }
    if !(a.latency_ms >= 0.0 && a.latency_ms.is_finite()) {
        bail!("--latency-ms wants milliseconds >= 0, got {}", a.latency_ms);
    }
    if !(a.handover_s >= 0.0 && a.handover_s.is_finite()) {
        bail!("--handover-s wants seconds >= 0, got {}", a.handover_s);
    }
    if !["model", "ideal"].contains(&a.perception.as_str()) {
        bail!("--perception wants model or ideal, got '{}'", a.perception);
    }
    if a.mask_fidelity && a.perception != "model" {
        bail!("--mask-fidelity compares the model's masks with the ground truth: it needs --perception model");
    }
    if !["tracking", "full"].contains(&a.mission.as_str()) {
        bail!("--mission wants tracking or full, got '{}'", a.mission);
    }
    if a.mission == "full" && a.fixed_start {
        bail!("--mission full draws its starts above the plume: --fixed-start does not apply");
    }
    if a.controllers.is_empty() {
        a.controllers.push("pid".into());
    }
    Ok(a)
}

fn scenarios(a: &Args, files: &ParamFiles) -> anyhow::Result<Vec<Scenario>> {
    let mut out = Vec::new();
    let names: Vec<String> =
        if a.scenarios.is_empty() && a.scenario_files.is_empty() { ["S", "UL", "UH", "U3D"].map(String::from).to_vec() } else { a.scenarios.clone() };
    for n in &names {
        out.push(files.named_scenario(n)?);
    }
    for p in &a.scenario_files {
        out.push(files.scenario_file(p)?);
    }
    Ok(out)
}

fn write(path: &Path, text: &str) -> anyhow::Result<()> {
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}

fn main() -> ExitCode {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    match real_main(&argv) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("plume_eval: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn real_main(argv: &[String]) -> anyhow::Result<()> {
    let a = parse(argv)?;
    let files = ParamFiles::new(&a.params);
    if let Some(p) = &a.check {
        let s = files.scenario_file(p)?;
        println!("{}: scenario {}", p.display(), s.name);
        return Ok(());
    }
    let scenarios = scenarios(&a, &files)?;
    let perception_params = files.perception_params(&[])?;
    let seg = &perception_params.segment;
    let min_area_px = seg.min_area_px.max(0) as usize;
    let choice = if a.perception == "model" {
        PerceptionChoice::Model {
            path: a.model.clone().unwrap_or_else(|| seg.model.clone()),
            library: perception_params.onnxruntime.library.clone(),
            decode: DecodeParams { confidence: seg.confidence as f32, iou: seg.iou as f32, max_detections: seg.max_detections.max(1) as usize },
            detect: {
                let d = &perception_params.detect;
                DecodeParams { confidence: d.confidence as f32, iou: d.iou as f32, max_detections: d.max_detections.max(1) as usize }
            },
            min_area_px,
        }
    } else {
        PerceptionChoice::Ideal { min_area_px }
    };
    let mut jobs = Vec::new();
    for sc in &scenarios {
        for ctrl in &a.controllers {
            let mut overrides = vec![
                ("autopilot.airborne_mode".to_owned(), ParamValue::String(String::new())),
                ("run.controller".to_owned(), ParamValue::String(ctrl.clone())),
                ("run.stop_at_source_m".to_owned(), ParamValue::Double(5.0)),
                ("start.random".to_owned(), ParamValue::Bool(!a.fixed_start)),
            ];
            if a.mission == "full" {
                overrides.push(("start.mode".to_owned(), ParamValue::String("above".into())));
                overrides.push(("render.smoke_texture".to_owned(), ParamValue::Double(FULL_MISSION_SMOKE_TEXTURE)));
                overrides.push(("render.smoke_texture_max_pitch_deg".to_owned(), ParamValue::Double(FULL_MISSION_TEXTURE_MAX_PITCH_DEG)));
            }
            overrides.extend(a.sim_params.iter().cloned());
            let sim = files.sim_params(sc, &overrides)?;
            let sim = plume_sim::params::SimParams { scenario: sc.name.clone(), ..sim };
            if a.handover_s > 0.0 && sim.autopilot.flavour != plume_sim::autopilot::Flavour::Ardupilot {
                bail!("--handover-s: the pilot's hand-over is simulated for the ardupilot flavour only");
            }
            let mut ctrl_overrides = vec![("controller".to_owned(), ParamValue::String(ctrl.clone()))];
            if let Some(p) = &a.policy {
                ctrl_overrides.push(("drl.model".to_owned(), ParamValue::String(p.clone())));
            }
            let controller = files.controller_params(&ctrl_overrides)?;
            let supervisor = files.supervisor_params(&[
                ("duration_s".to_owned(), ParamValue::Double(a.duration_s)),
                ("mission".to_owned(), ParamValue::String(a.mission.clone())),
            ])?;
            let flow = files.flow_params(&[])?;
            let setup =
                RunSetup { sim, controller, supervisor, flow, latency_s: a.latency_ms * 1e-3, handover_s: a.handover_s, mask_fidelity: a.mask_fidelity };
            for &seed in &a.seeds {
                jobs.push(Job { setup: setup.clone(), seed });
            }
        }
    }
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from("runs/eval"));
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let workers = a.jobs.max(1);
    eprintln!(
        "plume_eval: {} runs ({} scenarios x {} controllers x {} seeds), perception {}, {} s each, latency {} ms, {} workers",
        jobs.len(),
        scenarios.len(),
        a.controllers.len(),
        a.seeds.len(),
        a.perception,
        a.duration_s,
        a.latency_ms,
        workers
    );
    let wall = Instant::now();
    let progress = |r: &RunResult| {
        eprintln!(
            "  {} {} seed {}: t_R {} %, {:.1} s simulated in {:.1} s ({:.1}x real time), {:?}",
            r.scenario,
            r.controller,
            r.seed,
            r.observer.summary.t_r_pct.map_or("—".into(), |v| format!("{v:.1}")),
            r.sim_time_s,
            r.timing.wall_s,
            r.sim_time_s / r.timing.wall_s.max(1e-9),
            r.end
        );
    };
    let runs = run_all(&jobs, &choice, workers, &progress)?;
    let wall_s = wall.elapsed().as_secs_f64();

    let default_cells = cells(&runs, None);
    let n_compare = runs.first().map_or(0, |r| r.comparison.len());
    let compare_cells: Vec<_> = (0..n_compare).map(|i| cells(&runs, Some(i))).collect();
    let od = runs.first().and_then(|r| r.observer.optical_depth).unwrap_or(f64::NAN);
    let start = if a.mission == "full" {
        "full mission: starts drawn above the plume per seed (start.mode above), scored from TRACKING".to_owned()
    } else if a.fixed_start {
        "the fixed start of params/sim.yaml".to_owned()
    } else {
        "starts drawn per seed (start.* in params/sim.yaml)".to_owned()
    };
    let title = format!(
        "Table 1: {} seeds ({}), perception {}, observer column density at optical depth {od:.1}, {start}, {} s, latency {} ms",
        a.seeds.len(),
        a.seeds.iter().map(u64::to_string).collect::<Vec<_>>().join(", "),
        a.perception,
        a.duration_s,
        a.latency_ms
    );
    let mut md = table1(&default_cells, &title);
    md.push_str("\nThe same runs scored by each observer definition:\n\n");
    md.push_str(&observer_comparison(&default_cells, &compare_cells));
    if a.mission == "full" {
        md.push_str(&plume_eval::table::full_mission(&runs));
    }
    println!("{md}");

    let results = serde_json::json!({
        "config": {
            "scenarios": scenarios.iter().map(|s| serde_json::json!({"name": s.name, "file": s.path})).collect::<Vec<_>>(),
            "controllers": a.controllers,
            "seeds": a.seeds,
            "perception": a.perception,
            "model": match &choice { PerceptionChoice::Model { path, .. } => Some(path.clone()), PerceptionChoice::Ideal { .. } => None },
            "duration_s": a.duration_s,
            "latency_ms": a.latency_ms,
            "policy": a.controllers.iter().any(|c| c != "pid").then(|| jobs.first().map(|j| j.setup.controller.drl.model.clone())).flatten(),
            "handover_s": a.handover_s,
            "fixed_start": a.fixed_start,
            "mission": a.mission,
            "start": jobs.first().map(|j| &j.setup.sim.start),
            "observer": jobs.first().map(|j| &j.setup.sim.observer),
        },
        "table": default_cells,
        "observer_comparison": compare_cells,
        "paper": plume_sim::metrics::PAPER_TABLE1,
        "runs": runs,
    });
    write(&out.join("results.json"), &(serde_json::to_string_pretty(&results)? + "\n"))?;
    write(&out.join("runs.csv"), &runs_csv(&runs))?;
    write(&out.join("table.md"), &md)?;
    for (r, job) in runs.iter().zip(&jobs) {
        if let Some(image) = &r.final_image {
            let dir = out.join("runs").join(format!("{}-{}-{}", r.scenario, r.controller, r.seed));
            std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
            plume_sim::observer::write_snapshot(&dir, image, r.final_photo.as_ref(), &job.setup.sim.observer)?;
        }
    }

    if a.mask_fidelity {
        let mut all = plume_eval::fidelity::Fidelity::default();
        for f in runs.iter().filter_map(|r| r.fidelity.as_ref()) {
            all.merge(f);
        }
        let s = all.summary();
        let text = serde_json::to_string_pretty(&serde_json::json!({"mask_side": smoke_perception::segment::POLICY_MASK_SIDE, "pooled": s}))? + "\n";
        write(&out.join("mask_fidelity.json"), &text)?;
        println!(
            "mask fidelity over {} frames ({} with smoke in the truth): miss rate {:.4}, false alarms {:.4}, IoU pooled {:.3} / mean {:.3}, boundary offset {:.2} ± {:.2} px, centroid offset x {:.2} ± {:.2} px, y {:.2} ± {:.2} px, speckle {:.4} (px of smoke/mask's 320 x 320; {}/mask_fidelity.json)",
            s.frames, s.truth_seen, s.miss_rate, s.false_alarm_rate, s.iou_pooled, s.iou_mean, s.boundary_px_mean, s.boundary_px_sd,
            s.centroid_dx_px[0], s.centroid_dx_px[1], s.centroid_dy_px[0], s.centroid_dy_px[1], s.speckle_fraction, out.display()
        );
    }
    let mut total = Timing::default();
    for r in &runs {
        total += r.timing;
    }
    let sim_s: f64 = runs.iter().map(|r| r.sim_time_s).sum();
    let per_run: Vec<serde_json::Value> = runs
        .iter()
        .map(|r| serde_json::json!({"scenario": r.scenario, "controller": r.controller, "seed": r.seed, "sim_time_s": r.sim_time_s, "real_time_factor": r.sim_time_s / r.timing.wall_s.max(1e-9), "timing": r.timing}))
        .collect();
    let timing = serde_json::json!({"wall_s": wall_s, "workers": workers, "runs": runs.len(), "simulated_s": sim_s, "cpu_s": total, "per_run": per_run});
    write(&out.join("timing.json"), &(serde_json::to_string_pretty(&timing)? + "\n"))?;
    let pct = |v: f64| 100.0 * v / total.wall_s.max(1e-9);
    println!(
        "{} runs, {:.0} s simulated in {:.1} s wall on {} workers ({:.1} simulated s per wall s per worker); of the runs' time: simulator + RGB rendering {:.0} %, mask rendering {:.0} %, perception {:.0} % (inference {:.0} %), controller + supervisor {:.0} %",
        runs.len(),
        sim_s,
        wall_s,
        workers,
        sim_s / total.wall_s.max(1e-9),
        pct(total.sim_s),
        pct(total.mask_s),
        pct(total.perception_s),
        pct(total.inference_s),
        pct(total.rest_s)
    );
    println!(
        "wrote {}/results.json, runs.csv, table.md, timing.json, runs/*/observer.{{png,json}} (scripts/plot_eval.py matrix {} draws the figures)",
        out.display(),
        out.display()
    );
    Ok(())
}
