//! `plume_eval`: the evaluation harness. Scenarios × seeds × controllers, each run in-process
//! (`run`: the simulator, perception on the shipped ONNX model or ground-truth masks, the
//! controller and supervisor logic at their node rates, the graph's pipeline latency), on every
//! core; the paper's Table 1 beside ours as mean ± std over seeds, JSON and CSV.
//!
//! | module | what |
//! |---|---|
//! | [`bound`] | the most of a run a speed-limited drone could spend inside the plume (`examples/reach_bound.rs`) |
//! | [`config`] | the graph's parameter files and any scenario file, resolved as the nodes resolve them |
//! | [`fidelity`] | the model's masks against the ground truth, frame by frame (`--mask-fidelity`) |
//! | [`run`] | one run, and where its time went |
//! | [`table`] | per-(scenario, controller) aggregates, the table beside the paper's, JSON and CSV |
//!
//! The same arguments give byte-identical `results.json` (the runs are independent and seeded;
//! wall-clock figures go to `timing.json`, not the results).
pub mod bound;
pub mod config;
pub mod fidelity;
pub mod run;
pub mod table;

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use run::{Perception, RunResult, RunSetup};
use smoke_perception::decode::DecodeParams;
use smoke_perception::onnx::{environment, library_path, Threads, YoloModel};

/// What perception a matrix uses.
#[derive(Debug, Clone, PartialEq)]
pub enum PerceptionChoice {
    /// This model file (a YOLOv8 segmentation export); `library` is the ONNX Runtime library
    /// parameter (`""`: `ORT_DYLIB_PATH`).
    Model {
        path: String,
        library: String,
        decode: DecodeParams,
        /// Detect mode's thresholds (the full mission's descent).
        detect: DecodeParams,
        min_area_px: usize,
    },
    Ideal {
        min_area_px: usize,
    },
}

/// One cell of the matrix: a setup and the seeds to run it on.
#[derive(Debug, Clone)]
pub struct Job {
    pub setup: RunSetup,
    pub seed: u64,
}

/// Runs `jobs` on `workers` threads (each with its own model session when the model is used);
/// results come back in `jobs` order whatever finishes first. `progress` is called after each run.
pub fn run_all(jobs: &[Job], perception: &PerceptionChoice, workers: usize, progress: &(dyn Fn(&RunResult) + Sync)) -> anyhow::Result<Vec<RunResult>> {
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<RunResult>>> = Mutex::new(vec![None; jobs.len()]);
    let failure: Mutex<Option<anyhow::Error>> = Mutex::new(None);
    let env = match perception {
        PerceptionChoice::Model { library, .. } => {
            let lib = library_path(library).map_err(|e| anyhow::anyhow!("ONNX Runtime: {e} (source .local/env.sh, or use --perception ideal)"))?;
            Some(environment(&lib).map_err(|e| anyhow::anyhow!("ONNX Runtime: {e}"))?)
        }
        PerceptionChoice::Ideal { .. } => None,
    };
    std::thread::scope(|scope| {
        for _ in 0..workers.max(1).min(jobs.len().max(1)) {
            scope.spawn(|| {
                let mut model = match (perception, &env) {
                    (PerceptionChoice::Model { path, .. }, Some(env)) => {
                        match YoloModel::load(env, std::path::Path::new(path), Threads { intra: 1, spinning: false }) {
                            Ok(m) => Some(m),
                            Err(e) => {
                                *failure.lock().unwrap_or_else(|p| p.into_inner()) = Some(anyhow::anyhow!("segmentation model: {e}"));
                                return;
                            }
                        }
                    }
                    _ => None,
                };
                loop {
                    if failure.lock().unwrap_or_else(|p| p.into_inner()).is_some() {
                        return;
                    }
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(job) = jobs.get(i) else { return };
                    let p = match (perception, model.as_mut()) {
                        (PerceptionChoice::Model { decode, detect, min_area_px, .. }, Some(m)) => {
                            Perception::Model { model: m, decode: *decode, detect: *detect, min_area_px: *min_area_px }
                        }
                        (&PerceptionChoice::Ideal { min_area_px }, _) => Perception::Ideal { min_area_px },
                        // the model was loaded above or the worker returned
                        (PerceptionChoice::Model { .. }, None) => return,
                    };
                    match run::run(&job.setup, p, job.seed) {
                        Ok(r) => {
                            progress(&r);
                            results.lock().unwrap_or_else(|p| p.into_inner())[i] = Some(r);
                        }
                        Err(e) => {
                            *failure.lock().unwrap_or_else(|p| p.into_inner()) = Some(anyhow::anyhow!("{} seed {}: {e}", job.setup.sim.scenario, job.seed));
                            return;
                        }
                    }
                }
            });
        }
    });
    if let Some(e) = failure.into_inner().unwrap_or_else(|p| p.into_inner()) {
        return Err(e);
    }
    Ok(results.into_inner().unwrap_or_else(|p| p.into_inner()).into_iter().flatten().collect())
}
