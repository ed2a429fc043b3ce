//! DAgger (Ross, Gordon and Bagnell 2011) on setting v, with the escape planner as the teacher:
//! the student (NAF's mu network) acts, the planner labels every state the student visits with
//! its own action there ([`Teacher`]: it plans from any state on a copy of the environment),
//! and the student is trained on all the labels so far. Behaviour cloning on the teacher's own
//! episodes is iteration 0; later iterations fix the compounding error that cloning alone
//! leaves, because the labels come from the states the student gets itself into.
//!
//! The labels go into the replay buffer as demonstrations and the student learns them through
//! `naf.bc_weight` (with `reward.scale` near 0 the TD term is all but off and this is plain
//! imitation; with the paper's scale it is DAgger with NAF's TD loss beside it). Episodes come
//! from the run seed's demonstration stream, a new set per iteration, never the evaluation
//! episodes; at the end the last student is scored on the 100 evaluation episodes of v and of iv
//! (no model is picked by its evaluation: the scores after each iteration are a learning curve).
//!
//! In a residual task (`env.residual = "apf"`) the labels are the corrections to the potential
//! field that give the teacher's command, 0 wherever the teacher is the field, so the student
//! has the field's behaviour for free and learns only where the planner departs from it.
//!
//! Run: `cargo run --release -p colav-research --example dagger -- --out DIR [--iterations 8]
//! [--episodes 25] [--updates 20000] [--beta 0] [--every 5] [--poses 16] [--plan-weight 1]
//! [--escape] [--refuge ANGLE] [--set KEY=VALUE]...`; DIR gets
//! dagger.csv (one row per iteration), model.safetensors (for `colav eval --model`), eval-v.json
//! and eval-iv.json. `--beta B`: in iteration i > 0 each step follows the teacher with
//! probability B^i instead of the student (0: the student alone, as Ross et al. recommend).
//! `--poses N`: the teacher's plans may end in N inverse-kinematics poses on the target.
//! `--plan-weight K`: a label that comes from a plan is stored K times (the plans' labels are
//! a few in a hundred, among the potential field's). `--escape`: the teacher also escapes
//! where its base controller (the field, or the refuge) would be caught ([`Search::escape`];
//! its escapes count as plans).
//! `--refuge ANGLE`: between plans the teacher holds the home pose turned to base angle ANGLE
//! (radians) instead of following the potential field ([`Base::Hold`]; for a residual student
//! its labels are still corrections to the field).

use colav_agent::replay::Replay;
use colav_baselines::PotentialField;
use colav_config::{Config, Setting};
use colav_env::{ACT_DIM, ComauEnv, SimRng, derive_seed};
use colav_episode::{Actor, Flow, Transition};
use colav_naf::Policy;
use colav_research::planner::{Base, Search, Teacher};
use rand::{RngExt, SeedableRng};
use std::io::Write;
use std::path::PathBuf;

/// The least clearance the teacher's plans may come to, metres (as the escape planner's).
const MARGIN: f64 = 0.01;

struct Args {
    out: PathBuf,
    iterations: u32,
    episodes: u32,
    updates: u64,
    beta: f64,
    every: u32,
    poses: usize,
    plan_weight: u32,
    escape: bool,
    refuge: Option<f64>,
    cfg: Config,
}

