//! What colav learnt and what it compares against, callable from Python: a model file's
//! policy, the classic controllers on observations, and replay files as NumPy arrays.

use std::path::PathBuf;

use colav_baselines::ArmState;
use colav_config::Scene;
use colav_env::{ACT_DIM, OBS_DIM};
use colav_naf::model::ModelError;
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::{comau_config, float_array};

/// The rows of a state argument: shape (width,) is one state, (N, width) a batch.
fn rows(obs: &Bound<'_, PyAny>, width: usize) -> PyResult<(Vec<f64>, Option<usize>)> {
    let (values, shape) = float_array(obs, "obs")?;
    match shape[..] {
        [w] if w == width => Ok((values, None)),
        [n, w] if w == width => Ok((values, Some(n))),
        _ => Err(PyValueError::new_err(format!(
            "obs must have shape ({width},) or (N, {width}), got {shape:?}"
        ))),
    }
}

/// Actions `out` (row-major, `width` per row) shaped as the states were: (width,) or (N, width).
fn shaped<'py, T: numpy::Element>(
    py: Python<'py>,
    out: Vec<T>,
    batch: Option<usize>,
    width: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let flat = PyArray1::from_vec(py, out);
    Ok(match batch {
        None => flat.into_any(),
        Some(n) => flat.reshape([n, width])?.into_any(),
    })
}

/// An error and its causes, as one line ("model file m.safetensors: No such file ...").
fn chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        text = format!("{text}: {c}");
        cause = c.source();
    }
    text
}

fn model_error(e: ModelError) -> PyErr {
    match e {
        ModelError::Io { .. } => PyOSError::new_err(chain(&e)),
        other => PyValueError::new_err(chain(&other)),
    }
}

/// The greedy policy mu(s) of a colav model file (`Policy.load`), as a callable on states.
#[pyclass(module = "colav._colav")]
pub struct Policy {
    policy: colav_naf::Policy,
    weights: String,
    path: String,
    metadata: std::collections::BTreeMap<String, String>,
    mu: Vec<f32>,
}

#[pymethods]
impl Policy {
    /// Loads `path`, a model.safetensors written by colav training, acting with its
    /// `weights`: "average" (what `colav eval` uses by default), "online" or "target".
    #[staticmethod]
    #[pyo3(signature = (path, weights="average"))]
    fn load(path: PathBuf, weights: &str) -> PyResult<Self> {
        // The CLI's own checks: a valid model, finite weights, a configuration that parses.
        let (model, _) = colav_agent::load_model(&path).map_err(|e| match e {
            colav_agent::LoadError::Model(m) => model_error(m),
            other => PyValueError::new_err(format!("{}: {}", path.display(), chain(&other))),
        })?;
        let params = match weights {
            "average" => model.average,
            "online" => model.online,
            "target" => model.target,
            other => {
                return Err(PyValueError::new_err(format!(
                    "unknown weights `{other}`: expected average, online or target"
                )));
            }
        };
        let act = model.layout.act_dim;
        Ok(Self {
            policy: colav_naf::Policy::new(model.layout, params),
            weights: weights.to_string(),
            path: path.display().to_string(),
            metadata: model.extra,
            mu: vec![0.0; act],
        })
    }

    /// The action for a state of shape (obs_dim,), or actions (N, act_dim) for states
    /// (N, obs_dim); float32, as the network computes them (states are rounded to float32 as
    /// `colav eval` rounds them).
    fn __call__<'py>(
        &mut self,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (o, a) = (self.policy.layout().obs_dim, self.policy.layout().act_dim);
        let (values, batch) = rows(obs, o)?;
        let states: Vec<f32> = values.iter().map(|&x| x as f32).collect();
        let mut out = Vec::with_capacity(states.len() / o * a);
        for s in states.chunks_exact(o) {
            self.policy.mu(s, &mut self.mu);
            out.extend_from_slice(&self.mu);
        }
        shaped(py, out, batch, a)
    }

    /// State size.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.policy.layout().obs_dim
    }

    /// Action size.
    #[getter]
    fn act_dim(&self) -> usize {
        self.policy.layout().act_dim
    }

    /// Which weights act.
    #[getter]
    fn weights(&self) -> &str {
        &self.weights
    }

    /// The model file's metadata (task, setting, updates, its training's configuration, ...).
    #[getter]
    fn metadata<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (k, v) in &self.metadata {
            d.set_item(k, v)?;
        }
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!("colav.Policy({:?}, weights={:?})", self.path, self.weights)
    }
}

