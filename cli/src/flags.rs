//! The command line: every subcommand's arguments, with their --help text (the handlers that
//! carry them out are in main.rs).

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Parser, Subcommand};
use colav_baselines::Controller;
use colav_config::{Behaviour, Config, EnvKind, Setting, Valid};

#[derive(Parser)]
#[command(
    name = "colav",
    version,
    about = "Collision-avoiding reaching for a COMAU SMART3-S2 arm: simulate, train, evaluate."
)]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) command: Command,
}

#[derive(Subcommand)]
pub(crate) enum Command {
    /// Print the resolved configuration as TOML (defaults, then --config, then --set).
    Config {
        #[command(flatten)]
        cfg: ConfigArgs,
        /// Write it to DIR/config.toml instead (atomically: an old one is never left
        /// truncated), as launch.sh does for every process of a run to read.
        #[arg(long, value_name = "DIR", conflicts_with = "get")]
        run: Option<PathBuf>,
        /// Print only the value of section.key (a string bare), for scripts.
        #[arg(long, value_name = "SECTION.KEY")]
        get: Option<String>,
    },
    /// Evaluate a classic controller on the fixed, seeded evaluation episodes.
    Baseline(BaselineArgs),
    /// Train NAF in one process, the paper's Algorithm 1 (one env, one update per step).
    TrainSync(TrainSyncArgs),
    /// Evaluate a trained model's greedy policy on the fixed, seeded evaluation episodes.
    Eval(EvalArgs),
    /// Take a trained policy out of colav: write DIR/policy.onnx, the greedy policy from the
    /// state vector to the joint velocity command (input `observation` [batch, 24]; outputs
    /// `action`, normalised, and `joint_velocity`, rad/s; opset 17), and DIR/contract.json,
    /// what every state entry and the command mean, the control step, the robot, the safety
    /// layer it was trained behind, its training configuration and the weights' SHA-256
    /// (docs/usage.md, "Deploying").
    Export(ExportArgs),
    /// A control node over Zenoh for a robot's loop: it answers each joint state (with the
    /// target and the obstacle's track) on colav/serve/NODE/state with the policy's command
    /// behind the safety layer on colav/serve/NODE/command, and brakes on a stale state, a lost
    /// track or a bad one (docs/usage.md, "Deploying"). Needs the `remote` feature.
    Serve(ServeArgs),
    /// The learner process of the actor-learner system (launch.sh starts it).
    Learner(LearnerArgs),
    /// An actor process of the actor-learner system (launch.sh starts them).
    Actor(ActorArgs),
    /// Finish a run as every training does at its end: its model on the evaluation episodes
    /// (printed, and written to RUN/eval.json) and its plots (RUN/training.png). launch.sh
    /// and train-sync run it; after --no-eval or an interrupted run, run it yourself.
    Finish {
        /// The run directory.
        run: PathBuf,
        /// Only the plots.
        #[arg(long)]
        no_eval: bool,
    },
    /// Draw PNG charts of runs: each run's training (return and TD loss per episode, raw and
    /// smoothed) and learning curve; with several runs, their curves on one chart, grouped by
    /// name without a trailing -s<seed>, with the mean and spread over seeds; with --trace, one
    /// episode's tip-target distance and clearance; with --scaling, the results of
    /// scripts/scaling.sh.
    Plot(PlotArgs),
    /// Draw one episode as an animated GIF: the arm from the side and from above, the target,
    /// the obstacle and the shortest line to it, with tip-target distance and clearance on each
    /// frame. The episode comes from a trace, or is run now with a model or a controller (its
    /// trace is written beside the GIF).
    Render(RenderArgs),
    /// Watch the arm in 3D in a browser and steer the obstacle against it: serves a local page
    /// (prints its URL) where the policy runs in real time while a person moves the obstacle
    /// with the keys or by dragging it; or replays a trace with a time slider (--trace); or
    /// follows a training in progress (--run). Ctrl-C stops it.
    View(ViewArgs),
    /// Remove the shared-memory and iceoryx2 files a run left behind (launch.sh calls it).
    Cleanup {
        /// Id of the run.
        #[arg(long)]
        run_id: String,
    },
    /// Measure the speed of a component.
    Bench {
        #[command(subcommand)]
        what: BenchCommand,
    },
}

