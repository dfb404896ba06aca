//! The PPO policy, run by ONNX Runtime (`ort`, `load-dynamic`; the library is found as
//! smoke_perception finds it: the `onnxruntime.library` parameter or `ORT_DYLIB_PATH`).
//!
//! The model is `scripts/train_ppo.py export`'s: one input `obs`, uint8 `[N, frame_stack, side,
//! side]` (0/255 masks, oldest first; the /255 scaling is inside the graph), and an output `probs`,
//! float32 `[N, 7]`, the action probabilities in `plume_msgs/ControllerAction` numbering. The frame
//! stack and side are read from the model, so the controller feeds it what it was trained on.
use std::path::{Path, PathBuf};
use std::time::Instant;

use ort::session::Session;
use ort::value::{Tensor, TensorElementType, ValueType};
use smoke_perception::onnx::{environment, library_path, session, ModelError, Threads};

/// Number of actions (DESIGN §3).
pub const N_ACTIONS: usize = plume_tracking::drl::Action::ALL.len();

#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    /// No library, or not the library (the message says where it was looked for).
    #[error(transparent)]
    Runtime(#[from] ModelError),
    #[error("policy file {0} does not exist (train and export one with scripts/train_ppo.py, or set drl.model)")]
    Missing(PathBuf),
    #[error("cannot load policy {path}: {reason}")]
    Invalid { path: PathBuf, reason: String },
    #[error("policy {path} is not a plumetrack PPO export: {reason}")]
    NotPolicy { path: PathBuf, reason: String },
    #[error("policy inference failed: {0}")]
    Run(String),
}

/// What the DRL controller needs of a policy: its input's shape, and action probabilities for an
/// observation. [`OnnxPolicy`] is the real one; tests script their own.
pub trait Policy {
    /// (frame_stack, side) of the observation it takes.
    fn input(&self) -> (usize, usize);
    /// Action probabilities for one observation (`frame_stack × side × side` bytes, oldest first).
    fn probabilities(&mut self, obs: &[u8]) -> Result<[f32; N_ACTIONS], PolicyError>;
}

/// A loaded policy file.
pub struct OnnxPolicy {
    session: Session,
    frame_stack: usize,
    side: usize,
    /// The index of the `probs` output.
    probs: usize,
}

impl OnnxPolicy {
    /// Loads ONNX Runtime (`library`: the parameter, "" for `ORT_DYLIB_PATH`) and the policy at
    /// `path`, one intra-op thread (the policy is small; the controller's loop is one thread), and
    /// checks its interface.
    pub fn load(library: &str, path: &Path) -> Result<OnnxPolicy, PolicyError> {
        if !path.is_file() {
            return Err(PolicyError::Missing(path.to_owned()));
        }
        let env = environment(&library_path(library)?)?;
        let invalid = |reason: String| PolicyError::Invalid { path: path.to_owned(), reason };
        let not_policy = |reason: String| PolicyError::NotPolicy { path: path.to_owned(), reason };
        // spinning as ONNX Runtime's default (session.intra_op.allow_spinning = 1)
        let session = session(&env, path, Threads { intra: 1, spinning: true }).map_err(invalid)?;
        let [input] = session.inputs() else {
            return Err(not_policy(format!("{} inputs, expected one (obs)", session.inputs().len())));
        };
        let (frame_stack, side) = match input.dtype() {
            ValueType::Tensor { ty: TensorElementType::Uint8, shape, .. } => match shape.to_vec()[..] {
                [n, c, h, w] if (n == -1 || n == 1) && c > 0 && h > 0 && h == w => (c as usize, h as usize),
                ref s => return Err(not_policy(format!("input shape {s:?}, expected [N, frame_stack, side, side] with N 1 or dynamic"))),
            },
            other => return Err(not_policy(format!("input {other:?}, expected a uint8 tensor [N, frame_stack, side, side]"))),
        };
        if input.name() != "obs" {
            return Err(not_policy(format!("input named {}, expected obs", input.name())));
        }
        let probs = session
            .outputs()
            .iter()
            .position(|o| o.name() == "probs")
            .ok_or_else(|| not_policy(format!("no output named probs (outputs: {:?})", session.outputs().iter().map(|o| o.name()).collect::<Vec<_>>())))?;
        match session.outputs()[probs].dtype() {
            ValueType::Tensor { ty: TensorElementType::Float32, shape, .. } if shape.last() == Some(&(N_ACTIONS as i64)) => {}
            other => return Err(not_policy(format!("output probs is {other:?}, expected float32 [N, {N_ACTIONS}]"))),
        }
        Ok(OnnxPolicy { session, frame_stack, side, probs })
    }
}

impl Policy for OnnxPolicy {
    fn input(&self) -> (usize, usize) {
        (self.frame_stack, self.side)
    }

    fn probabilities(&mut self, obs: &[u8]) -> Result<[f32; N_ACTIONS], PolicyError> {
        let want = self.frame_stack * self.side * self.side;
        if obs.len() != want {
            return Err(PolicyError::Run(format!("observation of {} bytes, expected {want}", obs.len())));
        }
        let t = Tensor::from_array(([1usize, self.frame_stack, self.side, self.side], obs.to_vec())).map_err(|e| PolicyError::Run(e.to_string()))?;
        let outputs = self.session.run(ort::inputs!["obs" => t]).map_err(|e| PolicyError::Run(e.to_string()))?;
        let (_, data) = outputs[self.probs].try_extract_tensor::<f32>().map_err(|e| PolicyError::Run(e.to_string()))?;
        let mut p = [0f32; N_ACTIONS];
        if data.len() != N_ACTIONS {
            return Err(PolicyError::Run(format!("{} probabilities, expected {N_ACTIONS}", data.len())));
        }
        p.copy_from_slice(data);
        Ok(p)
    }
}

/// A policy's output with the time it took.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timed {
    pub probabilities: [f32; N_ACTIONS],
    pub inference_ms: f32,
}

/// How far from 1 the probabilities' sum may be (float32 softmax of 7 values: ~1e-7).
const SUM_TOLERANCE: f32 = 1e-3;

/// Runs `policy` on `obs` and times it. Probabilities that are not a distribution (not finite,
/// negative, or not summing to 1: a broken export, logits instead of probabilities) are an error,
/// not an action to fly.
pub fn timed(policy: &mut dyn Policy, obs: &[u8]) -> Result<Timed, PolicyError> {
    let t0 = Instant::now();
    let probabilities = policy.probabilities(obs)?;
    let sum: f32 = probabilities.iter().sum();
    if probabilities.iter().any(|p| !p.is_finite() || *p < 0.0) || (sum - 1.0).abs() > SUM_TOLERANCE {
        return Err(PolicyError::Run(format!("probabilities {probabilities:?} are not a distribution (each finite and >= 0, summing to 1)")));
    }
    Ok(Timed { probabilities, inference_ms: (t0.elapsed().as_secs_f64() * 1e3) as f32 })
}
