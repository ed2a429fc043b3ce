//! `colav.evaluate`: any Python callable `obs -> action` on exactly the episodes `colav eval`
//! runs, scored by the same report.

use colav_env::{ACT_DIM, ComauEnv};
use colav_episode::Actor;
use numpy::PyArray1;
use pyo3::prelude::*;

use crate::models::Controller;
use crate::{comau_config, finite_array};
use colav_config::{Residual, Valid};
use pyo3::exceptions::PyValueError;

/// A Python callable as the episode loop's actor. A Python exception stops the evaluation and
/// is raised again to the caller unchanged.
struct Callable<'py> {
    policy: Bound<'py, PyAny>,
    raised: Option<PyErr>,
}

impl Callable<'_> {
    fn act(&self, env: &ComauEnv, action: &mut [f64]) -> PyResult<()> {
        let obs = PyArray1::from_slice(self.policy.py(), &env.observation());
        let out = self.policy.call1((obs,))?;
        let a = finite_array(&out, "the policy's action", &[ACT_DIM])?;
        action.copy_from_slice(&a);
        Ok(())
    }
}

impl Actor<ComauEnv> for Callable<'_> {
    type Error = std::io::Error;
    fn select_action(
        &mut self,
        env: &ComauEnv,
        _: &[f32],
        action: &mut [f64],
    ) -> std::io::Result<()> {
        self.act(env, action).map_err(|e| {
            self.raised = Some(e);
            std::io::Error::other("the Python policy raised")
        })
    }
}

/// Runs `policy` (called with each float64 state of shape (24,), returning an action of shape
/// (6,)) on `episodes` evaluation episodes of `setting`, episode k reset from
/// `episode_seed(seed, k)`, and returns `colav eval --json`'s report as a JSON string.
/// `seed` defaults to `run.eval_seed` and `episodes` to `run.eval_episodes`, as in `colav eval`.
#[pyfunction]
#[pyo3(signature = (policy, setting=None, episodes=None, seed=None, overrides=Vec::new(), name="python", per_episode=false))]
#[allow(clippy::too_many_arguments)]
pub fn evaluate(
    policy: &Bound<'_, PyAny>,
    setting: Option<&str>,
    episodes: Option<u32>,
    seed: Option<u64>,
    overrides: Vec<String>,
    name: &str,
    per_episode: bool,
) -> PyResult<String> {
    if !policy.is_callable() {
        return Err(pyo3::exceptions::PyTypeError::new_err(
            "policy must be callable: obs -> action",
        ));
    }
    // A classic controller acts as published, as in `colav baseline`, unless the overrides
    // turn the safety filter on for it.
    let is_controller = policy.cast::<Controller>().is_ok();
    let overrides: Vec<String> = is_controller
        .then(|| "safety.enabled=false".to_string())
        .into_iter()
        .chain(overrides)
        .collect();
    let cfg = comau_config(setting, &overrides)?;
    ensure_controller_acts_alone(policy, &cfg)?;
    let episodes = episodes.unwrap_or(cfg.run.eval_episodes);
    if episodes == 0 {
        return Err(pyo3::exceptions::PyValueError::new_err("episodes must be >= 1"));
    }
    let seed = seed.unwrap_or(cfg.run.eval_seed);
    let mut actor = Callable { policy: policy.clone(), raised: None };
    let result = colav_eval::evaluate(&cfg, name, episodes, seed, &mut actor, None);
    if let Some(e) = actor.raised {
        return Err(e);
    }
    let mut report =
        result.map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
    if !per_episode {
        report.per_episode.clear();
    }
    Ok(report.to_json())
}

/// Refuses a colav controller as the policy of a residual task (`env.residual`), where its
/// actions would be taken as corrections and so added to a controller's: `colav baseline`
/// refuses the same.
fn ensure_controller_acts_alone(policy: &Bound<'_, PyAny>, cfg: &Valid) -> PyResult<()> {
    let residual = cfg.env.residual;
    match policy.cast::<Controller>() {
        Ok(c) if residual != Residual::None => Err(PyValueError::new_err(format!(
            "colav.controller({:?}) acts alone, but env.residual = {residual} makes every action a \
             correction to the {residual} controller's: leave env.residual at none to evaluate it",
            c.borrow().name()
        ))),
        _ => Ok(()),
    }
}