/// Where the configuration comes from.
#[derive(Args, Clone)]
pub(crate) struct ConfigArgs {
    /// TOML file with any subset of the configuration; unknown keys are errors.
    #[arg(long, short = 'c', value_name = "FILE")]
    pub(crate) config: Option<PathBuf>,
    /// Override one field, e.g. --set naf.gamma=0.98 (repeatable; applied after --config).
    #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
    pub(crate) set: Vec<String>,
    /// Scenario setting: i (fixed target, deterministic obstacle), ii (fixed, random),
    /// iii (random target, deterministic), iv (random, random), v (random target, adversary).
    #[arg(long, short = 's')]
    pub(crate) setting: Option<Setting>,
    /// Remove the obstacle from the scene.
    #[arg(long)]
    pub(crate) no_obstacle: bool,
    /// The person scene: the obstacle moves as a person near the arm does (walks through,
    /// reaches in, stands beside, darts: obstacle.behaviour = person) at up to a person's
    /// speed (obstacle.speed = 2.0 m/s, ISO 13855), which the shield then assumes; --set
    /// overrides either.
    #[arg(long, conflicts_with = "no_obstacle")]
    pub(crate) person: bool,
}

impl ConfigArgs {
    pub(crate) fn resolve(&self) -> Result<Valid> {
        self.resolve_with(Config::default(), |_| {})
    }

    /// `base` (or the --config file instead), then --person, then --set, then the other flags,
    /// then `tweak` (the subcommand's own flags); validated for its task.
    pub(crate) fn resolve_with(
        &self,
        base: Config,
        tweak: impl FnOnce(&mut Config),
    ) -> Result<Valid> {
        let mut cfg = match &self.config {
            Some(path) => Config::from_file(path)?,
            None => base,
        };
        if self.person {
            cfg.obstacle.behaviour = colav_config::Behaviour::Person;
            cfg.obstacle.speed = colav_config::PERSON_SPEED;
        }
        for s in &self.set {
            cfg.apply_override(s)?;
        }
        if let Some(s) = self.setting {
            cfg.env.setting = s;
        }
        if self.no_obstacle {
            cfg.obstacle.enabled = false;
        }
        tweak(&mut cfg);
        Ok(colav_episode::validate(cfg)?)
    }
}

/// The episodes of an evaluation and how its report is shown.
#[derive(Args)]
pub(crate) struct EvalOpts {
    /// Number of evaluation episodes [default: run.eval_episodes, 100].
    #[arg(long)]
    pub(crate) episodes: Option<u32>,
    /// Seed of the episode set [default: run.eval_seed]; every evaluation uses the same one.
    #[arg(long)]
    pub(crate) seed: Option<u64>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub(crate) json: bool,
    /// Also list every episode in the JSON output.
    #[arg(long, requires = "json")]
    pub(crate) per_episode: bool,
    /// Write one CSV row per step to this file (comau only).
    #[arg(long, value_name = "FILE.csv")]
    pub(crate) trace: Option<PathBuf>,
    /// Run the obstacle-behaviour suite: the same episodes once per behaviour (pursuits of
    /// the nearest point, the tip and the elbow, an interception, a loiter on the target, a
    /// random walk, stop-and-go, a flank, setting v's adversary, and the setting's own motion);
    /// prints one row per behaviour and writes DIR/suite.json and DIR/suite.png.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["trace", "per_episode"])]
    pub(crate) suite: Option<PathBuf>,
    /// The suite's behaviours, comma-separated [default: all but mixture].
    #[arg(long, value_delimiter = ',', requires = "suite")]
    pub(crate) behaviours: Vec<Behaviour>,
}

impl EvalOpts {
    /// Episodes and seed, from the flags or the configuration.
    pub(crate) fn episodes_and_seed(&self, cfg: &Config) -> Result<(u32, u64)> {
        let episodes = self.episodes.unwrap_or(cfg.run.eval_episodes);
        anyhow::ensure!(episodes >= 1, "--episodes must be >= 1");
        Ok((episodes, self.seed.unwrap_or(cfg.run.eval_seed)))
    }

    /// The trace file, created.
    pub(crate) fn trace(&self) -> Result<Option<colav_eval::Trace>> {
        self.trace
            .as_ref()
            .map(|p| colav_eval::Trace::create(p).map_err(anyhow::Error::from))
            .transpose()
    }

    /// Prints a report as asked.
    pub(crate) fn print(&self, mut report: colav_eval::Report) {
        if !self.per_episode {
            report.per_episode.clear();
        }
        if self.json {
            println!("{}", report.to_json());
        } else {
            print!("{}", report.to_text());
        }
        if let Some(p) = &self.trace {
            tracing::info!(file = %p.display(), "trace written");
        }
    }
}

