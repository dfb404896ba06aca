//! The PyO3 module (feature `python`, which maturin turns on).

use crate::{default_params_json, option_names, params_from_options, Info, OptionError, ACTION_NAMES};
use plume_sim::env::{Action, EnvError, TrackingEnv};
use plume_sim::world::WorldConfig;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyBytes, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use serde_json::{Map, Number, Value};

fn env_err(e: EnvError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A Python option value as JSON, so that serde checks it against `EnvParams` like a parameter
/// file. Accepts None, bool, int, float, str, lists/tuples and dicts (str keys) of those, and
/// numpy scalars.
fn to_json(v: &Bound<'_, PyAny>, key: &str) -> PyResult<Value> {
    if v.is_none() {
        return Ok(Value::Null);
    }
    if let Ok(b) = v.cast::<PyBool>() {
        return Ok(Value::Bool(b.is_true()));
    }
    // numpy.bool (numpy.bool_ before numpy 2) is no subclass of bool, and no integer either.
    let type_name = v.get_type().name()?;
    if type_name == "bool" || type_name == "bool_" {
        return Ok(Value::Bool(v.is_truthy()?));
    }
    if v.is_instance_of::<PyInt>() {
        return match v.extract::<i64>() {
            Ok(i) => Ok(Value::from(i)),
            Err(_) => Err(PyValueError::new_err(format!("option '{key}': integer {v} is out of range"))),
        };
    }
    if let Ok(f) = v.cast::<PyFloat>() {
        return float(f.value(), key);
    }
    if let Ok(s) = v.cast::<PyString>() {
        return Ok(Value::String(s.to_str()?.to_owned()));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let mut out = Vec::new();
        for item in v.try_iter()? {
            out.push(to_json(&item?, key)?);
        }
        return Ok(Value::Array(out));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut out = Map::new();
        for (k, x) in d.iter() {
            let k: String = k.extract().map_err(|_| PyTypeError::new_err(format!("option '{key}': dict keys must be str")))?;
            let x = to_json(&x, &format!("{key}.{k}"))?;
            out.insert(k, x);
        }
        return Ok(Value::Object(out));
    }
    // numpy integers have __index__, numpy floats __float__.
    if let Ok(i) = v.extract::<i64>() {
        return Ok(Value::from(i));
    }
    if let Ok(f) = v.extract::<f64>() {
        return float(f, key);
    }
    Err(PyTypeError::new_err(format!("option '{key}': unsupported value of type {type_name}")))
}

fn float(f: f64, key: &str) -> PyResult<Value> {
    Number::from_f64(f).map(Value::Number).ok_or_else(|| PyValueError::new_err(format!("option '{key}': {f} is not a finite number")))
}

fn from_json<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => match n.as_i64() {
            Some(i) => i.into_pyobject(py)?.into_any(),
            None => n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any(),
        },
        Value::String(s) => PyString::new(py, s).into_any(),
        Value::Array(a) => PyList::new(py, a.iter().map(|x| from_json(py, x)).collect::<PyResult<Vec<_>>>()?)?.into_any(),
        Value::Object(m) => {
            let d = PyDict::new(py);
            for (k, x) in m {
                d.set_item(k, from_json(py, x)?)?;
            }
            d.into_any()
        }
    })
}

fn info_dict<'py>(py: Python<'py>, i: &Info) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("eh", i.eh)?;
    d.set_item("ev", i.ev)?;
    d.set_item("cx", i.cx)?;
    d.set_item("cy", i.cy)?;
    d.set_item("area_px", i.area_px)?;
    d.set_item("segment_valid", i.segment_valid)?;
    d.set_item("smoke_visible", i.smoke_visible)?;
    d.set_item("lost_s", i.lost_s)?;
    d.set_item("inside_plume", i.inside_plume)?;
    d.set_item("outside_s", i.outside_s)?;
    d.set_item("time_s", i.time_s)?;
    d.set_item("position", (i.position[0], i.position[1], i.position[2]))?;
    d.set_item("scenario", &i.scenario)?;
    d.set_item("end", i.end)?;
    Ok(d)
}

