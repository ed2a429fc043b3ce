//! One episode loop for every place an agent acts, in the manner of Acme's `EnvironmentLoop`:
//! synchronous training, the actor processes and evaluation run [`run_episode`] with their own
//! [`Actor`] (what chooses actions, takes transitions and updates) and [`Observer`]s (traces).
//! Every episode yields one [`EpisodeStats`], which the metrics rows, the payloads between
//! processes and the evaluation report are made from.

pub mod stats;
pub mod task;

use colav_config::Valid;
use colav_env::StepInfo;

pub use stats::EpisodeStats;
pub use task::{Pendulum, Task};

/// The one validation entry point: checks a configuration fully for the task it names (every
/// section's ranges and, for the COMAU arm, those that depend on the robot model) and returns
/// the [`Valid`] configuration that the runners take. Every error is listed, each naming its
/// field.
pub fn validate(cfg: colav_config::Config) -> Result<Valid, colav_config::ConfigError> {
    match cfg.env.kind {
        colav_config::EnvKind::Comau => cfg.validated(|c| colav_env::check_robot(&c.scene())),
        colav_config::EnvKind::Pendulum => cfg.validated(|_| Vec::new()),
    }
}

/// Whether the loop goes on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    /// Keep stepping.
    Continue,
    /// Stop now (the learner asked, or is gone): the episode is left unfinished.
    Stop,
}

/// One step's experience, as the adder stores it.
#[derive(Debug, Clone, Copy)]
pub struct Transition<'a> {
    /// State before the step.
    pub obs: &'a [f32],
    /// Action taken, as the network produced it (before the environment's clipping).
    pub action: &'a [f32],
    /// Unscaled reward.
    pub reward: f64,
    /// State after the step.
    pub next_obs: &'a [f32],
    /// A true terminal: do not bootstrap.
    pub terminal: bool,
    /// The episode ended here, for either reason.
    pub last: bool,
}

/// What acts in an episode loop: chooses actions, takes each transition, and updates (learns,
/// or fetches weights, or checks on its learner) after each step.
pub trait Actor<T: ?Sized> {
    /// Why acting failed.
    type Error: From<std::io::Error>;
    /// Episode `episode` starts.
    fn begin_episode(&mut self, _episode: u64) {}
    /// The action for state `obs` of `task`, into `action`.
    fn select_action(
        &mut self,
        task: &T,
        obs: &[f32],
        action: &mut [f64],
    ) -> Result<(), Self::Error>;
    /// The step's transition (the adder's turn).
    fn observe(&mut self, _t: &Transition<'_>) -> Result<Flow, Self::Error> {
        Ok(Flow::Continue)
    }
    /// After each step (the learner's or the variable client's turn).
    fn update(&mut self) -> Result<Flow, Self::Error> {
        Ok(Flow::Continue)
    }
    /// The episode ended with these statistics.
    fn end_episode(&mut self, _stats: &EpisodeStats) -> Result<Flow, Self::Error> {
        Ok(Flow::Continue)
    }
}

/// Watches an episode without acting in it (a trace writer).
pub trait Observer<T: ?Sized> {
    /// Episode `episode` was reset.
    fn on_reset(&mut self, _episode: u64, _task: &T) -> std::io::Result<()> {
        Ok(())
    }
    /// `task` took `action` and measured `info`.
    fn on_step(&mut self, task: &T, action: &[f64], info: &StepInfo) -> std::io::Result<()>;
}

/// How an episode ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Outcome {
    /// It ran to its end.
    Finished(EpisodeStats),
    /// The actor stopped it part way.
    Stopped(EpisodeStats),
}

impl Outcome {
    /// What the episode measured, however it ended.
    pub fn stats(self) -> EpisodeStats {
        match self {
            Outcome::Finished(s) | Outcome::Stopped(s) => s,
        }
    }
}

/// Runs episode `episode` of `task`, reset from `seed`, with `actor`; `reach_radius` decides
/// what counts as on target.
pub fn run_episode<T: Task + ?Sized, A: Actor<T>>(
    task: &mut T,
    episode: u64,
    seed: u64,
    reach_radius: f64,
    actor: &mut A,
    observers: &mut [&mut dyn Observer<T>],
) -> Result<Outcome, A::Error> {
    let start = task.reset(seed);
    let mut stats = EpisodeStats::start(&start, reach_radius);
    actor.begin_episode(episode);
    for o in observers.iter_mut() {
        o.on_reset(episode, task)?;
    }
    let (obs_dim, act_dim) = (task.obs_dim(), task.act_dim());
    let (mut obs, mut next_obs) = (vec![0.0f32; obs_dim], vec![0.0f32; obs_dim]);
    let (mut action, mut act32) = (vec![0.0f64; act_dim], vec![0.0f32; act_dim]);
    task.observe(&mut obs);
    loop {
        actor.select_action(task, &obs, &mut action)?;
        let info = task.step(&action);
        for o in observers.iter_mut() {
            o.on_step(task, &action, &info)?;
        }
        stats.record(&info);
        task.observe(&mut next_obs);
        for (a, &x) in act32.iter_mut().zip(&action) {
            *a = x as f32;
        }
        let t = Transition {
            obs: &obs,
            action: &act32,
            reward: info.reward,
            next_obs: &next_obs,
            terminal: info.terminal,
            last: info.done(),
        };
        let flow = actor.observe(&t)?;
        if flow == Flow::Stop || actor.update()? == Flow::Stop {
            return Ok(Outcome::Stopped(stats));
        }
        std::mem::swap(&mut obs, &mut next_obs);
        if info.done() {
            break;
        }
    }
    if actor.end_episode(&stats)? == Flow::Stop {
        return Ok(Outcome::Stopped(stats));
    }
    Ok(Outcome::Finished(stats))
}
