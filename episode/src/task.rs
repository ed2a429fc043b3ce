//! The environments NAF trains on, behind one small interface: the COMAU arm and, to validate
//! the learner on a known benchmark, gymnasium's Pendulum-v1.

use colav_baselines::Controller;
use colav_config::{Config, ConfigError, EnvKind, Residual};
use colav_env::{ACT_DIM, ComauEnv, StepInfo};
use rand::{RngExt, SeedableRng};

/// An environment an agent can act in.
pub trait Task {
    /// State size.
    fn obs_dim(&self) -> usize;
    /// Action size.
    fn act_dim(&self) -> usize;
    /// Starts an episode drawn from `seed`; returns what the start state measures.
    fn reset(&mut self, seed: u64) -> StepInfo;
    /// The current state, scaled for the network.
    fn observe(&self, out: &mut [f32]);
    /// Applies a normalised action in [-1, 1]^act_dim.
    fn step(&mut self, action: &[f64]) -> StepInfo;
}

/// The task a configuration names.
pub fn make(cfg: &Config) -> Result<Box<dyn Task + Send>, ConfigError> {
    Ok(match cfg.env.kind {
        EnvKind::Comau => Box::new(ComauEnv::new(&cfg.scene())?),
        EnvKind::Pendulum => Box::new(Pendulum::new(cfg.env.episode_steps)),
    })
}

/// The task a configuration's training episodes run: [`make`]'s, with the obstacle drawing from
/// `obstacle.train_behaviours` where that names any.
pub fn make_training(cfg: &Config) -> Result<Box<dyn Task + Send>, ConfigError> {
    Ok(match cfg.env.kind {
        EnvKind::Comau => Box::new(ComauEnv::new(&cfg.training_scene())?),
        EnvKind::Pendulum => make(cfg)?,
    })
}

/// State and action sizes of a task.
pub fn dims(kind: EnvKind) -> (usize, usize) {
    match kind {
        EnvKind::Comau => (colav_env::OBS_DIM, colav_env::ACT_DIM),
        EnvKind::Pendulum => (Pendulum::OBS_DIM, Pendulum::ACT_DIM),
    }
}

/// What the state of a task's observations means, and for a residual task what its actions
/// mean (a model's `state` metadata: a model then never runs on a task it was not trained on).
pub fn state_layout(cfg: &Config) -> String {
    match cfg.env.kind {
        EnvKind::Comau => {
            let state = colav_env::state_layout(cfg.env.state);
            match residual_base(cfg.env.residual) {
                None => state.to_string(),
                Some(c) => format!("{state}; actions: {}", corrections(cfg, c)),
            }
        }
        EnvKind::Pendulum => "pendulum-1: cos theta, sin theta, theta dot".to_string(),
    }
}

/// What a residual task's actions are, in a model's layout. Scale 1 and the default gains
/// keep the text the first residual models were saved with.
fn corrections(cfg: &Config, c: Controller) -> String {
    let mut text = format!("corrections to the {} controller's", c.name());
    let gains = cfg.controllers.changed();
    if !gains.is_empty() {
        text += &format!(" (gains {})", gains.join(", "));
    }
    if cfg.env.residual_scale != 1.0 {
        text += &format!(", scaled by {}", cfg.env.residual_scale);
    }
    text
}

/// The controller a residual task's actions correct (`env.residual`).
pub fn residual_base(residual: Residual) -> Option<Controller> {
    match residual {
        Residual::None => None,
        Residual::Apf => Some(Controller::PotentialField),
        Residual::Straight => Some(Controller::Straight),
    }
}

/// The joint command that `action` stands for in `env`'s task: the action itself, or, in a
/// residual task, the action (NaN entries as 0; all of it as 0 when no entry is beyond
/// `env.residual_gate`) times `env.residual_scale` added to the controller's and clipped to
/// [-1, 1]; then, with `safety.enabled`, the safety layer's. Everything that acts for an
/// agent steps through this.
pub fn command(env: &ComauEnv, action: &[f64]) -> [f64; ACT_DIM] {
    filtered(env, action).1.command
}