/// TrackingEnv(seed=0, **options): the in-plume tracking task (plume_sim::env::TrackingEnv).
///
/// options: any field of plume_sim's EnvParams (see OPTION_NAMES and default_params()), e.g.
/// obs_size, frame_stack, scenarios, randomise, dt_s, mask_threshold_kgpm2, max_episode_s. An
/// unknown option raises TypeError naming it; a bad value raises ValueError. The constructor
/// already resets (with `seed`).
#[pyclass(name = "TrackingEnv", module = "plumetrack_sim._native")]
pub struct PyTrackingEnv {
    env: TrackingEnv,
    /// The info of the last reset or step.
    info: Info,
}

#[pymethods]
impl PyTrackingEnv {
    #[new]
    #[pyo3(signature = (seed = 0, **options))]
    fn new(py: Python<'_>, seed: u64, options: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut m = Map::new();
        if let Some(d) = options {
            for (k, v) in d.iter() {
                let k: String = k.extract()?;
                let v = to_json(&v, &k)?;
                m.insert(k, v);
            }
        }
        let p = params_from_options(m).map_err(|e| match e {
            OptionError::Unknown { .. } => PyTypeError::new_err(format!("TrackingEnv: {e}")),
            OptionError::Invalid(_) => PyValueError::new_err(format!("TrackingEnv: {e}")),
        })?;
        let env = py.detach(|| TrackingEnv::new(&p, &WorldConfig::default(), seed)).map_err(env_err)?;
        let info = Info::at_reset(&env);
        Ok(PyTrackingEnv { env, info })
    }

    /// reset(seed=None) -> bytes: a new episode; the observation, frame_stack × obs_size × obs_size
    /// bytes (oldest frame first, row-major, 0 or 255). Without a seed the env's generator goes on.
    #[pyo3(signature = (seed = None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> PyResult<Bound<'py, PyBytes>> {
        let env = &mut self.env;
        let obs = py.detach(|| env.reset(seed)).map_err(env_err)?;
        self.info = Info::at_reset(&self.env);
        Ok(PyBytes::new(py, &obs))
    }

    /// step(action: int) -> (obs: bytes, reward: float, terminated: bool, truncated: bool, info: dict).
    /// Releases the GIL while the world steps. An action outside 0..=6 raises ValueError.
    #[allow(clippy::type_complexity)]
    fn step<'py>(&mut self, py: Python<'py>, action: i64) -> PyResult<(Bound<'py, PyBytes>, f64, bool, bool, Bound<'py, PyDict>)> {
        let env = &mut self.env;
        let (obs, r) = py.detach(|| env.step(action)).map_err(env_err)?;
        self.info = Info::from_step(&r.info);
        Ok((PyBytes::new(py, &obs), r.reward, r.terminated, r.truncated, info_dict(py, &self.info)?))
    }

    /// info() -> dict: the info of the last reset or step.
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        info_dict(py, &self.info)
    }

    /// observation() -> bytes: the current observation (as reset/step returned it).
    fn observation<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, &self.env.observation())
    }

    /// rendered_mask() -> bytes: the newest mask as rendered, render_side × render_side bytes
    /// (0/255, perception's errors applied when `noise` asks for them), before reduce_mask made it
    /// the observation's newest frame.
    fn rendered_mask<'py>(&self, py: Python<'py>) -> Bound<'py, PyBytes> {
        PyBytes::new(py, self.env.rendered_mask())
    }

    /// (frame_stack, obs_size, obs_size).
    #[getter]
    fn observation_shape(&self) -> (usize, usize, usize) {
        let p = self.env.params();
        (p.frame_stack as usize, p.obs_size as usize, p.obs_size as usize)
    }

    /// Bytes of an observation: frame_stack × obs_size².
    #[getter]
    fn observation_len(&self) -> usize {
        self.env.observation_len()
    }

    /// The parameters in force, as a dict (the defaults with the options applied).
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v = serde_json::to_value(self.env.params()).map_err(|e| PyValueError::new_err(e.to_string()))?;
        from_json(py, &v)
    }

    /// The wind scenario of the current episode.
    #[getter]
    fn scenario(&self) -> String {
        self.env.scenario().to_string()
    }

    fn __repr__(&self) -> String {
        let p = self.env.params();
        format!("TrackingEnv(obs_size={}, frame_stack={}, scenario='{}', t={:.1}s)", p.obs_size, p.frame_stack, self.env.scenario(), self.env.world().time_s())
    }
}

