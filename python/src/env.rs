//! The simulator for Python: one environment with Gymnasium's step contract, and N of them
//! stepped together with autoreset, optionally across threads.

use colav_config::Valid;
use colav_env::{ACT_DIM, ComauEnv, OBS_DIM, StepInfo, derive_seed};
use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::{comau_config, finite_array};

/// What a step measured, as Gymnasium's `info` dict.
fn info_dict<'py>(py: Python<'py>, info: &StepInfo, seed: u64) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("d_target", info.d_target)?;
    d.set_item("clearance", info.d_obstacle)?;
    d.set_item("d_floor", info.d_floor)?;
    d.set_item("collided", info.collided)?;
    d.set_item("r_target", info.terms.target)?;
    d.set_item("r_action", info.terms.action)?;
    d.set_item("r_obstacle", info.terms.obstacle)?;
    d.set_item("episode_seed", seed)?;
    // What the arm took, as the safety layer made it, and which stage changed it.
    d.set_item("command", info.command.to_vec())?;
    d.set_item("intervention", info.intervention.name())?;
    Ok(d)
}

/// The configuration for `setting` and `overrides` and an environment of it. Unless an
/// override names `safety.backup_steps` or `shield.enabled`, the environment steps as colav's
/// own training does, without the backup's gate and the shield: the gate's rollouts make a step
/// near the obstacle some twenty times dearer, and a Gymnasium environment is for learning
/// (docs/usage.md).
fn comau_env(setting: Option<&str>, overrides: &[String]) -> PyResult<(Valid, ComauEnv)> {
    let ungated = ["safety.backup_steps=0", "shield.enabled=false"].map(String::from).into_iter();
    let overrides: Vec<String> = ungated.chain(overrides.iter().cloned()).collect();
    let cfg = comau_config(setting, &overrides)?;
    let env = ComauEnv::new(&cfg.scene()).map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok((cfg, env))
}

/// Where an environment is in its episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    NotReset,
    Running,
    Over,
}

/// One COMAU environment (the `colav/Comau-v0` Gymnasium environment wraps it).
#[pyclass(module = "colav._colav")]
pub struct Env {
    cfg: Valid,
    env: ComauEnv,
    phase: Phase,
    seed: u64,
}

#[pymethods]
impl Env {
    #[new]
    #[pyo3(signature = (setting=None, overrides=Vec::new()))]
    fn new(setting: Option<&str>, overrides: Vec<String>) -> PyResult<Self> {
        let (cfg, env) = comau_env(setting, &overrides)?;
        Ok(Self { cfg, env, phase: Phase::NotReset, seed: 0 })
    }

    /// Starts episode `seed` (the episode `colav eval` runs as episode k when `seed` is
    /// `episode_seed(S, k)`); returns the state and the start's info.
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: u64,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyDict>)> {
        self.env.reset(seed);
        self.phase = Phase::Running;
        self.seed = seed;
        let obs = PyArray1::from_slice(py, &self.env.observation());
        Ok((obs, info_dict(py, self.env.last(), seed)?))
    }

    /// Applies a normalised action (shape (6,), finite; entries beyond [-1, 1] are clipped as
    /// the arm clips them): `(obs, reward, terminated, truncated, info)`. The reward is the
    /// task's, unscaled (training scales it by `reward.scale`).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, f64, bool, bool, Bound<'py, PyDict>)> {
        match self.phase {
            Phase::NotReset => return Err(PyRuntimeError::new_err("call reset() before step()")),
            Phase::Over => {
                return Err(PyRuntimeError::new_err(
                    "the episode is over (terminated or truncated): call reset()",
                ));
            }
            Phase::Running => {}
        }
        let a = finite_array(action, "action", &[ACT_DIM])?;
        // colav's own step: the safety layer and the filter's correction cost in the reward.
        let info = colav_episode::Task::step(&mut self.env, &a);
        if info.done() {
            self.phase = Phase::Over;
        }
        let obs = PyArray1::from_slice(py, &self.env.observation());
        Ok((obs, info.reward, info.terminal, info.truncated, info_dict(py, &info, self.seed)?))
    }

    /// Steps per episode (`env.episode_steps`).
    #[getter]
    fn episode_steps(&self) -> u32 {
        self.cfg.env.episode_steps
    }

    /// Control period, seconds (`env.dt`).
    #[getter]
    fn dt(&self) -> f64 {
        self.cfg.env.dt
    }

    /// `reward.scale`, the factor training applies to rewards.
    #[getter]
    fn reward_scale(&self) -> f64 {
        self.cfg.reward.scale
    }

    /// The full configuration this environment runs, as TOML.
    #[getter]
    fn config_toml(&self) -> String {
        self.cfg.to_toml()
    }

    /// The simulator's state in physical units: joint angles and velocities, tip, target,
    /// obstacle centre and velocity, obstacle radius.
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let (po, vo) = self.env.obstacle_state();
        let v3 = |v: nalgebra::Vector3<f64>| [v.x, v.y, v.z];
        d.set_item("q", self.env.q().to_vec())?;
        d.set_item("qd", self.env.qd().to_vec())?;
        d.set_item("tip", v3(self.env.tip()))?;
        d.set_item("target", v3(self.env.target()))?;
        d.set_item("obstacle", v3(po))?;
        d.set_item("obstacle_velocity", v3(vo))?;
        d.set_item("obstacle_radius", self.cfg.obstacle.radius)?;
        d.set_item("steps", self.env.steps())?;
        Ok(d)
    }
}

