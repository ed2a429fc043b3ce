//! The safety layer as a component for Python (`colav.SafetyLayer`): colav's filter, backup's
//! gate and shield on a state a caller measured, for a command from any controller.

use colav_config::Valid;
use colav_env::ACT_DIM;
use colav_safety::{Measured, Track};
use nalgebra::Vector3;
use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::{comau_config, finite_array};

/// colav's safety layer with the settings of `setting` and `overrides` (the defaults: the
/// filter, the backup's gate and the shield on, as `colav eval` runs them).
#[pyclass(module = "colav._colav")]
pub struct SafetyLayer {
    cfg: Valid,
    layer: colav_safety::SafetyLayer,
}

#[pymethods]
impl SafetyLayer {
    #[new]
    #[pyo3(signature = (setting=None, overrides=Vec::new()))]
    fn new(setting: Option<&str>, overrides: Vec<String>) -> PyResult<Self> {
        let cfg = comau_config(setting, &overrides)?;
        let layer = colav_safety::SafetyLayer::new(&cfg.scene())
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(Self { cfg, layer })
    }

    /// The command to send for `command` (normalised, shape (6,): a value of 1 is joint j's
    /// `env.velocity_bound[j]`) with the arm at joint angles `q` (rad) and velocities `qd`
    /// (rad/s), and the obstacle's centre sensed at `obstacle` (metres, base frame; None: the
    /// track is lost, and the arm brakes) `age` seconds before the command takes effect,
    /// moving at `obstacle_velocity` if known. Returns a dict: `command` (normalised),
    /// `joint_velocity` (rad/s), `intervention` (none, filter, gate, limits, evade or brake),
    /// `shield_margin` and `separation_margin` (metres).
    #[pyo3(signature = (q, qd, command, obstacle=None, obstacle_velocity=None, age=0.0))]
    #[allow(clippy::too_many_arguments)]
    fn decide<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        command: &Bound<'py, PyAny>,
        obstacle: Option<&Bound<'py, PyAny>>,
        obstacle_velocity: Option<&Bound<'py, PyAny>>,
        age: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let six = |x, what| -> PyResult<[f64; ACT_DIM]> {
            let v = finite_array(x, what, &[ACT_DIM])?;
            Ok(std::array::from_fn(|i| v[i]))
        };
        let three = |x, what| -> PyResult<Vector3<f64>> {
            Ok(Vector3::from_column_slice(&finite_array(x, what, &[3])?))
        };
        let track = match obstacle {
            None => None,
            Some(p) => Some(Track {
                position: three(p, "obstacle")?,
                velocity: obstacle_velocity.map(|v| three(v, "obstacle_velocity")).transpose()?,
                age,
            }),
        };
        let state = Measured { q: six(q, "q")?, qd: six(qd, "qd")?, obstacle: track };
        let safe = self
            .layer
            .decide(&state, &six(command, "command")?)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        let d = PyDict::new(py);
        d.set_item("command", PyArray1::from_slice(py, &safe.command))?;
        d.set_item("joint_velocity", PyArray1::from_slice(py, &safe.joint_velocity))?;
        d.set_item("intervention", safe.intervention.name())?;
        d.set_item("shield_margin", safe.shield_margin)?;
        d.set_item("separation_margin", safe.separation_margin)?;
        Ok(d)
    }

    /// The full configuration it decides with, as TOML.
    #[getter]
    fn config_toml(&self) -> String {
        self.cfg.to_toml()
    }
}