#[derive(Args)]
pub(crate) struct BaselineArgs {
    /// straight (resolved-rate reacher, blind to the obstacle) or apf (potential field).
    #[arg(long, default_value = "straight")]
    pub(crate) controller: Controller,
    /// Write the controller's transitions as a replay file for `--init-replay` (demonstrations).
    /// The episodes are then drawn from the run seed's own demonstration stream, not the
    /// evaluation episodes (--seed picks another stream); the report describes them.
    #[arg(long, value_name = "FILE")]
    pub(crate) export_replay: Option<PathBuf>,
    /// Pass the controller's commands through the safety layer ([safety]: the filter, then
    /// the backup's gate unless safety.backup_steps=0) too; without it the controller acts as
    /// published, whatever safety.enabled says.
    #[arg(long)]
    pub(crate) safety_filter: bool,
    #[command(flatten)]
    pub(crate) eval: EvalOpts,
    #[command(flatten)]
    pub(crate) cfg: ConfigArgs,
}

#[derive(Args)]
pub(crate) struct TrainSyncArgs {
    /// Task: comau (the arm) or pendulum (Pendulum-v1, to validate NAF); picks its defaults.
    #[arg(long, default_value = "comau")]
    pub(crate) env: EnvKind,
    /// Training episodes [default: run.episodes; 650 for comau, 250 for pendulum].
    #[arg(long)]
    pub(crate) episodes: Option<u32>,
    /// Seed of the run; the same seed gives the same bits.
    #[arg(long)]
    pub(crate) seed: Option<u64>,
    /// Run directory [default: runs/<UTC time>-sync-<env>].
    #[arg(long, value_name = "DIR")]
    pub(crate) run: Option<PathBuf>,
    /// Skip the evaluation of the final policy.
    #[arg(long)]
    pub(crate) no_eval: bool,
    /// Stop once the averaged policy solves the task (no collision, reach >= run.solved_reach,
    /// 0.98) on run.stop_episodes (1,000) episodes of its own, and collides in at most
    /// run.stop_collision (0.03) of them under each of run.stop_behaviours (the adversary, the
    /// pursuit of the elbow), checked at every learning-curve point; the evaluation episodes
    /// then judge it (run.until_solved).
    #[arg(long)]
    pub(crate) until_solved: bool,
    /// No progress display.
    #[arg(long, short = 'q')]
    pub(crate) quiet: bool,
    /// Go on with the run in DIR from its last checkpoint (its own configuration; --episodes
    /// may lengthen it). The result is bit-identical to the run never interrupted.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["run", "seed", "init_model", "init_replay"])]
    pub(crate) resume: Option<PathBuf>,
    #[command(flatten)]
    pub(crate) init: InitArgs,
    #[command(flatten)]
    pub(crate) cfg: ConfigArgs,
}

/// What a new training starts from: another run's knowledge (docs/design.md §6, the paper's IV.A).
#[derive(Args, Clone)]
pub(crate) struct InitArgs {
    /// Model transfer: the online, target and averaged weights of this model.safetensors
    /// initialise the network (same hidden sizes and task).
    #[arg(long, value_name = "FILE")]
    pub(crate) init_model: Option<PathBuf>,
    /// With --init-model: also take its Adam moments and step (else the optimiser starts fresh).
    #[arg(long, requires = "init_model")]
    pub(crate) keep_optimizer: bool,
    /// Experience transfer: these replay files (replay.safetensors of a run, or a controller's
    /// demonstrations from `colav baseline --export-replay`) fill the buffer before the first
    /// update; the warm-up counts them. Their reward constants must be this run's.
    #[arg(long, value_name = "FILE", num_args = 1..)]
    pub(crate) init_replay: Vec<PathBuf>,
}

impl InitArgs {
    pub(crate) fn init(&self) -> colav_train::transfer::Init {
        colav_train::transfer::Init {
            model: self.init_model.clone(),
            keep_optimizer: self.keep_optimizer,
            replay: self.init_replay.clone(),
        }
    }
}