/// What the safety layer makes of `action` in `env`'s task: [`command`] and the stage that
/// changed it.
pub fn decide(env: &ComauEnv, action: &[f64]) -> colav_safety::Decision {
    filtered(env, action).1
}

/// The command before the safety layer, and what the layer made of it
/// ([`colav_safety::decide`]: the filter, the backup's gate and the shield).
fn filtered(env: &ComauEnv, action: &[f64]) -> ([f64; ACT_DIM], colav_safety::Decision) {
    let cmd = unfiltered(env, action);
    (cmd, colav_safety::decide(env, &cmd))
}

/// `safety.penalty` times the squared correction the safety layer made to `wanted` (as the
/// arm would have taken it: clipped, NaN as 0) in taking `taken`, for the reward's obstacle
/// term.
pub fn correction_cost(env: &ComauEnv, wanted: &[f64; ACT_DIM], taken: &[f64; ACT_DIM]) -> f64 {
    let penalty = env.scene().safety.penalty;
    if penalty == 0.0 || wanted == taken {
        return 0.0;
    }
    let applied = colav_env::as_applied(wanted);
    penalty * applied.iter().zip(taken).map(|(w, t)| (w - t).powi(2)).sum::<f64>()
}

/// [`command`] before the safety filter (`safety.enabled`) has its say.
fn unfiltered(env: &ComauEnv, action: &[f64]) -> [f64; ACT_DIM] {
    let a: [f64; ACT_DIM] = std::array::from_fn(|i| action[i]);
    let cfg = &env.scene().env;
    match residual_base(cfg.residual) {
        None => a,
        Some(c) => {
            let base = c.act(env);
            let r = a.map(|x| if x.is_nan() { 0.0 } else { x });
            let gated = r.iter().all(|x| x.abs() <= cfg.residual_gate);
            let r = if gated { [0.0; ACT_DIM] } else { r };
            std::array::from_fn(|i| (base[i] + cfg.residual_scale * r[i]).clamp(-1.0, 1.0))
        }
    }
}

impl Task for ComauEnv {
    fn obs_dim(&self) -> usize {
        colav_env::OBS_DIM
    }
    fn act_dim(&self) -> usize {
        colav_env::ACT_DIM
    }
    fn reset(&mut self, seed: u64) -> StepInfo {
        ComauEnv::reset(self, seed);
        *self.last()
    }
    fn observe(&self, out: &mut [f32]) {
        ComauEnv::observe(self, out);
    }
    fn step(&mut self, action: &[f64]) -> StepInfo {
        let (wanted, decision) = filtered(self, action);
        let cost = correction_cost(self, &wanted, &decision.command);
        let mut info = ComauEnv::step(self, &decision.command);
        info.intervention = decision.intervention;
        if cost > 0.0 {
            info.terms.obstacle -= cost;
            info.reward = info.terms.total();
        }
        info
    }
}

/// Gymnasium's Pendulum-v1, exactly: g = 10, m = 1, l = 1, dt = 0.05, max speed 8, max torque 2,
/// reward -(theta^2 + 0.1 thetadot^2 + 0.001 u^2) with theta normalised to [-pi, pi), start
/// theta ~ U[-pi, pi], thetadot ~ U[-1, 1], observation (cos theta, sin theta, thetadot).
/// The normalised action a in [-1, 1] is the torque u = 2a.
#[derive(Debug, Clone)]
pub struct Pendulum {
    theta: f64,
    theta_dot: f64,
    steps: u32,
    max_steps: u32,
}

impl Pendulum {
    /// Gravity, m/s^2.
    pub const G: f64 = 10.0;
    /// Mass, kg.
    pub const M: f64 = 1.0;
    /// Length, m.
    pub const L: f64 = 1.0;
    /// Time step, s.
    pub const DT: f64 = 0.05;
    /// Largest angular speed, rad/s.
    pub const MAX_SPEED: f64 = 8.0;
    /// Largest torque, N m.
    pub const MAX_TORQUE: f64 = 2.0;

