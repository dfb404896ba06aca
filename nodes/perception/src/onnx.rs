//! ONNX Runtime through `ort` (`load-dynamic`): the library from the pinned PyPI wheel
//! (`onnxruntime==1.31.1`, put in `.local/lib/` by scripts/setup.sh), found through a parameter or
//! `ORT_DYLIB_PATH`; a YOLOv8 model checked for the ultralytics export layout when it is loaded.
//! Every failure is an error naming what was wrong: no library, a file that is not the library,
//! a missing or corrupt model, a model that is not a YOLOv8 det/seg export.
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use ort::environment::Environment;
use ort::session::Session;
use ort::value::{Tensor, ValueType};

use crate::decode::{DecodeError, OutputLayout};

/// The environment variable `ort` and our nodes read for the library.
pub const ORT_DYLIB_PATH: &str = "ORT_DYLIB_PATH";

#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("ONNX Runtime library not found: no onnxruntime.library parameter and {ORT_DYLIB_PATH} is not set (scripts/setup.sh puts libonnxruntime.so.1.31.1 in .local/lib and `source .local/env.sh` sets {ORT_DYLIB_PATH})")]
    LibraryNotConfigured,
    #[error("ONNX Runtime library {0} does not exist (run scripts/setup.sh, or point onnxruntime.library / {ORT_DYLIB_PATH} at libonnxruntime.so.1.31.1)")]
    LibraryMissing(PathBuf),
    #[error("cannot load ONNX Runtime from {path}: {reason}")]
    LibraryLoad { path: PathBuf, reason: String },
    #[error("model file {0} does not exist")]
    ModelMissing(PathBuf),
    #[error("cannot load model {path}: {reason}")]
    ModelInvalid { path: PathBuf, reason: String },
    #[error("model {path} is not a YOLOv8 detection or segmentation export: {reason}")]
    NotYolo { path: PathBuf, reason: String },
    #[error("inference failed: {0}")]
    Run(String),
    #[error(transparent)]
    Decode(#[from] DecodeError),
}

/// The library to load: the parameter if given, else `ORT_DYLIB_PATH`; it must exist.
pub fn library_path(param: &str) -> Result<PathBuf, ModelError> {
    let p = if param.is_empty() {
        PathBuf::from(std::env::var_os(ORT_DYLIB_PATH).filter(|v| !v.is_empty()).ok_or(ModelError::LibraryNotConfigured)?)
    } else {
        PathBuf::from(param)
    };
    if !p.is_file() {
        return Err(ModelError::LibraryMissing(p));
    }
    Ok(p)
}

/// The process's ONNX Runtime environment (ONNX Runtime allows one per process).
static ENVIRONMENT: Mutex<Option<Environment>> = Mutex::new(None);

/// Load ONNX Runtime from `path` and make the process's environment, or return the one made
/// before: the library and its environment are loaded once per process, and later calls get that
/// one whatever their path.
pub fn environment(path: &Path) -> Result<Environment, ModelError> {
    let mut current = ENVIRONMENT.lock().unwrap_or_else(|p| p.into_inner());
    if let Some(e) = current.as_ref() {
        return Ok(e.clone());
    }
    let load = |reason: String| ModelError::LibraryLoad { path: path.to_owned(), reason };
    let builder = ort::init_from(path).map_err(|e| load(format!("{e:?}")))?;
    let env = builder.with_name("smoke_perception").build().map_err(|e| load(e.to_string()))?;
    *current = Some(env.clone());
    Ok(env)
}

/// Threading of a session.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Threads {
    /// Intra-op threads (the benchmark's "one core" is 1).
    pub intra: usize,
    /// Let idle worker threads spin (lower latency, burns CPU).
    pub spinning: bool,
}

/// A session on the model at `path` with `threads` and one inter-op thread (a node runs one
/// graph at a time). The error is ONNX Runtime's message, for the caller to name the file in.
pub fn session(env: &Environment, path: &Path, threads: Threads) -> Result<Session, String> {
    let builder = Session::builder(env).map_err(|e| e.to_string())?;
    let builder = builder.with_intra_threads(threads.intra.max(1)).map_err(|e| e.to_string())?;
    let builder = builder.with_inter_threads(1).map_err(|e| e.to_string())?;
    let mut builder = builder.with_intra_op_spinning(threads.spinning).map_err(|e| e.to_string())?;
    builder.commit_from_file(path).map_err(|e| e.to_string())
}

/// What a model does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Task {
    Detect,
    Segment,
}

/// A loaded YOLOv8 model.
pub struct YoloModel {
    session: Session,
    pub task: Task,
    pub input_w: usize,
    pub input_h: usize,
    pub layout: OutputLayout,
    /// Prototype tensor shape [nm, mh, mw] (segmentation).
    pub proto_shape: Option<[usize; 3]>,
}

/// Raw outputs of one inference.
#[derive(Debug, Clone, PartialEq)]
pub struct RawOutputs {
    pub output0: Vec<f32>,
    pub protos: Option<Vec<f32>>,
}