#[derive(Args)]
pub(crate) struct EvalArgs {
    /// A model.safetensors written by training.
    #[arg(long, value_name = "FILE")]
    pub(crate) model: PathBuf,
    /// Which of the model's weights act: the running average of training's last updates
    /// (naf.average_rate), the last online weights, or the target network's.
    #[arg(long, value_enum, default_value = "average")]
    pub(crate) weights: Weights,
    #[command(flatten)]
    pub(crate) eval: EvalOpts,
    /// The model's own configuration is the base; these change it.
    #[command(flatten)]
    pub(crate) cfg: ConfigArgs,
}

#[derive(Args)]
pub(crate) struct ExportArgs {
    /// A model.safetensors written by training.
    #[arg(long, value_name = "FILE")]
    pub(crate) model: PathBuf,
    /// The directory to write policy.onnx and contract.json into (created if missing; files
    /// of those names in it are replaced).
    #[arg(long, value_name = "DIR")]
    pub(crate) out: PathBuf,
    /// Which of the model's weights to export: as `colav eval`, the running average by
    /// default.
    #[arg(long, value_enum, default_value = "average")]
    pub(crate) weights: Weights,
}

/// The arguments of `bench shield` and `bench safety`: the states they time.
#[derive(Args)]
pub(crate) struct LatencyArgs {
    /// The obstacle's speed bound, m/s (the shield's too).
    #[arg(long, default_value_t = 2.0)]
    pub(crate) speed: f64,
    /// Episodes whose states are timed.
    #[arg(long, default_value_t = 20)]
    pub(crate) episodes: u32,
    /// Repeats; the median of each percentile is reported.
    #[arg(long, default_value_t = 9)]
    pub(crate) repeats: u32,
    /// Print JSON.
    #[arg(long)]
    pub(crate) json: bool,
    #[command(flatten)]
    pub(crate) cfg: ConfigArgs,
}

#[derive(Args)]
pub(crate) struct ServeArgs {
    /// The policy: a model.safetensors written by training, or a policy.onnx written by
    /// `colav export` (with its contract.json beside it, whose configuration is the base).
    #[arg(long, value_name = "FILE")]
    pub(crate) model: PathBuf,
    /// Which of a model file's weights act.
    #[arg(long, value_enum, default_value = "average")]
    pub(crate) weights: Weights,
    /// The Zenoh endpoint to listen on.
    #[arg(long, value_name = "ENDPOINT", default_value = "tcp/127.0.0.1:7450")]
    pub(crate) listen: String,
    /// The node's name, in its key expressions (colav/serve/NODE/...).
    #[arg(long, default_value = "arm")]
    pub(crate) name: String,
    /// Listen beyond loopback although the node has no authentication or encryption yet:
    /// anyone who reaches the endpoint can send states and read commands.
    #[arg(long)]
    pub(crate) insecure: bool,
    /// The model's own configuration is the base (its safety layer's settings, its dt); these
    /// change it, e.g. --set obstacle.speed=2.0 near people.
    #[command(flatten)]
    pub(crate) cfg: ConfigArgs,
}

/// The parameter sets of a model file.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub(crate) enum Weights {
    Average,
    Online,
    Target,
}

impl Weights {
    pub(crate) fn of(self, model: &colav_naf::model::Model) -> colav_naf::Policy {
        colav_naf::Policy::new(model.layout.clone(), self.params(model).to_vec())
    }

    /// The model's parameters of this set.
    pub(crate) fn params(self, model: &colav_naf::model::Model) -> &[f32] {
        match self {
            Weights::Average => &model.average,
            Weights::Online => &model.online,
            Weights::Target => &model.target,
        }
    }

    /// The set's name, as `--weights` spells it.
    pub(crate) fn name(self) -> &'static str {
        match self {
            Weights::Average => "average",
            Weights::Online => "online",
            Weights::Target => "target",
        }
    }
}