fn parse_args() -> Args {
    let mut cfg = Config::default();
    // Its results were made without the safety filter (docs/design.md §3.1).
    cfg.safety.enabled = false;
    cfg.env.setting = Setting::V;
    let mut a = Args {
        out: PathBuf::new(),
        iterations: 8,
        episodes: 25,
        updates: 20_000,
        beta: 0.0,
        every: 5,
        poses: 16,
        plan_weight: 1,
        escape: false,
        refuge: None,
        cfg: Config::default(),
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().unwrap_or_else(|| panic!("{flag} needs a value"));
        match flag.as_str() {
            "--out" => a.out = value().into(),
            "--iterations" => a.iterations = value().parse().expect("--iterations N"),
            "--episodes" => a.episodes = value().parse().expect("--episodes N"),
            "--updates" => a.updates = value().parse().expect("--updates N"),
            "--beta" => a.beta = value().parse().expect("--beta B in [0, 1]"),
            "--every" => a.every = value().parse().expect("--every STEPS"),
            "--poses" => a.poses = value().parse().expect("--poses N"),
            "--plan-weight" => a.plan_weight = value().parse().expect("--plan-weight K"),
            "--escape" => a.escape = true,
            "--refuge" => a.refuge = Some(value().parse().expect("--refuge ANGLE in radians")),
            "--set" => {
                let kv = value();
                cfg.apply_override(&kv).unwrap_or_else(|e| panic!("--set {kv}: {e}"));
            }
            _ => panic!("unknown argument {flag} (see the header of research/examples/dagger.rs)"),
        }
    }
    assert!(!a.out.as_os_str().is_empty(), "--out DIR is required");
    assert!((0.0..=1.0).contains(&a.beta), "--beta must be in [0, 1]");
    a.cfg = colav_episode::validate(cfg).unwrap_or_else(|e| panic!("{e}")).into_inner();
    a
}

/// Acts with the student, or with the teacher at probability `beta` per step, and stores the
/// teacher's label of every state visited as a demonstration.
struct Dagger<'a> {
    teacher: &'a mut Teacher,
    student: colav_eval::Greedy,
    beta: f64,
    rng: SimRng,
    replay: &'a mut Replay,
    scale: f32,
    label: [f32; ACT_DIM],
    /// Copies of a label that came from a plan (more weight on the rare plan labels).
    plan_weight: u32,
    from_plan: bool,
    /// Labels that came from a plan.
    planned: u64,
}

impl Actor<ComauEnv> for Dagger<'_> {
    type Error = std::io::Error;

    fn select_action(
        &mut self,
        env: &ComauEnv,
        obs: &[f32],
        act: &mut [f64],
    ) -> std::io::Result<()> {
        let label = correction(env, self.teacher.label(env));
        self.label = label.map(|x| x as f32);
        self.from_plan = self.teacher.planning();
        self.planned += self.from_plan as u64;
        if self.rng.random::<f64>() < self.beta {
            act.copy_from_slice(&label);
            Ok(())
        } else {
            self.student.select_action(env, obs, act)
        }
    }

    fn observe(&mut self, t: &Transition<'_>) -> std::io::Result<Flow> {
        let reward = t.reward as f32 * self.scale;
        let copies = if self.from_plan { self.plan_weight } else { 1 };
        for _ in 0..copies {
            self.replay.push_marked((t.obs, &self.label, reward, t.next_obs, t.terminal), true);
        }
        Ok(Flow::Continue)
    }
}

/// The action that commands `teacher`'s joint command in `env`'s task: itself, or in a residual
/// task (`env.residual`) the correction to the controller's command that gives it, as far as
/// a correction in [-1, 1] can.
fn correction(env: &ComauEnv, teacher: [f64; ACT_DIM]) -> [f64; ACT_DIM] {
    let cfg = &env.scene().env;
    if colav_episode::task::residual_base(cfg.residual).is_none() {
        return teacher;
    }
    let base = colav_episode::task::command(env, &[0.0; ACT_DIM]);
    std::array::from_fn(|i| ((teacher[i] - base[i]) / cfg.residual_scale).clamp(-1.0, 1.0))
}

fn scored(cfg: &Config, setting: Setting, policy: &Policy) -> colav_eval::Report {
    let mut cfg = cfg.clone();
    cfg.env.setting = setting;
    let name = format!("dagger student, setting {setting}");
    let seed = cfg.run.eval_seed;
    colav_eval::evaluate_policy(&cfg, &mut policy.clone(), &name, 100, seed, None).unwrap()
}