    /// A pendulum whose episodes last `max_steps` steps (gymnasium: 200).
    pub fn new(max_steps: u32) -> Self {
        Self { theta: 0.0, theta_dot: 0.0, steps: 0, max_steps }
    }

    /// State size.
    pub const OBS_DIM: usize = 3;
    /// Action size.
    pub const ACT_DIM: usize = 1;

    /// A step's measurement: the pendulum has no target, obstacle or floor (NaN).
    fn unmeasured(reward: f64, truncated: bool) -> StepInfo {
        StepInfo {
            reward,
            d_target: f64::NAN,
            d_obstacle: f64::NAN,
            d_floor: f64::NAN,
            separation_margin: f64::INFINITY,
            truncated,
            ..StepInfo::default()
        }
    }

    /// The state (theta, thetadot).
    pub fn state(&self) -> (f64, f64) {
        (self.theta, self.theta_dot)
    }

    /// Sets the state (for tests against reference values).
    pub fn set_state(&mut self, theta: f64, theta_dot: f64) {
        self.theta = theta;
        self.theta_dot = theta_dot;
    }
}

/// Gymnasium's angle_normalize: ((x + pi) mod 2pi) - pi.
pub fn angle_normalize(x: f64) -> f64 {
    use std::f64::consts::PI;
    (x + PI).rem_euclid(2.0 * PI) - PI
}

