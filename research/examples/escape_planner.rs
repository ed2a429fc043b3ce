//! Setting v: is there any way onto the target that keeps clear of the adversary? A planner
//! with the simulator as its model (the adversary is deterministic given the arm's motion)
//! follows the potential field and, every few steps, tries plans from the present state on a
//! copy of the environment: joint-space moves to an inverse-kinematics pose on the target,
//! direct or through the home pose turned to some base angle, then held to the episode's end.
//! It commits to the plan that ends on the target, never comes within 1 cm of the obstacle
//! (`MARGIN` in metres in the environment) and keeps the most clearance. It sees the future, which no policy of the state does: what it reaches bounds
//! what a policy could, and its plans show what a policy would have to learn.
//! Run: `cargo run --release -p colav-research --example escape_planner [EVERY [EPISODES
//! [TRACE.csv]]] [--set KEY=VALUE]... [--demos FILE] [--escape] [--refuge ANGLE]` (plans tried every EVERY steps, default 5;
//! 100 episodes; a trace for `colav render --trace` and `colav view --trace`; `--demos` runs the
//! run seed's demonstration episodes instead of the evaluation ones and writes them as a replay
//! file for `colav train-sync --init-replay`; `--escape`: where its base controller (the field,
//! or the refuge) would be caught and no plan onto the target is found, it escapes,
//! `planner::Search::escape`;
//! `--refuge ANGLE`: between plans it holds the home pose turned to base angle ANGLE, radians,
//! instead of following the potential field).

use colav_baselines::PotentialField;
use colav_config::{Config, Setting};
use colav_env::ComauEnv;
use colav_research::planner::{Base, Planner, Search};

/// The least clearance a plan may come to, metres (`MARGIN` in the environment, default 1 cm).
fn margin() -> f64 {
    std::env::var("MARGIN").map_or(0.01, |m| m.parse().expect("MARGIN in metres"))
}

/// The command line: positional EVERY, EPISODES and TRACE.csv, then `--set KEY=VALUE` (the
/// configuration, as `colav --set`) and `--demos FILE`.
struct Args {
    every: u32,
    episodes: u32,
    trace: Option<String>,
    demos: Option<std::path::PathBuf>,
    escape: bool,
    refuge: Option<f64>,
    cfg: Config,
}

fn parse_args() -> Args {
    let mut cfg = Config::default();
    // Its results were made without the safety filter (docs/design.md §3.1).
    cfg.safety.enabled = false;
    cfg.env.setting = Setting::V;
    let (mut positional, mut demos, mut escape, mut refuge) = (Vec::new(), None, false, None);
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        match a.as_str() {
            "--set" => {
                let kv = it.next().expect("--set KEY=VALUE");
                cfg.apply_override(&kv).unwrap_or_else(|e| panic!("--set {kv}: {e}"));
            }
            "--demos" => demos = Some(it.next().expect("--demos FILE").into()),
            "--escape" => escape = true,
            "--refuge" => {
                refuge = Some(it.next().expect("--refuge ANGLE").parse().expect("radians"))
            }
            _ => positional.push(a),
        }
    }
    let cfg = colav_episode::validate(cfg).unwrap_or_else(|e| panic!("{e}")).into_inner();
    let number = |i: usize, default: u32| {
        positional.get(i).map_or(default, |s: &String| s.parse().expect("a number"))
    };
    Args {
        every: number(0, 5),
        episodes: number(1, 100),
        trace: positional.get(2).cloned(),
        demos,
        escape,
        refuge,
        cfg,
    }
}

fn main() {
    let Args { every, episodes, trace, demos, escape, refuge, cfg } = parse_args();
    let mut trace = trace.map(|p| colav_eval::Trace::create(p.as_ref()).unwrap());
    let search = Search { every, margin: margin(), poses: 16, seed: 7, escape };
    let base = refuge.map_or(Base::Field(PotentialField::new(&cfg.controllers)), Base::refuge);
    let mut planner = Planner::new(base, search);
    let mut commits = Vec::new();
    let mut act = |e: &ComauEnv| {
        let a = planner.act(e);
        if e.steps() + 1 == e.scene().env.episode_steps {
            commits.push((planner.committed(), planner.escaped()));
        }
        a
    };
    let name = "escape-planner";
    let r = match &demos {
        None => {
            let mut actor = colav_eval::StateFeedback(&mut act);
            let seed = cfg.run.eval_seed;
            colav_eval::evaluate(&cfg, name, episodes, seed, &mut actor, trace.as_mut()).unwrap()
        }
        Some(path) => {
            record(&cfg, episodes, colav_eval::StateFeedback(&mut act), path, trace.as_mut())
        }
    };
    println!("collision_rate,reach_rate,time_on_target,mean_final_distance");
    println!("{}", r.headline_csv());
    for (k, (c, x)) in commits.iter().enumerate() {
        let e = &r.per_episode[k].stats;
        for c in x.iter().chain(c) {
            println!(
                "episode {k}: {} from step {}, least clearance from then {:.3e} m, final distance {:.3} m, collided {}",
                c.kind,
                c.step,
                c.least,
                e.final_distance,
                e.collided()
            );
        }
    }
    let plans = || commits.iter().flat_map(|(c, x)| c.iter().chain(x));
    let least = plans().map(|c| c.least).fold(f64::INFINITY, f64::min);
    println!("least clearance after a plan or an escape began: {least:.3e} m");
    let escapes = commits.iter().filter(|(_, x)| x.is_some()).count();
    let onto = commits.iter().filter(|(c, _)| c.is_some()).count();
    println!("plans committed in {onto} of {episodes} episodes, escapes in {escapes}");
}

/// Runs the planner on the run seed's demonstration episodes (never the evaluation ones, as
/// `colav baseline --export-replay`) and writes its transitions to `path` for `--init-replay`.
fn record<A>(
    cfg: &Config,
    episodes: u32,
    actor: A,
    path: &std::path::Path,
    trace: Option<&mut colav_eval::Trace>,
) -> colav_eval::Report
where
    A: colav_episode::Actor<ComauEnv, Error = std::io::Error>,
{
    let seed = colav_env::derive_seed(cfg.run.seed, colav_agent::seeds::DEMOS);
    let name = "escape-planner (demonstrations)";
    let source = "the escape_planner example of colav-baselines".to_string();
    let (report, transitions) = colav_train::transfer::record_demonstrations(
        cfg, name, episodes, seed, actor, trace, path, source,
    )
    .unwrap();
    eprintln!(
        "{transitions} transitions of {episodes} episodes (seed {seed}) written to {}",
        path.display()
    );
    report
}