fn main() {
    let Args {
        out,
        iterations,
        episodes,
        updates,
        beta,
        every,
        poses,
        plan_weight,
        escape,
        refuge,
        cfg,
    } = parse_args();
    std::fs::create_dir_all(&out).unwrap();
    let colav_agent::Learning { mut agent, mut sgd, .. } = colav_agent::Learning::fresh(&cfg);
    let capacity = (iterations * episodes * cfg.env.episode_steps * plan_weight) as usize;
    let layout = colav_agent::layout_for(&cfg);
    let mut replay = Replay::new(capacity, layout.obs_dim, layout.act_dim);
    let seed = derive_seed(cfg.run.seed, 7);
    let search = Search { every, margin: MARGIN, poses, seed, escape };
    let base = refuge.map_or(Base::Field(PotentialField::new(&cfg.controllers)), Base::refuge);
    let mut teacher = Teacher::new(base, search);
    let stream = derive_seed(cfg.run.seed, colav_agent::seeds::DEMOS);
    let mut rng = SimRng::seed_from_u64(derive_seed(cfg.run.seed, 8));
    let mut csv = std::fs::File::create(out.join("dagger.csv")).unwrap();
    writeln!(
        csv,
        "iteration,beta,rollout_collision,rollout_reach,labels,planned_share,transitions,\
         updates,loss,v_collision,v_reach,v_final_m,iv_collision,iv_reach,seconds"
    )
    .unwrap();
    let t0 = std::time::Instant::now();
    for i in 0..iterations {
        let b = if i == 0 { 1.0 } else { beta.powi(i as i32) };
        let mut actor = Dagger {
            teacher: &mut teacher,
            student: colav_eval::Greedy::new(agent.average_policy()),
            beta: b,
            rng: SimRng::seed_from_u64(rng.random()),
            replay: &mut replay,
            scale: cfg.reward.scale as f32,
            label: [0.0; ACT_DIM],
            plan_weight,
            from_plan: false,
            planned: 0,
        };
        let name = format!("dagger rollouts {i}");
        let seed = derive_seed(stream, i as u64);
        let run = colav_eval::evaluate(&cfg, &name, episodes, seed, &mut actor, None).unwrap();
        let planned = actor.planned;
        let labels: u32 = run.per_episode.iter().map(|e| e.stats.steps).sum();
        let mut loss = 0.0;
        for u in 0..updates {
            let s = sgd.step(&mut agent, &replay).expect("a finite update");
            if u >= updates.saturating_sub(1000) {
                loss += s.loss / 1000f64.min(updates as f64);
            }
        }
        let policy = agent.average_policy();
        let (v, iv) = (scored(&cfg, Setting::V, &policy), scored(&cfg, Setting::IV, &policy));
        let row = format!(
            "{i},{b},{:.2},{:.2},{labels},{:.4},{},{},{loss:.5},{:.2},{:.2},{:.3},{:.2},{:.2},{:.0}",
            run.collision_rate,
            run.reach_rate,
            planned as f64 / labels as f64,
            replay.len(),
            sgd.updates(),
            v.collision_rate,
            v.reach_rate,
            v.mean_final_distance,
            iv.collision_rate,
            iv.reach_rate,
            t0.elapsed().as_secs_f64()
        );
        writeln!(csv, "{row}").unwrap();
        csv.flush().unwrap();
        eprintln!("{row}");
        if i + 1 == iterations {
            std::fs::write(out.join("eval-v.json"), v.to_json()).unwrap();
            std::fs::write(out.join("eval-iv.json"), iv.to_json()).unwrap();
        }
    }
    let counters = [("updates", sgd.updates().to_string())];
    colav_agent::model_of(&agent, &cfg, &counters).save(&out.join("model.safetensors")).unwrap();
    eprintln!("model written to {}", out.join("model.safetensors").display());
}