#[derive(Args)]
pub(crate) struct LearnerArgs {
    /// Id of the run: its iceoryx2 domain; actors join with the same id.
    #[arg(long)]
    pub(crate) run_id: String,
    /// Run directory for config.toml, metrics.csv, model.safetensors, learner.json.
    #[arg(long, value_name = "DIR")]
    pub(crate) run: PathBuf,
    /// Number of actors the services are sized for [default: actors.count].
    #[arg(long)]
    pub(crate) actors: Option<u32>,
    /// Stop after this many episodes from all actors together [default: run.episodes].
    #[arg(long)]
    pub(crate) episodes: Option<u32>,
    /// Stop after this many seconds even if episodes remain.
    #[arg(long)]
    pub(crate) max_seconds: Option<f64>,
    /// Seed of the run.
    #[arg(long)]
    pub(crate) seed: Option<u64>,
    /// No progress display.
    #[arg(long, short = 'q')]
    pub(crate) quiet: bool,
    /// Go on from the run directory's checkpoint.safetensors (launch.sh --resume).
    #[arg(long, conflicts_with_all = ["init_model", "init_replay"])]
    pub(crate) resume: bool,
    /// End (as on SIGTERM: model and checkpoint saved) when the process PID, this one's
    /// parent, ends; launch.sh passes its own, so that a launch.sh killed outright leaves
    /// nothing running.
    #[arg(long, value_name = "PID")]
    pub(crate) die_with_parent: Option<u32>,
    /// Only check what the run would start from (run id, configuration, run directory,
    /// checkpoint or transfer files), write nothing and exit: launch.sh runs this before it
    /// creates or touches anything.
    #[arg(long)]
    pub(crate) check: bool,
    /// Also take actors from other hosts over Zenoh on this endpoint, e.g. tcp/0.0.0.0:7447
    /// [config: transport.listen]. --actors counts them with the local ones; actor ids must
    /// differ across hosts.
    #[arg(long, value_name = "tcp/ADDR:PORT")]
    pub(crate) listen: Option<String>,
    #[command(flatten)]
    pub(crate) init: InitArgs,
    #[command(flatten)]
    pub(crate) cfg: ConfigArgs,
}

#[derive(Args)]
pub(crate) struct ActorArgs {
    /// Id of the run to join (the learner's --run-id).
    #[arg(long)]
    pub(crate) run_id: String,
    /// End (as on SIGTERM) when the process PID, this one's parent, ends (launch.sh passes
    /// its own).
    #[arg(long, value_name = "PID")]
    pub(crate) die_with_parent: Option<u32>,
    /// With --connect: this actor's credentials file (one line colav-actor-ID:password, ID
    /// this actor's --actor-id), RUN/remote/actor-ID/credentials copied from the learner's run
    /// directory (launch.sh --listen writes it there and prints where).
    #[arg(long, value_name = "FILE", requires = "connect")]
    pub(crate) credentials: Option<PathBuf>,
    /// This actor's index (its seeds and noise scale follow from it).
    #[arg(long)]
    pub(crate) actor_id: u32,
    /// Restart count of this actor id (the launcher increments it), so seeds differ.
    #[arg(long, default_value_t = 0)]
    pub(crate) generation: u64,
    /// Stop after this many episodes [default: until the learner stops].
    #[arg(long)]
    pub(crate) max_episodes: Option<u64>,
    /// Join a learner on another host over Zenoh, e.g. tcp/10.0.0.5:7447 (its --listen)
    /// [config: transport.connect]; without it the actor joins the local learner over shared
    /// memory.
    #[arg(long, value_name = "tcp/HOST:PORT")]
    pub(crate) connect: Option<String>,
    /// A resumed run's checkpoint.safetensors: this actor id's episodes and generations go on
    /// from what it records.
    #[arg(long, value_name = "FILE")]
    pub(crate) resume_from: Option<PathBuf>,
    /// Seed of the run.
    #[arg(long)]
    pub(crate) seed: Option<u64>,
    #[command(flatten)]
    pub(crate) cfg: ConfigArgs,
}

#[derive(Args)]
pub(crate) struct PlotArgs {
    /// Run directories (each with metrics.csv; eval_curve.csv for the learning curve).
    #[arg(value_name = "RUN", required_unless_present_any = ["trace", "scaling", "suite"])]
    pub(crate) runs: Vec<PathBuf>,
    /// Where the PNGs go [default: each run's own directory; for the comparison of several
    /// runs, their common parent].
    #[arg(long, value_name = "DIR")]
    pub(crate) out: Option<PathBuf>,
    /// A trace (--trace of eval or baseline) to draw one episode of, as trace.png.
    #[arg(long, value_name = "FILE.csv")]
    pub(crate) trace: Option<PathBuf>,
    /// The CSV of scripts/scaling.sh, drawn as <its name>.png: steps/s, updates/s and hours to
    /// 234,000 transitions against the number of actors.
    #[arg(long, value_name = "FILE.csv")]
    pub(crate) scaling: Option<PathBuf>,
    /// suite.json files of `eval --suite` or `baseline --suite`, drawn on one chart as
    /// suite.png in --out (or beside the first), each labelled with its directory's name.
    #[arg(long, value_name = "FILE.json", num_args = 1..)]
    pub(crate) suite: Vec<PathBuf>,
    /// The trace's episode [default: its first].
    #[arg(long, requires = "trace")]
    pub(crate) episode: Option<u64>,
    /// Reach radius marked on the trace's distance, metres [default: target.reach_radius].
    #[arg(long, requires = "trace")]
    pub(crate) reach_radius: Option<f64>,
}