/// reward(eh, ev, action) -> float: the paper's region reward (DESIGN §3) for taking `action` when
/// the segment's errors are (eh, ev); eh = cx − 0.5 (right +), ev = 0.5 − cy (up +). Boundaries:
/// |eh| < 0.25 is the centre (±0.25 outer), |ev| <= 0.15 is level, |eh| < 0.02 the centre band.
#[pyfunction]
fn reward(eh: f64, ev: f64, action: i64) -> PyResult<f64> {
    let a = Action::from_index(action).ok_or_else(|| env_err(EnvError::Action(action)))?;
    Ok(plume_sim::env::reward(eh, ev, a))
}

/// reduce_mask(mask: bytes, width, height, side) -> bytes: a width × height mask (non-zero is
/// smoke) reduced to side × side, 0/255, by area averaging (at least half covered → 255): what the
/// environment does to its rendered mask and the DRL controller to `smoke/mask`
/// (plume_tracking::observation::reduce_mask).
#[pyfunction]
fn reduce_mask<'py>(py: Python<'py>, mask: &[u8], width: usize, height: usize, side: usize) -> PyResult<Bound<'py, PyBytes>> {
    if width == 0 || height == 0 || side == 0 {
        return Err(PyValueError::new_err(format!("reduce_mask: sizes must be > 0, got {width} x {height} -> {side}")));
    }
    if width.checked_mul(height) != Some(mask.len()) {
        return Err(PyValueError::new_err(format!("reduce_mask: {} bytes is not {width} x {height}", mask.len())));
    }
    let out = py.detach(|| plume_sim::env::reduce_mask(mask, width, height, side));
    Ok(PyBytes::new(py, &out))
}

/// default_params() -> dict: every option with its default.
#[pyfunction]
fn default_params(py: Python<'_>) -> PyResult<Bound<'_, PyAny>> {
    from_json(py, &Value::Object(default_params_json()))
}

/// plumetrack_sim._native: plume_sim's in-plume smoke tracking task (DESIGN §3), in Rust.
///
/// Usually used through plumetrack_sim.PlumeTrackEnv (a gymnasium.Env, id "PlumeTrack-v0").
/// Directly:
///
///     from plumetrack_sim import _native
///     env = _native.TrackingEnv(seed=1, obs_size=64, scenarios=["S"])
///     obs = env.reset(seed=1)            # bytes, frame_stack * obs_size * obs_size, 0/255
///     obs, reward, terminated, truncated, info = env.step(3)    # ACTION_NAMES[3] == "left"
///
/// info: eh, ev, cx, cy, area_px, segment_valid, smoke_visible, lost_s, inside_plume, outside_s,
/// time_s, position (x, y, z ENU m), scenario, end ("running", "smoke_lost", "outside_plume",
/// "source_reached", "time_limit").
/// reward(eh, ev, action) is the reward table, reduce_mask(mask, width, height, side) the
/// reduction of a mask to the policy's input; ACTION_NAMES, SCENARIOS, OPTION_NAMES and
/// default_params() describe the rest. Errors raise ValueError; unknown options TypeError.
/// step() releases the GIL.
#[pymodule]
mod _native {
    use super::*;
    #[pymodule_export]
    use super::{default_params, reduce_mask, reward, PyTrackingEnv};

    #[pymodule_init]
    fn init(m: &Bound<'_, PyModule>) -> PyResult<()> {
        m.add("ACTION_NAMES", PyTuple::new(m.py(), ACTION_NAMES)?)?;
        m.add("N_ACTIONS", ACTION_NAMES.len())?;
        m.add("SCENARIOS", PyTuple::new(m.py(), plume_sim::wind::SCENARIOS)?)?;
        m.add("OPTION_NAMES", PyTuple::new(m.py(), option_names())?)?;
        Ok(())
    }
}
