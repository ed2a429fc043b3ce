//! `colav._colav`, the native half of the Python package `colav`: the COMAU simulator one at a
//! time (`env::Env`) and N at a time (`env::VecEnv`), the evaluation episodes
//! (`evaluate::evaluate`), model policies, the classic controllers and replay files
//! (`models`), and the safety layer as a component (`safety`). The Python half (`colav/`) wraps them in Gymnasium's interfaces.
//!
//! Every input from Python is checked here and refused with a Python exception naming what is
//! wrong; nothing a caller passes can crash the interpreter.

mod env;
mod evaluate;
mod models;
mod safety;

use colav_config::{Config, EnvKind, Valid};
use numpy::{PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

/// The configuration of the COMAU task for `setting` with `overrides` (`section.key=value`, as
/// `--set` takes them), fully validated; every error becomes a `ValueError` with the CLI's text.
fn comau_config(setting: Option<&str>, overrides: &[String]) -> PyResult<Valid> {
    let mut cfg = Config::default();
    if let Some(s) = setting {
        cfg.env.setting = s.parse().map_err(PyValueError::new_err)?;
    }
    for o in overrides {
        cfg.apply_override(o).map_err(|e| PyValueError::new_err(e.to_string()))?;
    }
    if cfg.env.kind != EnvKind::Comau {
        return Err(PyValueError::new_err(format!(
            "env.kind = {}: this package runs the COMAU task only (env.kind = comau)",
            cfg.env.kind
        )));
    }
    colav_episode::validate(cfg).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// A float array from Python (NumPy float32 or float64, or a sequence of floats) as f64 values
/// with its shape; integer, boolean and other arrays are refused rather than reinterpreted.
fn float_array(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<(Vec<f64>, Vec<usize>)> {
    if let Ok(a) = obj.extract::<PyReadonlyArrayDyn<'_, f64>>() {
        return Ok((a.as_array().iter().copied().collect(), a.shape().to_vec()));
    }
    if let Ok(a) = obj.extract::<PyReadonlyArrayDyn<'_, f32>>() {
        return Ok((a.as_array().iter().map(|&x| x as f64).collect(), a.shape().to_vec()));
    }
    if let Ok(dtype) = obj.getattr("dtype") {
        return Err(PyTypeError::new_err(format!(
            "{what} must be a float32 or float64 array, got dtype {dtype}"
        )));
    }
    if let Ok(v) = obj.extract::<Vec<f64>>() {
        let n = v.len();
        return Ok((v, vec![n]));
    }
    Err(PyTypeError::new_err(format!(
        "{what} must be a float array or a sequence of floats, got {}",
        obj.get_type().name()?
    )))
}

/// `float_array` of exactly `shape`, every value finite.
fn finite_array(obj: &Bound<'_, PyAny>, what: &str, shape: &[usize]) -> PyResult<Vec<f64>> {
    let (values, got) = float_array(obj, what)?;
    if got != shape {
        return Err(PyValueError::new_err(format!(
            "{what} must have shape {shape:?}, got {got:?}"
        )));
    }
    if let Some(i) = values.iter().position(|x| !x.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{what} must be finite: entry {i} is {}",
            values[i]
        )));
    }
    Ok(values)
}

/// The seed of episode `index` of the episode set seeded by `seed`: episode k of `colav eval
/// --seed S` is reset with `episode_seed(S, k)`.
#[pyfunction]
fn episode_seed(seed: u64, index: u64) -> u64 {
    colav_env::derive_seed(seed, index)
}

#[pymodule]
fn _colav(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<env::Env>()?;
    m.add_class::<env::VecEnv>()?;
    m.add_class::<models::Policy>()?;
    m.add_class::<models::Controller>()?;
    m.add_class::<safety::SafetyLayer>()?;
    m.add_function(wrap_pyfunction!(evaluate::evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(models::load_replay, m)?)?;
    m.add_function(wrap_pyfunction!(episode_seed, m)?)?;
    m.add("OBS_DIM", colav_env::OBS_DIM)?;
    m.add("ACT_DIM", colav_env::ACT_DIM)?;
    m.add("STATE_LAYOUT", colav_env::STATE_LAYOUT)?;
    m.add("EVAL_SEED", Config::default().run.eval_seed)?;
    m.add("EVAL_EPISODES", Config::default().run.eval_episodes)?;
    Ok(())
}