fn tensor_shape(t: &ValueType) -> Option<Vec<i64>> {
    match t {
        ValueType::Tensor { shape, .. } => Some(shape.to_vec()),
        _ => None,
    }
}

fn fixed(shape: &[i64]) -> Option<Vec<usize>> {
    shape.iter().map(|&d| usize::try_from(d).ok().filter(|&d| d > 0)).collect()
}

impl YoloModel {
    /// Load and check `path`: one input `[1, 3, H, W]`; outputs `[1, 4+nc, N]` (detection) or
    /// that plus `[1, 32, H/4, W/4]` (segmentation), fixed sizes (export with `dynamic=False`).
    pub fn load(env: &Environment, path: &Path, threads: Threads) -> Result<YoloModel, ModelError> {
        if !path.is_file() {
            return Err(ModelError::ModelMissing(path.to_owned()));
        }
        let invalid = |reason: String| ModelError::ModelInvalid { path: path.to_owned(), reason };
        let not_yolo = |reason: String| ModelError::NotYolo { path: path.to_owned(), reason };
        let session = session(env, path, threads).map_err(invalid)?;
        let [input] = session.inputs() else {
            return Err(not_yolo(format!("{} inputs, expected one image", session.inputs().len())));
        };
        let ishape = tensor_shape(input.dtype()).ok_or_else(|| not_yolo("the input is not a tensor".into()))?;
        let (input_w, input_h) = match fixed(&ishape).as_deref() {
            Some([1, 3, h, w]) => (*w, *h),
            _ => return Err(not_yolo(format!("input shape {ishape:?}, expected [1, 3, H, W] with fixed H and W"))),
        };
        let shapes: Vec<Vec<i64>> = session.outputs().iter().map(|o| tensor_shape(o.dtype()).unwrap_or_default()).collect();
        let out0 = fixed(&shapes[0]).ok_or_else(|| not_yolo(format!("output shape {:?} is not fixed", shapes[0])))?;
        let (task, proto) = match shapes.len() {
            1 => (Task::Detect, None),
            2 => (Task::Segment, Some(fixed(&shapes[1]).ok_or_else(|| not_yolo(format!("prototype shape {:?} is not fixed", shapes[1])))?)),
            n => return Err(not_yolo(format!("{n} outputs, expected 1 (detection) or 2 (segmentation)"))),
        };
        let layout = OutputLayout::new(&out0, proto.as_deref()).map_err(|e| not_yolo(e.to_string()))?;
        let proto_shape = proto.map(|p| [p[1], p[2], p[3]]);
        Ok(YoloModel { session, task, input_w, input_h, layout, proto_shape })
    }

    /// One inference on a letterboxed input (`3 * input_h * input_w` floats).
    pub fn run(&mut self, input: Vec<f32>) -> Result<RawOutputs, ModelError> {
        let t = Tensor::from_array(([1usize, 3, self.input_h, self.input_w], input)).map_err(|e| ModelError::Run(e.to_string()))?;
        let outputs = self.session.run(ort::inputs![t]).map_err(|e| ModelError::Run(e.to_string()))?;
        let take = |i: usize| -> Result<Vec<f32>, ModelError> {
            let (_, data) = outputs[i].try_extract_tensor::<f32>().map_err(|e| ModelError::Run(e.to_string()))?;
            Ok(data.to_vec())
        };
        let output0 = take(0)?;
        let protos = if self.task == Task::Segment { Some(take(1)?) } else { None };
        Ok(RawOutputs { output0, protos })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The library setup.sh installs (scripts/test.sh also exports ORT_DYLIB_PATH).
    fn installed_library() -> PathBuf {
        std::env::var_os(ORT_DYLIB_PATH)
            .map(PathBuf::from)
            .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../.local/lib/libonnxruntime.so.1.31.1"))
    }

    #[test]
    fn library_errors_are_clear() {
        let e = library_path("/nonexistent/libonnxruntime.so").unwrap_err();
        assert!(matches!(e, ModelError::LibraryMissing(_)));
        assert!(e.to_string().contains("/nonexistent/libonnxruntime.so") && e.to_string().contains("setup.sh"), "{e}");
    }

    #[test]
    fn model_errors_are_clear() {
        let lib = installed_library();
        assert!(lib.is_file(), "{} missing: run scripts/setup.sh", lib.display());
        let env = environment(&lib).expect("the pinned library loads");
        let t = Threads { intra: 1, spinning: false };
        let missing = YoloModel::load(&env, Path::new("/nonexistent/model.onnx"), t).err().expect("refused");
        assert!(matches!(missing, ModelError::ModelMissing(_)), "{missing}");
        let corrupt = std::env::temp_dir().join(format!("corrupt-{}.onnx", std::process::id()));
        std::fs::write(&corrupt, b"\x08\x07garbage that is no protobuf model").unwrap();
        let e = YoloModel::load(&env, &corrupt, t).err().expect("refused");
        assert!(matches!(e, ModelError::ModelInvalid { .. }), "{e}");
        assert!(e.to_string().contains(&corrupt.display().to_string()), "{e}");
        std::fs::remove_file(&corrupt).ok();
    }
}