#[derive(Args)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["trace", "model", "controller"])))]
pub(crate) struct RenderArgs {
    /// A trace (--trace of eval or baseline) to draw an episode of.
    #[arg(long, value_name = "FILE.csv")]
    pub(crate) trace: Option<PathBuf>,
    /// Run the episode with this model's greedy policy (its own configuration is the base).
    #[arg(long, value_name = "FILE", conflicts_with = "trace")]
    pub(crate) model: Option<PathBuf>,
    /// Which of the model's weights act.
    #[arg(long, value_enum, default_value = "average", requires = "model")]
    pub(crate) weights: Weights,
    /// Run the episode with a classic controller: straight or apf.
    #[arg(long, conflicts_with_all = ["trace", "model"])]
    pub(crate) controller: Option<Controller>,
    /// The episode: with --trace, its number in the file [default: the first]; otherwise
    /// episode K of the evaluation set [default: 0].
    #[arg(long, value_name = "K")]
    pub(crate) episode: Option<u64>,
    /// Seed of the evaluation set the episode is drawn from [default: run.eval_seed].
    #[arg(long, conflicts_with = "trace")]
    pub(crate) seed: Option<u64>,
    /// The GIF to write.
    #[arg(long, value_name = "FILE.gif")]
    pub(crate) out: PathBuf,
    /// Draw every Nth step (the GIF plays in real time whatever N is).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..))]
    pub(crate) every: u32,
    /// The scene's configuration (the obstacle's radius, the step length; with --model or
    /// --controller, the episode's task).
    #[command(flatten)]
    pub(crate) cfg: ConfigArgs,
}

#[derive(Args)]
#[command(group(clap::ArgGroup::new("pilot").args(["model", "controller", "run", "trace"])))]
pub(crate) struct ViewArgs {
    /// Fly this model's greedy policy (its own configuration is the base); the page can switch
    /// to the classic controllers.
    #[arg(long, value_name = "FILE")]
    pub(crate) model: Option<PathBuf>,
    /// Which of the model's weights act.
    #[arg(long, value_enum, default_value = "average", requires = "model")]
    pub(crate) weights: Weights,
    /// Start with a classic controller: apf (the default without --model) or straight.
    #[arg(long)]
    pub(crate) controller: Option<Controller>,
    /// Follow a training in progress: act with the newest weights its learner writes
    /// (RUN/model.safetensors, read only; the run's config.toml is the base).
    #[arg(long, value_name = "RUN")]
    pub(crate) run: Option<PathBuf>,
    /// Replay a trace (of eval, baseline, render or view --record) with a time slider.
    #[arg(long, value_name = "FILE.csv")]
    pub(crate) trace: Option<PathBuf>,
    /// Write every live step as a trace (the columns of --trace).
    #[arg(long, value_name = "FILE.csv", conflicts_with = "trace")]
    pub(crate) record: Option<PathBuf>,
    /// Who moves the obstacle at the start: setting (its own motion), manual, or a behaviour of
    /// the suite (adversary, pursue-nearest, pursue-tip, pursue-elbow, intercept, loiter,
    /// random-walk, stop-and-go, flank, walk-through, reach-in, stand-beside, dart, person,
    /// mixture). Manual steering is cut to obstacle.speed (2 m/s with --person).
    #[arg(long, default_value = "setting")]
    pub(crate) mode: colav_viewer::protocol::Mode,
    /// Start at episode K of the evaluation set (run.eval_seed).
    #[arg(long, value_name = "K", default_value_t = 0, conflicts_with = "trace")]
    pub(crate) episode: u64,
    /// Clock speed: 1 is real time (the control rate, 1/env.dt), up to 20.
    #[arg(long, default_value_t = 1.0)]
    pub(crate) speed: f64,
    /// Address to serve on; anything but loopback lets other machines steer.
    #[arg(long, default_value = "127.0.0.1")]
    pub(crate) host: std::net::IpAddr,
    /// Port; 0 picks a free one.
    #[arg(long, default_value_t = 8765)]
    pub(crate) port: u16,
    /// The scene's configuration.
    #[command(flatten)]
    pub(crate) cfg: ConfigArgs,
}