impl Task for Pendulum {
    fn obs_dim(&self) -> usize {
        Self::OBS_DIM
    }
    fn act_dim(&self) -> usize {
        Self::ACT_DIM
    }
    fn reset(&mut self, seed: u64) -> StepInfo {
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
        self.theta = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
        self.theta_dot = rng.random_range(-1.0..1.0);
        self.steps = 0;
        Self::unmeasured(0.0, false)
    }
    fn observe(&self, out: &mut [f32]) {
        out[0] = self.theta.cos() as f32;
        out[1] = self.theta.sin() as f32;
        out[2] = self.theta_dot as f32;
    }
    fn step(&mut self, action: &[f64]) -> StepInfo {
        let u = (action[0] * Self::MAX_TORQUE).clamp(-Self::MAX_TORQUE, Self::MAX_TORQUE);
        let (th, thdot) = (self.theta, self.theta_dot);
        let cost = angle_normalize(th).powi(2) + 0.1 * thdot * thdot + 0.001 * u * u;
        let new_thdot = (thdot
            + (3.0 * Self::G / (2.0 * Self::L) * th.sin()
                + 3.0 / (Self::M * Self::L * Self::L) * u)
                * Self::DT)
            .clamp(-Self::MAX_SPEED, Self::MAX_SPEED);
        self.theta = th + new_thdot * Self::DT;
        self.theta_dot = new_thdot;
        self.steps += 1;
        Self::unmeasured(-cost, self.steps >= self.max_steps)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use colav_baselines::{ArmState, PotentialField};

    /// Without the safety filter: these tests are about what a residual action means, which
    /// the filter's own tests do not need to repeat.
    fn comau(setting: &str, residual: &str) -> Config {
        let mut cfg = Config::default();
        cfg.apply_override(&format!("env.setting={setting}")).unwrap();
        cfg.apply_override(&format!("env.residual={residual}")).unwrap();
        cfg.safety.enabled = false;
        cfg
    }

    #[test]
    fn a_residual_task_without_corrections_is_its_controller_and_corrections_move_it() {
        for (residual, controller) in
            [("apf", Controller::PotentialField), ("straight", Controller::Straight)]
        {
            let mut task = make(&comau("v", residual)).unwrap();
            let mut alone = ComauEnv::new(&comau("v", "none").scene()).unwrap();
            task.reset(7);
            alone.reset(7);
            for _ in 0..60 {
                let a = controller.act(&alone);
                assert_eq!(task.step(&[0.0; ACT_DIM]), alone.step(&a), "{residual}");
            }
            // NaN corrections are none; a correction adds to the controller's command.
            let a = controller.act(&alone);
            assert_eq!(task.step(&[f64::NAN; ACT_DIM]), alone.step(&a), "{residual}");
            let b = controller.act(&alone);
            let pushed = task.step(&[0.3, 0.0, 0.0, 0.0, 0.0, 0.0]);
            let mut c = b;
            c[0] = (c[0] + 0.3).clamp(-1.0, 1.0);
            assert_eq!(pushed, alone.step(&c), "{residual}");
            assert_ne!(c, b);
        }
    }

    #[test]
    fn a_scaled_residual_only_nudges_its_controller() {
        let mut cfg = comau("v", "apf");
        cfg.apply_override("env.residual_scale=0.25").unwrap();
        let mut task = make(&cfg).unwrap();
        let mut alone = ComauEnv::new(&comau("v", "none").scene()).unwrap();
        task.reset(3);
        alone.reset(3);
        for k in 0..40 {
            let a = Controller::PotentialField.act(&alone);
            let r = if k % 2 == 0 { 1.0 } else { -0.6 };
            let c: [f64; ACT_DIM] = std::array::from_fn(|i| (a[i] + 0.25 * r).clamp(-1.0, 1.0));
            assert_eq!(task.step(&[r; ACT_DIM]), alone.step(&c), "step {k}");
        }
        let scaled = state_layout(&cfg);
        assert!(scaled.ends_with("scaled by 0.25"), "{scaled}");
        assert_ne!(scaled, state_layout(&comau("v", "apf")));
    }

    #[test]
    fn a_gated_residual_drops_only_corrections_that_are_small_in_every_joint() {
        let mut cfg = comau("v", "apf");
        cfg.apply_override("env.residual_gate=0.1").unwrap();
        let mut task = make(&cfg).unwrap();
        let mut alone = ComauEnv::new(&comau("v", "none").scene()).unwrap();
        task.reset(5);
        alone.reset(5);
        let small = [0.05, -0.1, 0.0, 0.1, -0.02, 0.07];
        let big = [0.05, 0.2, 0.0, 0.0, 0.0, 0.0];
        for k in 0..40 {
            let a = Controller::PotentialField.act(&alone);
            let (r, c) = if k % 2 == 0 {
                (small, a)
            } else {
                (big, std::array::from_fn(|i| (a[i] + big[i]).clamp(-1.0, 1.0)))
            };
            assert_eq!(task.step(&r), alone.step(&c), "step {k}");
        }
        // The gate is how corrections act, not what they are: the layout is the ungated one.
        assert_eq!(state_layout(&cfg), state_layout(&comau("v", "apf")));
    }

    #[test]
    fn the_filter_charges_its_correction_to_the_obstacle_term_and_nothing_else() {
        let mut cfg = Config::default();
        cfg.obstacle.behaviour = colav_config::Behaviour::PursueNearest;
        let mut task = ComauEnv::new(&cfg.scene()).unwrap();
        let mut bare = task.clone();
        Task::reset(&mut task, 1);
        bare.reset(1);
        let mut corrected = 0;
        for k in 0..360 {
            let a = [if k % 40 < 20 { 0.8 } else { -0.8 }, 0.3, -0.3, 0.0, 0.5, 0.0];
            let (wanted, decision) = filtered(&task, &a);
            let taken = decision.command;
            let cost = correction_cost(&task, &wanted, &taken);
            let info = Task::step(&mut task, &a);
            let plain = bare.step(&taken);
            assert_eq!(info.terms.target, plain.terms.target);
            assert_eq!(info.terms.action, plain.terms.action);
            assert_eq!(info.terms.obstacle, plain.terms.obstacle - cost, "step {k}");
            assert_eq!(info.reward, info.terms.total());
            if wanted != taken {
                corrected += 1;
                let d: f64 = wanted.iter().zip(&taken).map(|(w, t)| (w - t).powi(2)).sum();
                assert!((cost - cfg.safety.penalty * d).abs() < 1e-9 * (1.0 + cost), "step {k}");
            } else {
                assert_eq!(cost, 0.0);
            }
        }
        assert!(corrected > 0, "the pursuit never made the filter act");
    }

    /// The adversary against an arm that `policy` drives, behind the filter and, with
    /// `backup_steps` above 0, the backup's gate: the episodes (of 48) that collide, and whether
    /// the gate ever overruled the filter.
    fn cornered(backup_steps: u32, policy: fn(u32) -> [f64; ACT_DIM]) -> (usize, bool) {
        let mut cfg = Config::default();
        cfg.obstacle.behaviour = colav_config::Behaviour::Adversary;
        cfg.safety.backup_steps = backup_steps;
        cfg.shield.enabled = false;
        let mut env = ComauEnv::new(&cfg.scene()).unwrap();
        let (mut collided, mut overruled) = (0, false);
        for seed in 0..48 {
            Task::reset(&mut env, 100 + seed);
            for k in 0..360 {
                let a = policy(k);
                let safe = colav_safety::filter::filter(&env, &env.scene().safety, &a);
                let taken = command(&env, &a);
                assert!(taken.iter().all(|c| (-1.0..=1.0).contains(c)), "{taken:?}");
                if taken != safe {
                    // Only near the obstacle, and then the backup's command, itself filtered.
                    assert!(env.clearance() <= cfg.safety.backup_distance);
                    assert_eq!(taken, colav_safety::gate::backup(&env));
                    overruled = true;
                }
                let info = Task::step(&mut env, &a);
                if info.collided {
                    collided += 1;
                    break;
                }
                if info.done() {
                    break;
                }
            }
        }
        (collided, overruled)
    }

    /// Into a corner of the joint limits and held there (joints 1 to 3; or 2 and 3, the tip
    /// down in front of the base): the filter, one step ahead, lets the arm in; the gate's
    /// rollout sees that the adversary catches it there.
    fn into_the_corner(_: u32) -> [f64; ACT_DIM] {
        [1.0, 1.0, -1.0, 0.0, 0.0, 0.0]
    }

    fn into_the_front_corner(_: u32) -> [f64; ACT_DIM] {
        [0.0, 1.0, 1.0, 0.0, 0.0, 0.0]
    }

    #[test]
    fn the_backup_gate_keeps_a_cornered_arm_clear_where_the_filter_alone_does_not() {
        for (name, policy) in
            [("corner", into_the_corner as fn(u32) -> _), ("front", into_the_front_corner)]
        {
            let (alone, overruled) = cornered(0, policy);
            assert!(!overruled, "{name}: no gate, the filter's command is taken");
            let (gated, overruled) = cornered(40, policy);
            assert!(overruled, "{name}: the gate never acted");
            eprintln!("{name}: {alone} of 48 collide behind the filter, {gated} behind the gate");
            assert!(alone >= 5, "{name}: the filter alone is not cornered here: {alone} of 48");
            assert!(
                2 * gated <= alone,
                "{name}: the gate: {gated} of 48 against the filter's {alone}"
            );
        }
    }

    #[test]
    fn behind_the_shield_no_behaviour_at_person_speed_touches_the_arm_while_it_moves() {
        let (mut moving_steps, mut contacts, mut braked) = (0, 0, 0);
        for b in colav_config::Behaviour::ALL {
            let mut cfg = Config::default();
            cfg.apply_override("obstacle.speed=2.0").unwrap();
            cfg.obstacle.behaviour = b;
            let mut env = ComauEnv::new(&cfg.scene()).unwrap();
            for seed in 0..4 {
                Task::reset(&mut env, 40 + seed);
                let mut stats = crate::EpisodeStats::start(env.last(), 0.05);
                for k in 0..160 {
                    let t = k as f64 * 0.05;
                    let a: [f64; ACT_DIM] = std::array::from_fn(|i| (t + i as f64).sin());
                    let info = Task::step(&mut env, &a);
                    stats.record(&info);
                    moving_steps += usize::from(!colav_env::at_rest(info.arm_speed));
                    braked += usize::from(info.intervention == colav_env::Intervention::Brake);
                }
                assert_eq!(stats.contacts_moving, 0, "{b}, episode {seed}");
                contacts += stats.contacts_at_rest;
            }
        }
        eprintln!("{moving_steps} steps moving, {braked} braked, {contacts} contacts at rest");
        assert!(moving_steps > 1000 && braked > 100, "the arm must move and the shield brake");
    }

    #[test]
    fn a_residual_task_corrects_the_controller_with_the_configured_gains() {
        let mut cfg = comau("v", "apf");
        cfg.apply_override("controllers.apf_eta=0.002").unwrap();
        cfg.apply_override("controllers.apf_influence=0.3").unwrap();
        let mut task = make(&cfg).unwrap();
        let mut tuned = comau("v", "none");
        tuned.controllers = cfg.controllers;
        let mut alone = ComauEnv::new(&tuned.scene()).unwrap();
        task.reset(5);
        alone.reset(5);
        let mut differ = 0;
        for _ in 0..120 {
            let a = Controller::PotentialField.act(&alone);
            let default_gains = PotentialField::default().act(&ArmState::observed(&alone));
            differ += usize::from(a != default_gains);
            assert_eq!(task.step(&[0.0; ACT_DIM]), alone.step(&a));
        }
        assert!(differ > 0, "the tuned gains never changed an action");
        let layout = state_layout(&cfg);
        assert!(layout.ends_with("(gains apf_eta 0.002, apf_influence 0.3)"), "{layout}");
    }

    #[test]
    fn a_residual_tasks_models_say_what_their_actions_mean() {
        let plain = state_layout(&comau("iv", "none"));
        assert_eq!(plain, colav_env::STATE_LAYOUT);
        let apf = state_layout(&comau("iv", "apf"));
        assert!(apf.starts_with(&plain) && apf.contains("corrections to the apf"), "{apf}");
        assert_ne!(apf, state_layout(&comau("iv", "straight")));
    }

    #[test]
    fn pendulum_matches_gymnasium_step_by_hand() {
        let mut p = Pendulum::new(200);
        p.set_state(1.0, 0.5);
        let s = p.step(&[0.25]);
        // u = 0.5; cost = 1 + 0.1 * 0.25 + 0.001 * 0.25 = 1.02525.
        assert!((s.reward + 1.02525).abs() < 1e-12);
        // thdot' = 0.5 + (15 sin 1 + 3 * 0.5) * 0.05; theta' = 1 + thdot' * 0.05.
        let thdot = 0.5 + (15.0 * 1f64.sin() + 1.5) * 0.05;
        let (th, td) = p.state();
        assert!((td - thdot).abs() < 1e-12 && (th - (1.0 + thdot * 0.05)).abs() < 1e-12);
        // Speed is clipped at 8; torque at 2; theta is normalised only in the cost.
        p.set_state(1.0, 7.9);
        let s = p.step(&[5.0]);
        assert_eq!(p.state().1, 8.0);
        assert!((s.reward + (1.0 + 0.1 * 7.9 * 7.9 + 0.001 * 4.0)).abs() < 1e-12);
        p.set_state(4.0, 0.0);
        let s = p.step(&[0.0]);
        assert!((s.reward + angle_normalize(4.0).powi(2)).abs() < 1e-12);
        assert!((angle_normalize(4.0) - (4.0 - 2.0 * std::f64::consts::PI)).abs() < 1e-12);
    }

    #[test]
    fn pendulum_truncates_at_its_limit() {
        let mut p = Pendulum::new(200);
        p.reset(3);
        let (th, td) = p.state();
        assert!(th.abs() <= std::f64::consts::PI && td.abs() <= 1.0);
        for k in 1..=200 {
            assert_eq!(p.step(&[0.0]).truncated, k == 200);
        }
    }
}