/// A classic controller (straight or apf) acting on states: it decodes the arm's pose, the
/// target and the obstacle from the state and acts as `colav baseline` does on the simulator.
#[pyclass(module = "colav._colav")]
pub struct Controller {
    controller: colav_baselines::Controller,
    scene: Scene,
}

#[pymethods]
impl Controller {
    #[new]
    #[pyo3(signature = (name, setting=None, overrides=Vec::new()))]
    fn new(name: &str, setting: Option<&str>, overrides: Vec<String>) -> PyResult<Self> {
        let controller = name.parse().map_err(PyValueError::new_err)?;
        let scene = comau_config(setting, &overrides)?.scene();
        Ok(Self { controller, scene })
    }

    /// The action (float64) for a state of shape (24,), or actions (N, 6) for states (N, 24).
    fn __call__<'py>(
        &self,
        py: Python<'py>,
        obs: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (values, batch) = rows(obs, OBS_DIM)?;
        let mut out = Vec::with_capacity(values.len() / OBS_DIM * ACT_DIM);
        for s in values.chunks_exact(OBS_DIM) {
            let s: &[f64; OBS_DIM] = s.try_into().expect("chunks of OBS_DIM");
            out.extend(self.controller.act_on(&ArmState::from_observation(&self.scene, s)));
        }
        shaped(py, out, batch, ACT_DIM)
    }

    /// The controller's name, as `colav baseline --controller` takes it.
    #[getter]
    pub(crate) fn name(&self) -> &'static str {
        self.controller.name()
    }

    fn __repr__(&self) -> String {
        format!("colav.controller({:?})", self.controller.name())
    }
}

/// A replay file (`colav baseline --export-replay`, a run's replay.safetensors) as NumPy
/// arrays, oldest transition first: obs (N, obs_dim), action (N, act_dim), reward (N,) as
/// stored (scaled by the metadata's reward scale), next_obs, terminal (N,) bool, demo (N,)
/// bool (a controller's demonstrated transition), and the file's metadata.
#[pyfunction]
pub fn load_replay<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let (img, meta) = colav_agent::replay::file::read(&path).map_err(|e| match e {
        colav_agent::replay::file::ReplayFileError::Io { .. } => PyOSError::new_err(chain(&e)),
        _ => PyValueError::new_err(chain(&e)),
    })?;
    let n = img.len();
    let matrix = |v: &[f32], w: usize| -> PyResult<Bound<'py, PyArray2<f32>>> {
        PyArray1::from_slice(py, v).reshape([n, w])
    };
    let d = PyDict::new(py);
    d.set_item("obs", matrix(&img.obs, img.obs_dim)?)?;
    d.set_item("action", matrix(&img.act, img.act_dim)?)?;
    d.set_item("reward", PyArray1::from_slice(py, &img.reward))?;
    d.set_item("next_obs", matrix(&img.next_obs, img.obs_dim)?)?;
    let terminal: Vec<bool> = img.terminal.iter().map(|&t| t != 0).collect();
    d.set_item("terminal", PyArray1::from_vec(py, terminal))?;
    let demo: Vec<bool> = img.demo.iter().map(|&t| t != 0).collect();
    d.set_item("demo", PyArray1::from_vec(py, demo))?;
    let m = PyDict::new(py);
    for (k, v) in &meta {
        m.set_item(k, v)?;
    }
    d.set_item("metadata", m)?;
    Ok(d)
}