/// One environment's result of a vector step.
#[derive(Clone, Copy)]
struct Row {
    obs: [f64; OBS_DIM],
    info: StepInfo,
}

/// One environment of a vector and its stream of episode seeds.
struct Slot {
    env: ComauEnv,
    base: u64,
    episodes: u64,
    /// Its episode ended at the last step: the next step resets it (Gymnasium's next-step
    /// autoreset) instead of applying the action.
    ended: bool,
}

impl Slot {
    fn reset(&mut self) -> Row {
        // The first episode is the one `Env.reset(seed=base)` starts, the next ones its stream.
        let seed =
            if self.episodes == 0 { self.base } else { derive_seed(self.base, self.episodes) };
        self.env.reset(seed);
        self.episodes += 1;
        self.ended = false;
        Row { obs: self.env.observation(), info: StepInfo::default() }
    }

    fn step(&mut self, action: &[f64]) -> Row {
        if self.ended {
            return self.reset();
        }
        let info = colav_episode::Task::step(&mut self.env, action);
        self.ended = info.done();
        Row { obs: self.env.observation(), info }
    }
}

/// N COMAU environments stepped together in Rust (`colav.vector.ComauVectorEnv` wraps it).
#[pyclass(module = "colav._colav")]
pub struct VecEnv {
    slots: Vec<Slot>,
    threads: usize,
    rows: Vec<Row>,
}

#[pymethods]
impl VecEnv {
    #[new]
    #[pyo3(signature = (num_envs, setting=None, overrides=Vec::new(), threads=1))]
    fn new(
        num_envs: usize,
        setting: Option<&str>,
        overrides: Vec<String>,
        threads: usize,
    ) -> PyResult<Self> {
        if num_envs == 0 || threads == 0 {
            return Err(PyValueError::new_err("num_envs and threads must be >= 1"));
        }
        let (_, env) = comau_env(setting, &overrides)?;
        let slots = (0..num_envs)
            .map(|_| Slot { env: env.clone(), base: 0, episodes: 0, ended: false })
            .collect();
        let blank = Row { obs: [0.0; OBS_DIM], info: StepInfo::default() };
        Ok(Self { slots, threads, rows: vec![blank; num_envs] })
    }

    /// Resets every environment: environment i starts the episode `Env.reset(seeds[i])` starts,
    /// and its autoresets go on with `episode_seed(seeds[i], k)`, k = 1, 2, ... Returns the
    /// states, shape (N, 24).
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Vec<u64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        if seeds.len() != self.slots.len() {
            return Err(PyValueError::new_err(format!(
                "expected {} seeds, got {}",
                self.slots.len(),
                seeds.len()
            )));
        }
        for ((slot, row), &seed) in self.slots.iter_mut().zip(&mut self.rows).zip(&seeds) {
            (slot.base, slot.episodes) = (seed, 0);
            *row = slot.reset();
        }
        self.observations(py)
    }

    /// Steps every environment with its row of `actions` (shape (N, 6), finite); one whose
    /// episode ended at the previous step is reset instead (reward 0). Returns `(obs, reward,
    /// terminated, truncated, d_target, clearance, collided)`, arrays over the N environments.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
    )> {
        let n = self.slots.len();
        let a = finite_array(actions, "actions", &[n, ACT_DIM])?;
        let threads = self.threads.min(n);
        let (slots, rows) = (&mut self.slots, &mut self.rows);
        py.detach(|| step_all(slots, rows, &a, threads));
        let col = |f: &dyn Fn(&StepInfo) -> f64| -> Vec<f64> {
            self.rows.iter().map(|r| f(&r.info)).collect()
        };
        let flag = |f: &dyn Fn(&StepInfo) -> bool| -> Vec<bool> {
            self.rows.iter().map(|r| f(&r.info)).collect()
        };
        Ok((
            self.observations(py)?,
            PyArray1::from_vec(py, col(&|i| i.reward)),
            PyArray1::from_vec(py, flag(&|i| i.terminal)),
            PyArray1::from_vec(py, flag(&|i| i.truncated)),
            PyArray1::from_vec(py, col(&|i| i.d_target)),
            PyArray1::from_vec(py, col(&|i| i.d_obstacle)),
            PyArray1::from_vec(py, flag(&|i| i.collided)),
        ))
    }

    /// Number of environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.slots.len()
    }
}

impl VecEnv {
    fn observations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let flat: Vec<f64> = self.rows.iter().flat_map(|r| r.obs).collect();
        PyArray1::from_vec(py, flat).reshape([self.rows.len(), OBS_DIM])
    }
}

/// Steps `slots` with `actions` (row-major, ACT_DIM per slot) into `rows`, in `threads`
/// contiguous shares; each environment is independent, so the result is the serial one.
fn step_all(slots: &mut [Slot], rows: &mut [Row], actions: &[f64], threads: usize) {
    let run = |slots: &mut [Slot], rows: &mut [Row], actions: &[f64]| {
        for ((s, r), a) in slots.iter_mut().zip(rows).zip(actions.chunks_exact(ACT_DIM)) {
            *r = s.step(a);
        }
    };
    if threads <= 1 {
        return run(slots, rows, actions);
    }
    // rayon's pool: threads that live between steps (spawning them per step cost about what
    // the second thread saved).
    use rayon::prelude::*;
    let per = slots.len().div_ceil(threads);
    slots
        .par_chunks_mut(per)
        .zip(rows.par_chunks_mut(per))
        .zip(actions.par_chunks(per * ACT_DIM))
        .for_each(|((s, r), a)| run(s, r, a));
}