#[derive(Subcommand)]
pub(crate) enum BenchCommand {
    /// Environment steps per second on one core, fixed action, resets not timed.
    Env {
        /// Episodes per repeat.
        #[arg(long, default_value_t = 100)]
        episodes: u32,
        /// Repeats; the median is reported.
        #[arg(long, default_value_t = 9)]
        repeats: u32,
        /// Print JSON.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        cfg: ConfigArgs,
    },
    /// One reachability-shield call on one core: p50, p99 and the slowest, over the states of
    /// episodes in which the obstacle pursues a moving arm at person speed.
    Shield(LatencyArgs),
    /// One call of the safety layer as a component (colav_safety::SafetyLayer: filter,
    /// backup's gate and shield on a measured state, as a controller outside colav calls it)
    /// on one core: p50, p99 and the slowest, on the states `bench shield` times.
    Safety(LatencyArgs),
    /// The round trip of `colav serve` over Zenoh on loopback: a robot (colav's simulator,
    /// stepping by the commands) publishes each state and waits for its command; p50, p99 and
    /// the slowest. Needs the `remote` feature.
    Serve {
        /// The policy to serve: a model.safetensors.
        #[arg(long, value_name = "FILE")]
        model: PathBuf,
        /// Episodes per repeat.
        #[arg(long, default_value_t = 5)]
        episodes: u32,
        /// Repeats; the median of each percentile is reported.
        #[arg(long, default_value_t = 3)]
        repeats: u32,
        /// Print JSON.
        #[arg(long)]
        json: bool,
        /// The model's configuration is the base; these change it.
        #[command(flatten)]
        cfg: ConfigArgs,
    },
    /// Transitions/s through iceoryx2 (two processes) vs a crossbeam channel, and the round
    /// trip of a weight broadcast of the default network.
    Transport {
        /// Batches (of 64 transitions) per repeat.
        #[arg(long, default_value_t = 20_000)]
        batches: u64,
        /// Repeats; the median is reported.
        #[arg(long, default_value_t = 5)]
        repeats: u32,
        /// Weight broadcasts timed.
        #[arg(long, default_value_t = 200)]
        echoes: u32,
        /// Also through Zenoh: a remote actor's link to the learner's on this endpoint, e.g.
        /// tcp/127.0.0.1:7450 (scripts/bench-transport-netns.sh runs it across namespaces).
        #[arg(long, value_name = "tcp/ADDR:PORT")]
        zenoh: Option<String>,
        /// Run the Zenoh peer in this network namespace (`ip netns exec`), with its own /dev/shm.
        #[arg(long, requires = "zenoh", value_name = "NS")]
        peer_netns: Option<String>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// The actor side of `bench transport` (started by it).
    #[command(hide = true)]
    TransportPeer {
        #[arg(long)]
        run_id: String,
        #[arg(long)]
        batches: u64,
        #[arg(long)]
        repeats: u32,
        #[arg(long)]
        echoes: u32,
        #[arg(long)]
        zenoh: Option<String>,
    },
    /// Checkpoint cost with a full replay buffer: the learner's stall (the copy a thread then
    /// writes), the atomic write, and a resumed run's restore.
    Checkpoint {
        /// Transitions held (1,000,000 is about 224 MB).
        #[arg(long, default_value_t = 1_000_000)]
        transitions: usize,
        /// Repeats; the median is reported.
        #[arg(long, default_value_t = 3)]
        repeats: u32,
        /// Directory the file is written to (its disk is what is measured).
        #[arg(long, default_value = "runs")]
        dir: PathBuf,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// NAF updates per second (batch 64 and 256) and single-state policy latency, one core.
    Learner {
        /// Updates per repeat.
        #[arg(long, default_value_t = 500)]
        updates: u32,
        /// Repeats; the median is reported.
        #[arg(long, default_value_t = 7)]
        repeats: u32,
        /// Batch sizes to measure.
        #[arg(long, value_delimiter = ',', default_value = "64,256")]
        batch: Vec<usize>,
        /// Thread counts of the update to measure at each batch size (naf.threads; 0: every
        /// core).
        #[arg(long, value_delimiter = ',', default_value = "1")]
        threads: Vec<usize>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        cfg: ConfigArgs,
    },
}
