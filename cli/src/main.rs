//! `colav`: trains and evaluates collision-avoiding reaching on a COMAU SMART3-S2.
//! This binary only parses arguments and dispatches to the library crates.
// The argument structs' doc comments are the `--help` text, written for a terminal
// (`<seed>`, `[safety]`), not rustdoc markup.
#![allow(rustdoc::invalid_html_tags, rustdoc::broken_intra_doc_links)]

mod suite;

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use colav_baselines::Controller;
use colav_config::{Behaviour, Config, EnvKind, Setting, Valid};

#[derive(Parser)]
#[command(
    name = "colav",
    version,
    about = "Collision-avoiding reaching for a COMAU SMART3-S2 arm: simulate, train, evaluate."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print the resolved configuration as TOML (defaults, then --config, then --set).
    Config(ConfigArgs),
    /// Evaluate a classic controller on the fixed, seeded evaluation episodes.
    Baseline(BaselineArgs),
    /// Train NAF in one process, the paper's Algorithm 1 (one env, one update per step).
    TrainSync(TrainSyncArgs),
    /// Evaluate a trained model's greedy policy on the fixed, seeded evaluation episodes.
    Eval(EvalArgs),
    /// The learner process of the actor-learner system (launch.sh starts it).
    Learner(LearnerArgs),
    /// An actor process of the actor-learner system (launch.sh starts them).
    Actor(ActorArgs),
    /// Draw PNG charts of runs: each run's training (return and TD loss per episode, raw and
    /// smoothed) and learning curve; with several runs, their curves on one chart, grouped by
    /// name without a trailing -s<seed>, with the mean and spread over seeds; with --trace, one
    /// episode's tip-target distance and clearance; with --scaling or --peers, the results of
    /// scripts/scaling.sh or scripts/peers.sh.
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
struct ConfigArgs {
    /// TOML file with any subset of the configuration; unknown keys are errors.
    #[arg(long, short = 'c', value_name = "FILE")]
    config: Option<PathBuf>,
    /// Override one field, e.g. --set naf.gamma=0.98 (repeatable; applied after --config).
    #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
    set: Vec<String>,
    /// Scenario setting: i (fixed target, deterministic obstacle), ii (fixed, random),
    /// iii (random target, deterministic), iv (random, random), v (random target, adversary).
    #[arg(long, short = 's')]
    setting: Option<Setting>,
    /// Remove the obstacle from the scene.
    #[arg(long)]
    no_obstacle: bool,
}

impl ConfigArgs {
    fn resolve(&self) -> Result<Valid> {
        self.resolve_with(Config::default(), |_| {})
    }

    /// `base` (or the --config file instead), then --set, then the flags, then `tweak` (the
    /// subcommand's own flags); validated for its task.
    fn resolve_with(&self, base: Config, tweak: impl FnOnce(&mut Config)) -> Result<Valid> {
        let mut cfg = match &self.config {
            Some(path) => Config::from_file(path)?,
            None => base,
        };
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
struct EvalOpts {
    /// Number of evaluation episodes [default: run.eval_episodes, 100].
    #[arg(long)]
    episodes: Option<u32>,
    /// Seed of the episode set [default: run.eval_seed]; every evaluation uses the same one.
    #[arg(long)]
    seed: Option<u64>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
    /// Also list every episode in the JSON output.
    #[arg(long, requires = "json")]
    per_episode: bool,
    /// Write one CSV row per step to this file (comau only).
    #[arg(long, value_name = "FILE.csv")]
    trace: Option<PathBuf>,
    /// Run the obstacle-behaviour suite: the same episodes once per behaviour (pursuits of
    /// the nearest point, the tip and the elbow, an interception, a loiter on the target, a
    /// random walk, stop-and-go, a flank, setting v's adversary, and the setting's own motion);
    /// prints one row per behaviour and writes DIR/suite.json and DIR/suite.png.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["trace", "per_episode"])]
    suite: Option<PathBuf>,
    /// The suite's behaviours, comma-separated [default: all but mixture].
    #[arg(long, value_delimiter = ',', requires = "suite")]
    behaviours: Vec<Behaviour>,
}

impl EvalOpts {
    /// Episodes and seed, from the flags or the configuration.
    fn episodes_and_seed(&self, cfg: &Config) -> Result<(u32, u64)> {
        let episodes = self.episodes.unwrap_or(cfg.run.eval_episodes);
        anyhow::ensure!(episodes >= 1, "--episodes must be >= 1");
        Ok((episodes, self.seed.unwrap_or(cfg.run.eval_seed)))
    }

    /// The trace file, created.
    fn trace(&self) -> Result<Option<colav_eval::Trace>> {
        self.trace
            .as_ref()
            .map(|p| colav_eval::Trace::create(p).map_err(anyhow::Error::from))
            .transpose()
    }

    /// Prints a report as asked.
    fn print(&self, mut report: colav_eval::Report) {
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
struct BaselineArgs {
    /// straight (resolved-rate reacher, blind to the obstacle) or apf (potential field).
    #[arg(long, default_value = "straight")]
    controller: Controller,
    /// Write the controller's transitions as a replay file for `--init-replay` (demonstrations).
    /// The episodes are then drawn from the run seed's own demonstration stream, not the
    /// evaluation episodes (--seed picks another stream); the report describes them.
    #[arg(long, value_name = "FILE")]
    export_replay: Option<PathBuf>,
    /// Pass the controller's commands through the safety filter ([safety]) too; without it
    /// the controller acts as published, whatever safety.enabled says.
    #[arg(long)]
    safety_filter: bool,
    #[command(flatten)]
    eval: EvalOpts,
    #[command(flatten)]
    cfg: ConfigArgs,
}

#[derive(Args)]
struct TrainSyncArgs {
    /// Task: comau (the arm) or pendulum (Pendulum-v1, to validate NAF); picks its defaults.
    #[arg(long, default_value = "comau")]
    env: EnvKind,
    /// Training episodes [default: run.episodes; 650 for comau, 250 for pendulum].
    #[arg(long)]
    episodes: Option<u32>,
    /// Seed of the run; the same seed gives the same bits.
    #[arg(long)]
    seed: Option<u64>,
    /// Run directory [default: runs/<UTC time>-sync-<env>].
    #[arg(long, value_name = "DIR")]
    run: Option<PathBuf>,
    /// Skip the evaluation of the final policy.
    #[arg(long)]
    no_eval: bool,
    /// Stop once the averaged policy solves the task (no collision, reach >= run.solved_reach,
    /// 0.97) on run.stop_episodes (200) episodes of its own, checked at every learning-curve
    /// point; the evaluation episodes then judge it (run.until_solved).
    #[arg(long)]
    until_solved: bool,
    /// No progress display.
    #[arg(long, short = 'q')]
    quiet: bool,
    /// Go on with the run in DIR from its last checkpoint (its own configuration; --episodes
    /// may lengthen it). The result is bit-identical to the run never interrupted.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["run", "seed", "init_model", "init_replay"])]
    resume: Option<PathBuf>,
    #[command(flatten)]
    init: InitArgs,
    #[command(flatten)]
    cfg: ConfigArgs,
}

/// What a new training starts from: another run's knowledge (docs/design.md §6, the paper's IV.A).
#[derive(Args, Clone)]
struct InitArgs {
    /// Model transfer: the online, target and averaged weights of this model.safetensors
    /// initialise the network (same hidden sizes and task).
    #[arg(long, value_name = "FILE")]
    init_model: Option<PathBuf>,
    /// With --init-model: also take its Adam moments and step (else the optimiser starts fresh).
    #[arg(long, requires = "init_model")]
    keep_optimizer: bool,
    /// Experience transfer: these replay files (replay.safetensors of a run, or a controller's
    /// demonstrations from `colav baseline --export-replay`) fill the buffer before the first
    /// update; the warm-up counts them. Their reward constants must be this run's.
    #[arg(long, value_name = "FILE", num_args = 1..)]
    init_replay: Vec<PathBuf>,
}

impl InitArgs {
    fn init(&self) -> colav_train::transfer::Init {
        colav_train::transfer::Init {
            model: self.init_model.clone(),
            keep_optimizer: self.keep_optimizer,
            replay: self.init_replay.clone(),
        }
    }
}

#[derive(Args)]
struct EvalArgs {
    /// A model.safetensors written by training.
    #[arg(long, value_name = "FILE")]
    model: PathBuf,
    /// Which of the model's weights act: the running average of training's last updates
    /// (naf.average_rate), the last online weights, or the target network's.
    #[arg(long, value_enum, default_value = "average")]
    weights: Weights,
    #[command(flatten)]
    eval: EvalOpts,
    /// The model's own configuration is the base; these change it.
    #[command(flatten)]
    cfg: ConfigArgs,
}

/// The parameter sets of a model file.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Weights {
    Average,
    Online,
    Target,
}

impl Weights {
    fn of(self, model: &colav_naf::model::Model) -> colav_naf::Policy {
        let params = match self {
            Weights::Average => &model.average,
            Weights::Online => &model.online,
            Weights::Target => &model.target,
        };
        colav_naf::Policy::new(model.layout.clone(), params.clone())
    }
}

#[derive(Args)]
struct LearnerArgs {
    /// Id of the run: its iceoryx2 domain; actors join with the same id.
    #[arg(long)]
    run_id: String,
    /// Run directory for config.toml, metrics.csv, model.safetensors, learner.json.
    #[arg(long, value_name = "DIR")]
    run: PathBuf,
    /// Number of actors the services are sized for [default: actors.count].
    #[arg(long)]
    actors: Option<u32>,
    /// Stop after this many episodes from all actors together [default: run.episodes].
    #[arg(long)]
    episodes: Option<u32>,
    /// Stop after this many seconds even if episodes remain.
    #[arg(long)]
    max_seconds: Option<f64>,
    /// Seed of the run.
    #[arg(long)]
    seed: Option<u64>,
    /// No progress display.
    #[arg(long, short = 'q')]
    quiet: bool,
    /// Go on from the run directory's checkpoint.safetensors (launch.sh --resume).
    #[arg(long, conflicts_with_all = ["init_model", "init_replay"])]
    resume: bool,
    /// End (as on SIGTERM: model and checkpoint saved) when the process PID, this one's
    /// parent, ends; launch.sh passes its own, so that a launch.sh killed outright leaves
    /// nothing running.
    #[arg(long, value_name = "PID")]
    die_with_parent: Option<u32>,
    /// Only check what the run would start from (run id, configuration, run directory,
    /// checkpoint or transfer files), write nothing and exit: launch.sh runs this before it
    /// creates or touches anything.
    #[arg(long)]
    check: bool,
    /// Also take actors from other hosts over Zenoh on this endpoint, e.g. tcp/0.0.0.0:7447
    /// [config: transport.listen]. --actors counts them with the local ones; actor ids must
    /// differ across hosts.
    #[arg(long, value_name = "tcp/ADDR:PORT")]
    listen: Option<String>,
    #[command(flatten)]
    init: InitArgs,
    #[command(flatten)]
    cfg: ConfigArgs,
}

#[derive(Args)]
struct ActorArgs {
    /// Id of the run to join (the learner's --run-id).
    #[arg(long)]
    run_id: String,
    /// End (as on SIGTERM) when the process PID, this one's parent, ends (launch.sh passes
    /// its own).
    #[arg(long, value_name = "PID")]
    die_with_parent: Option<u32>,
    /// With --connect: the run's credentials file (one line user:password), copied from the
    /// learner's run directory (launch.sh --listen writes it there and prints where).
    #[arg(long, value_name = "FILE", requires = "connect")]
    credentials: Option<PathBuf>,
    /// This actor's index (its seeds and noise scale follow from it).
    #[arg(long)]
    actor_id: u32,
    /// Restart count of this actor id (the launcher increments it), so seeds differ.
    #[arg(long, default_value_t = 0)]
    generation: u64,
    /// Stop after this many episodes [default: until the learner stops].
    #[arg(long)]
    max_episodes: Option<u64>,
    /// Join a learner on another host over Zenoh, e.g. tcp/10.0.0.5:7447 (its --listen)
    /// [config: transport.connect]; without it the actor joins the local learner over shared
    /// memory.
    #[arg(long, value_name = "tcp/HOST:PORT")]
    connect: Option<String>,
    /// A resumed run's checkpoint.safetensors: this actor id's episodes and generations go on
    /// from what it records.
    #[arg(long, value_name = "FILE")]
    resume_from: Option<PathBuf>,
    /// Seed of the run.
    #[arg(long)]
    seed: Option<u64>,
    #[command(flatten)]
    cfg: ConfigArgs,
}

#[derive(Args)]
struct PlotArgs {
    /// Run directories (each with metrics.csv; eval_curve.csv for the learning curve).
    #[arg(value_name = "RUN", required_unless_present_any = ["trace", "scaling", "peers", "suite"])]
    runs: Vec<PathBuf>,
    /// Where the PNGs go [default: each run's own directory; for the comparison of several
    /// runs, their common parent].
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// A trace (--trace of eval or baseline) to draw one episode of, as trace.png.
    #[arg(long, value_name = "FILE.csv")]
    trace: Option<PathBuf>,
    /// The CSV of scripts/scaling.sh, drawn as <its name>.png: steps/s, updates/s and hours to
    /// 234,000 transitions against the number of actors.
    #[arg(long, value_name = "FILE.csv")]
    scaling: Option<PathBuf>,
    /// The peers.csv of research/scripts/peers.sh, drawn as <its name>.png: reach and collision rate of
    /// every training against its wall clock, one column per setting, a colour per agent and a
    /// dot shape per CPU the trainings ran on.
    #[arg(long, value_name = "FILE.csv")]
    peers: Option<PathBuf>,
    /// suite.json files of `eval --suite` or `baseline --suite`, drawn on one chart as
    /// suite.png in --out (or beside the first), each labelled with its directory's name.
    #[arg(long, value_name = "FILE.json", num_args = 1..)]
    suite: Vec<PathBuf>,
    /// The trace's episode [default: its first].
    #[arg(long, requires = "trace")]
    episode: Option<u64>,
    /// Reach radius marked on the trace's distance, metres [default: target.reach_radius].
    #[arg(long, requires = "trace")]
    reach_radius: Option<f64>,
}

#[derive(Args)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["trace", "model", "controller"])))]
struct RenderArgs {
    /// A trace (--trace of eval or baseline) to draw an episode of.
    #[arg(long, value_name = "FILE.csv")]
    trace: Option<PathBuf>,
    /// Run the episode with this model's greedy policy (its own configuration is the base).
    #[arg(long, value_name = "FILE", conflicts_with = "trace")]
    model: Option<PathBuf>,
    /// Which of the model's weights act.
    #[arg(long, value_enum, default_value = "average", requires = "model")]
    weights: Weights,
    /// Run the episode with a classic controller: straight or apf.
    #[arg(long, conflicts_with_all = ["trace", "model"])]
    controller: Option<Controller>,
    /// The episode: with --trace, its number in the file [default: the first]; otherwise
    /// episode K of the evaluation set [default: 0].
    #[arg(long, value_name = "K")]
    episode: Option<u64>,
    /// Seed of the evaluation set the episode is drawn from [default: run.eval_seed].
    #[arg(long, conflicts_with = "trace")]
    seed: Option<u64>,
    /// The GIF to write.
    #[arg(long, value_name = "FILE.gif")]
    out: PathBuf,
    /// Draw every Nth step (the GIF plays in real time whatever N is).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..))]
    every: u32,
    /// The scene's configuration (the obstacle's radius, the step length; with --model or
    /// --controller, the episode's task).
    #[command(flatten)]
    cfg: ConfigArgs,
}

#[derive(Args)]
#[command(group(clap::ArgGroup::new("pilot").args(["model", "controller", "run", "trace"])))]
struct ViewArgs {
    /// Fly this model's greedy policy (its own configuration is the base); the page can switch
    /// to the classic controllers.
    #[arg(long, value_name = "FILE")]
    model: Option<PathBuf>,
    /// Which of the model's weights act.
    #[arg(long, value_enum, default_value = "average", requires = "model")]
    weights: Weights,
    /// Start with a classic controller: apf (the default without --model) or straight.
    #[arg(long)]
    controller: Option<Controller>,
    /// Follow a training in progress: act with the newest weights its learner writes
    /// (RUN/model.safetensors, read only; the run's config.toml is the base).
    #[arg(long, value_name = "RUN")]
    run: Option<PathBuf>,
    /// Replay a trace (of eval, baseline, render or view --record) with a time slider.
    #[arg(long, value_name = "FILE.csv")]
    trace: Option<PathBuf>,
    /// Write every live step as a trace (the columns of --trace).
    #[arg(long, value_name = "FILE.csv", conflicts_with = "trace")]
    record: Option<PathBuf>,
    /// Who moves the obstacle at the start: setting (its own motion), manual, or a behaviour of
    /// the suite (adversary, pursue-nearest, pursue-tip, pursue-elbow, intercept, loiter,
    /// random-walk, stop-and-go, flank, mixture).
    #[arg(long, default_value = "setting")]
    mode: colav_viewer::protocol::Mode,
    /// Start at episode K of the evaluation set (run.eval_seed).
    #[arg(long, value_name = "K", default_value_t = 0, conflicts_with = "trace")]
    episode: u64,
    /// Clock speed: 1 is real time (the control rate, 1/env.dt), up to 20.
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Address to serve on; anything but loopback lets other machines steer.
    #[arg(long, default_value = "127.0.0.1")]
    host: std::net::IpAddr,
    /// Port; 0 picks a free one.
    #[arg(long, default_value_t = 8765)]
    port: u16,
    /// The scene's configuration.
    #[command(flatten)]
    cfg: ConfigArgs,
}

#[derive(Subcommand)]
enum BenchCommand {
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

fn main() {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("COLAV_LOG")
                // Zenoh's own info lines (its endpoints, its sessions) are for Zenoh's users.
                .unwrap_or_else(|_| {
                    "info,zenoh=warn,zenoh_transport=warn,zenoh_link_tcp=warn,zenoh_config=warn"
                        .into()
                }),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    if let Err(e) = run(Cli::parse()) {
        eprintln!("error: {e:#}");
        // As for a learner that went: scripts/remote-actors.sh does not restart such an actor.
        use colav_remote::RemoteError::NoLearner;
        let no_learner = e.chain().any(|c| {
            matches!(c.downcast_ref(), Some(NoLearner { .. }))
                || matches!(
                    c.downcast_ref(),
                    Some(colav_actor::ActorError::Remote(NoLearner { .. }))
                )
        });
        std::process::exit(if no_learner { 3 } else { 1 });
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Config(args) => print!("{}", args.resolve()?.to_toml()),
        Command::Baseline(args) => baseline(args)?,
        Command::TrainSync(args) => train_sync(args)?,
        Command::Eval(args) => eval(args)?,
        Command::Learner(args) => learner(args)?,
        Command::Actor(args) => actor(args)?,
        Command::Bench {
            what: BenchCommand::Learner { updates, repeats, batch, threads, json, cfg },
        } => bench_learner(cfg.resolve()?.config(), updates, repeats, &batch, &threads, json)?,
        Command::Bench {
            what: BenchCommand::Transport { batches, repeats, echoes, zenoh, peer_netns, json },
        } => bench_transport((batches, repeats, echoes), zenoh, peer_netns, json)?,
        Command::Bench {
            what: BenchCommand::TransportPeer { run_id, batches, repeats, echoes, zenoh },
        } => match zenoh {
            Some(endpoint) => {
                let n_params = colav_train::layout_for(&Config::default()).n_params();
                let sizes = (batches, repeats, echoes);
                colav_bench::transport::transport_peer_zenoh(&run_id, &endpoint, n_params, sizes)?
            }
            None => colav_bench::transport::transport_peer(&run_id, batches, repeats, echoes)?,
        },
        Command::Bench { what: BenchCommand::Checkpoint { transitions, repeats, dir, json } } => {
            bench_checkpoint(transitions, repeats, &dir, json)?
        }
        Command::Plot(args) => plot(args)?,
        Command::Render(args) => render(args)?,
        Command::View(args) => view(args)?,
        Command::Cleanup { run_id } => {
            colav_shm_types::check_run_id(&run_id)?;
            let n = colav_shm_types::remove_domain_files(&run_id);
            tracing::info!(run_id, removed = n, "removed the run's shared-memory files");
        }
        Command::Bench { what: BenchCommand::Env { episodes, repeats, json, cfg } } => {
            let cfg = cfg.resolve()?;
            anyhow::ensure!(episodes >= 1 && repeats >= 1, "--episodes and --repeats must be >= 1");
            let s = colav_bench::env_steps_per_second(&cfg, episodes, repeats)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&s)?);
            } else {
                println!(
                    "{}: median {:.0} (min {:.0}, max {:.0}) over {} repeats of {} episodes",
                    s.name, s.median, s.min, s.max, repeats, episodes
                );
            }
        }
    }
    Ok(())
}

fn plot(args: PlotArgs) -> Result<()> {
    if let Some(out) = &args.out {
        std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    }
    let mut made = Vec::new();
    for run in &args.runs {
        made.extend(colav_plot::run_plots(run, args.out.as_deref().unwrap_or(run))?);
    }
    if args.runs.len() > 1 {
        let parent = args.runs[0].parent().unwrap_or(std::path::Path::new("."));
        let dir = args.out.as_deref().unwrap_or(parent);
        let with_curve: Vec<PathBuf> =
            args.runs.iter().filter(|r| r.join("eval_curve.csv").exists()).cloned().collect();
        anyhow::ensure!(!with_curve.is_empty(), "no run has an eval_curve.csv to compare");
        made.push(colav_plot::compare(&colav_plot::group(&with_curve), &dir.join("compare.png"))?);
    }
    // A results CSV's chart: <its name>.png in --out, or beside it.
    let png_of = |csv: &std::path::Path| {
        let dir = args
            .out
            .clone()
            .unwrap_or_else(|| csv.parent().map(std::path::Path::to_path_buf).unwrap_or_default());
        dir.join(csv.file_stem().unwrap_or_default().to_string_lossy().into_owned() + ".png")
    };
    if let Some(csv) = &args.scaling {
        made.push(colav_plot::scaling(csv, &png_of(csv))?);
    }
    if let Some(csv) = &args.peers {
        made.push(colav_plot::peers(csv, &png_of(csv))?);
    }
    if !args.suite.is_empty() {
        let dir = args.out.clone().unwrap_or_else(|| {
            args.suite[0].parent().map(std::path::Path::to_path_buf).unwrap_or_default()
        });
        made.push(suite::plot(&args.suite, &dir.join("suite.png"))?);
    }
    if let Some(trace) = &args.trace {
        let radius = args.reach_radius.unwrap_or(Config::default().target.reach_radius);
        let dir = args.out.clone().unwrap_or_else(|| {
            trace.parent().map(std::path::Path::to_path_buf).unwrap_or_default()
        });
        made.push(colav_plot::trace(trace, args.episode, radius, &dir.join("trace.png"))?);
    }
    for p in made {
        println!("{}", p.display());
    }
    Ok(())
}

fn render(args: RenderArgs) -> Result<()> {
    let file_name =
        |p: &std::path::Path| p.file_name().unwrap_or_default().to_string_lossy().into_owned();
    let (cfg, trace, episode, who) = match (&args.trace, &args.model, args.controller) {
        (Some(t), _, _) => (args.cfg.resolve()?, t.clone(), args.episode, file_name(t)),
        (None, Some(m), _) => {
            let (model, base) = colav_train::load_model(m)?;
            let cfg = args.cfg.resolve_with(base, |_| {})?;
            colav_train::check_fits(&model, &cfg)?;
            anyhow::ensure!(cfg.env.kind == EnvKind::Comau, "render draws the comau task only");
            let mut actor = colav_eval::Greedy::new(args.weights.of(&model));
            let (k, path) = trace_for_render(&args, &cfg, &mut actor)?;
            (cfg, path, Some(k), format!("NAF {}", m.display()))
        }
        (None, None, Some(c)) => {
            // The classic controllers act as published, as in `colav baseline`.
            let cfg = args.cfg.resolve_with(Config::default(), |c| c.safety.enabled = false)?;
            ensure_controller_acts_alone(&cfg, "render")?;
            let mut actor = colav_eval::StateFeedback(move |e: &colav_env::ComauEnv| c.act(e));
            let (k, path) = trace_for_render(&args, &cfg, &mut actor)?;
            (cfg, path, Some(k), c.name().to_string())
        }
        (None, None, None) => unreachable!("clap requires one source"),
    };
    let (k, frames) = colav_plot::episode::frames(&trace, episode)?;
    let radius = if cfg.obstacle.enabled { cfg.obstacle.radius } else { 0.0 };
    let style = colav_plot::episode::Style {
        title: format!("{who} | setting {} | episode {k}", cfg.env.setting),
        obstacle_radius: radius,
        dt: cfg.env.dt,
        every: args.every as usize,
    };
    let gif = colav_plot::episode::gif(&frames, &style, &args.out)?;
    println!("{}", gif.display());
    Ok(())
}

fn view(args: ViewArgs) -> Result<()> {
    use colav_viewer::live::Pilot;
    anyhow::ensure!(
        args.speed.is_finite() && args.speed > 0.0 && args.speed <= colav_viewer::MAX_SPEED,
        "--speed must be in (0, {}], not {}",
        colav_viewer::MAX_SPEED,
        args.speed
    );
    let source = if let Some(trace) = &args.trace {
        let cfg = args.cfg.resolve()?.into_inner();
        colav_viewer::Source::Replay { cfg, trace: trace.clone() }
    } else {
        let (base, mut pilots, follow, model) = if let Some(m) = &args.model {
            let (model, base) = colav_train::load_model(m)?;
            let version = model.extra.get("updates").map_or("?".into(), |u| format!("{u} updates"));
            let name = format!("NAF {}", m.display());
            let pilot =
                Pilot::Naf { name, policy: Some(Box::new(args.weights.of(&model))), version };
            (base, vec![pilot], None, Some(model))
        } else if let Some(run) = &args.run {
            let file = run.join("config.toml");
            anyhow::ensure!(run.is_dir(), "--run {}: no such run directory", run.display());
            let base = if file.exists() { Config::from_file(&file)? } else { Config::default() };
            let name = format!("NAF following {}", run.display());
            let pilot = Pilot::Naf { name, policy: None, version: String::new() };
            (base, vec![pilot], Some((0, run.clone())), None)
        } else {
            let first = args.controller.unwrap_or(Controller::PotentialField);
            (Config::default(), vec![Pilot::Controller(first)], None, None)
        };
        let cfg = args.cfg.resolve_with(base, |_| {})?.into_inner();
        anyhow::ensure!(cfg.env.kind == EnvKind::Comau, "the viewer shows the comau task only");
        if let Some(model) = &model {
            colav_train::check_fits(model, &cfg)?;
        }
        // The page can switch to every classic controller not already flying.
        for c in [Controller::PotentialField, Controller::Straight] {
            if !pilots.iter().any(|p| matches!(p, Pilot::Controller(x) if *x == c)) {
                pilots.push(Pilot::Controller(c));
            }
        }
        colav_viewer::Source::Live {
            cfg,
            pilots,
            follow,
            episode: args.episode,
            mode: args.mode,
            record: args.record.clone(),
        }
    };
    let opts = colav_viewer::Options { host: args.host, port: args.port, speed: args.speed };
    colav_viewer::run(source, opts, |addr, url| {
        if !addr.ip().is_loopback() {
            tracing::warn!(%addr, "serving beyond this machine: only the printed URL's token lets a page steer");
        }
        println!("colav view: open {url} (Ctrl-C to stop)");
    })?;
    if let Some(r) = &args.record {
        println!("trace written: {}", r.display());
    }
    Ok(())
}

/// Runs episode `--episode` of the evaluation set with `actor` and writes its trace beside the
/// GIF (FILE.csv for FILE.gif); returns the episode and the trace.
fn trace_for_render<A: colav_episode::Actor<colav_env::ComauEnv, Error = std::io::Error>>(
    args: &RenderArgs,
    cfg: &Config,
    actor: &mut A,
) -> Result<(u64, PathBuf)> {
    let k = args.episode.unwrap_or(0);
    let index = u32::try_from(k).context("--episode is too large")?;
    let path = args.out.with_extension("csv");
    let mut trace = colav_eval::Trace::create(&path)?;
    let seed = args.seed.unwrap_or(cfg.run.eval_seed);
    colav_eval::run_episodes(cfg, index..index + 1, seed, actor, &mut [&mut trace])?;
    trace.flush()?;
    Ok((k, path))
}

/// Refuses to run a classic controller through a residual task (`env.residual`), where its
/// action would be taken as a correction to a controller's and so added to one.
fn ensure_controller_acts_alone(cfg: &Config, command: &str) -> Result<()> {
    anyhow::ensure!(
        cfg.env.residual == colav_config::Residual::None,
        "colav {command} runs a controller alone, but env.residual = {r} makes every action a \
         correction to the {r} controller's: leave env.residual at none",
        r = cfg.env.residual
    );
    Ok(())
}

fn baseline(args: BaselineArgs) -> Result<()> {
    let safety = args.safety_filter;
    let cfg = args.cfg.resolve_with(Config::default(), |c| c.safety.enabled = safety)?;
    ensure_controller_acts_alone(&cfg, "baseline")?;
    let (episodes, mut seed) = args.eval.episodes_and_seed(&cfg)?;
    let mut trace = args.eval.trace()?;
    let controller = args.controller;
    let make = || colav_eval::StateFeedback(move |e: &colav_env::ComauEnv| controller.act(e));
    if let Some(dir) = &args.eval.suite {
        anyhow::ensure!(
            args.export_replay.is_none(),
            "--suite and --export-replay do not go together"
        );
        let name = if safety {
            format!("{} (filtered)", controller.name())
        } else {
            controller.name().to_string()
        };
        return suite::run(&cfg, dir, &args.eval.behaviours, args.eval.json, |c| {
            colav_eval::evaluate_parallel(c, &name, episodes, seed, make)
        });
    }
    let Some(path) = &args.export_replay else {
        let name = controller.name();
        let report = match trace.as_mut() {
            Some(t) => colav_eval::evaluate(&cfg, name, episodes, seed, &mut make(), Some(t))?,
            None => colav_eval::evaluate_parallel(&cfg, name, episodes, seed, make)?,
        };
        args.eval.print(report);
        return Ok(());
    };
    if args.eval.seed.is_none() {
        seed = colav_env::derive_seed(cfg.run.seed, colav_train::seeds::DEMOS);
    }
    let name = format!("{} (demonstrations)", controller.name());
    let source = format!("colav baseline --controller {}", controller.name());
    let (report, transitions) = colav_train::transfer::record_demonstrations(
        &cfg,
        &name,
        episodes,
        seed,
        make(),
        trace.as_mut(),
        path,
        source,
    )?;
    args.eval.print(report);
    tracing::info!(file = %path.display(), transitions, episodes, seed, "demonstrations written");
    Ok(())
}

fn bench_learner(
    cfg: &Config,
    updates: u32,
    repeats: u32,
    batches: &[usize],
    threads: &[usize],
    json: bool,
) -> Result<()> {
    anyhow::ensure!(updates >= 1 && repeats >= 1, "--updates and --repeats must be >= 1");
    anyhow::ensure!(batches.iter().all(|&b| b >= 1), "batch sizes must be >= 1");
    let (obs, act) = (colav_env::OBS_DIM, colav_env::ACT_DIM);
    let layout = colav_naf::Layout::new(obs, act, &cfg.naf.hidden);
    let peak = colav_bench::gemm_peak_gflops(1024, 15);
    let mut results = Vec::new();
    for (b, t) in batches.iter().flat_map(|&b| threads.iter().map(move |&t| (b, t))) {
        let naf = colav_config::NafConfig { threads: t, ..cfg.naf.clone() };
        let s = colav_bench::naf_updates_per_second(&naf, obs, act, b, updates, repeats);
        let flops = colav_bench::naf_update_flops(&layout, b);
        let gflops = s.median * flops / 1e9;
        let t = naf.update_threads().min(b);
        results.push(serde_json::json!({
            "batch": b, "threads": t, "updates_per_s": s, "mflop_per_update": flops / 1e6,
            "gflops": gflops, "share_of_gemm_peak": gflops / peak.max,
        }));
        if !json {
            println!(
                "batch {b:4}, {t} thread(s): median {:.0} updates/s (min {:.0}, max {:.0}); {:.1} MFLOP/update = {:.1} GFLOP/s, {:.0}% of the one-thread GEMM peak",
                s.median,
                s.min,
                s.max,
                flops / 1e6,
                gflops,
                100.0 * gflops / peak.max
            );
        }
    }
    let lat = colav_bench::policy_forward_micros(&cfg.naf, obs, act, 20_000, repeats);
    if json {
        let v = serde_json::json!({ "updates": results, "policy_forward_us": lat, "gemm_peak_gflops": peak });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "policy forward: median {:.2} us (min {:.2}, max {:.2})",
            lat.median, lat.min, lat.max
        );
        println!(
            "one-thread f32 GEMM peak (1024^3, faer): best {:.1} GFLOP/s (median {:.1})",
            peak.max, peak.median
        );
    }
    Ok(())
}

fn train_sync(args: TrainSyncArgs) -> Result<()> {
    if let Some(dir) = &args.resume {
        let c = &args.cfg;
        anyhow::ensure!(
            c.config.is_none()
                && c.set.is_empty()
                && c.setting.is_none()
                && !c.no_obstacle
                && !args.until_solved,
            "--resume goes on with the run's own configuration ({}/config.toml); only --episodes may change",
            dir.display()
        );
        tracing::info!(dir = %dir.display(), "train-sync resumes");
        let summary = colav_train::resume_sync(dir, args.episodes, !args.quiet)?;
        return finish_train_sync(&summary, dir, args.no_eval);
    }
    let cfg = args.cfg.resolve_with(Config::preset(args.env), |cfg| {
        cfg.env.kind = args.env;
        if let Some(e) = args.episodes {
            cfg.run.episodes = e;
        }
        if let Some(s) = args.seed {
            cfg.run.seed = s;
        }
        cfg.run.until_solved |= args.until_solved;
    })?;
    let dir = args.run.unwrap_or_else(|| {
        let now = chrono::Utc::now().format("%Y%m%d-%H%M%S");
        PathBuf::from("runs").join(format!("{now}-sync-{}", cfg.env.kind))
    });
    tracing::info!(
        env = %cfg.env.kind,
        setting = %cfg.env.setting,
        episodes = cfg.run.episodes,
        seed = cfg.run.seed,
        dir = %dir.display(),
        "train-sync starts"
    );
    let summary = colav_train::train_sync(&cfg, &dir, &args.init.init(), !args.quiet)?;
    finish_train_sync(&summary, &dir, args.no_eval)
}

/// After train-sync: the summary logged and written, the final policy evaluated.
fn finish_train_sync(
    summary: &colav_train::TrainSummary,
    dir: &std::path::Path,
    no_eval: bool,
) -> Result<()> {
    tracing::info!(
        episodes = summary.episodes,
        steps = summary.steps,
        updates = summary.updates,
        train_seconds = summary.train_seconds,
        last_10_return = summary.last_returns,
        "train-sync done"
    );
    let summary_path = dir.join("train.json");
    std::fs::write(&summary_path, serde_json::to_string_pretty(&summary)?)
        .with_context(|| format!("cannot write {}", summary_path.display()))?;
    if !no_eval {
        let model = colav_naf::model::Model::load(&dir.join("model.safetensors"))?;
        let cfg = match model.config() {
            Some(c) => colav_episode::validate(c?)?,
            None => anyhow::bail!("{}: the model names no configuration", dir.display()),
        };
        let text = evaluate_model(&cfg, &model, dir)?;
        print!("{text}");
    }
    for p in colav_plot::run_plots(dir, dir)? {
        tracing::info!(file = %p.display(), "plot written");
    }
    println!("run directory: {}", dir.display());
    Ok(())
}

fn eval(args: EvalArgs) -> Result<()> {
    let (model, base) = colav_train::load_model(&args.model)?;
    let cfg = args.cfg.resolve_with(base, |_| {})?;
    colav_train::check_fits(&model, &cfg)?;
    let (episodes, seed) = args.eval.episodes_and_seed(&cfg)?;
    let mut name = args.model.display().to_string();
    if args.weights != Weights::Average {
        name += if args.weights == Weights::Online { " (online)" } else { " (target)" };
    }
    let mut policy = args.weights.of(&model);
    if let Some(dir) = &args.eval.suite {
        anyhow::ensure!(cfg.env.kind == EnvKind::Comau, "--suite is for the comau task");
        let opts = &args.eval;
        return suite::run(&cfg, dir, &opts.behaviours, opts.json, |c| {
            colav_eval::evaluate_policy(c, &mut policy, &name, episodes, seed, None)
        });
    }
    match cfg.env.kind {
        EnvKind::Comau => {
            let mut trace = args.eval.trace()?;
            let r = colav_eval::evaluate_policy(
                &cfg,
                &mut policy,
                &name,
                episodes,
                seed,
                trace.as_mut(),
            )?;
            args.eval.print(r);
        }
        EnvKind::Pendulum => {
            anyhow::ensure!(args.eval.trace.is_none(), "--trace is for the comau task");
            let r = colav_eval::evaluate_returns(&cfg, &mut policy, episodes, seed)?;
            if args.eval.json {
                println!("{}", serde_json::to_string_pretty(&r)?);
            } else {
                println!(
                    "policy {name} | {} | {} episodes (seed {}): mean return {:.1}",
                    r.env, r.episodes, r.seed, r.mean_return
                );
            }
        }
    }
    Ok(())
}

/// Evaluates a model after training on the fixed episodes, writes `eval.json` into the run
/// directory and returns the text to print.
fn evaluate_model(
    cfg: &Config,
    model: &colav_naf::model::Model,
    dir: &std::path::Path,
) -> Result<String> {
    let mut policy = Weights::Average.of(model);
    let (episodes, seed) = (cfg.run.eval_episodes, cfg.run.eval_seed);
    let path = dir.join("eval.json");
    let (text, json) = match cfg.env.kind {
        EnvKind::Comau => {
            let r = colav_eval::evaluate_policy(cfg, &mut policy, "model", episodes, seed, None)?;
            (r.to_text(), r.to_json())
        }
        EnvKind::Pendulum => {
            let r = colav_eval::evaluate_returns(cfg, &mut policy, episodes, seed)?;
            let text = format!(
                "greedy evaluation, {} episodes (seed {}): mean return {:.1}\n",
                r.episodes, r.seed, r.mean_return
            );
            (text, serde_json::to_string_pretty(&r)?)
        }
    };
    std::fs::write(&path, &json).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(text)
}

fn learner(args: LearnerArgs) -> Result<()> {
    if let Some(parent) = args.die_with_parent {
        die_with_parent(parent)?;
    }
    let cfg = args.cfg.resolve_with(Config::default(), |cfg| {
        if let Some(a) = args.actors {
            cfg.actors.count = a;
        }
        if let Some(e) = args.episodes {
            cfg.run.episodes = e;
        }
        if let Some(s) = args.seed {
            cfg.run.seed = s;
        }
        if let Some(l) = &args.listen {
            cfg.transport.listen = l.clone();
        }
    })?;
    if let Some(m) = args.max_seconds {
        anyhow::ensure!(
            m.is_finite() && m > 0.0,
            "--max-seconds must be a finite number > 0, not {m}"
        );
    }
    if !args.check {
        tracing::info!(
            run_id = args.run_id,
            setting = %cfg.env.setting,
            actors = cfg.actors.count,
            episodes = cfg.run.episodes,
            dir = %args.run.display(),
            "learner starts"
        );
    }
    let opts = colav_learner::LearnerOptions {
        run_id: args.run_id,
        cfg,
        run_dir: args.run.clone(),
        max_seconds: args.max_seconds,
        progress: !args.quiet,
        init: args.init.init(),
        resume: args.resume,
    };
    if args.check {
        colav_learner::check(&opts)?;
        return Ok(());
    }
    let s = colav_learner::run_learner(&opts)?;
    tracing::info!(
        stop = ?s.stop,
        updates = s.updates,
        transitions = s.inserted,
        episodes = s.episodes,
        broadcasts = s.versions,
        seconds = s.seconds,
        replay_ratio = s.replay_ratio,
        solved_at_episode = s.solved_at_episode,
        solved_at_seconds = s.solved_at_seconds,
        "learner stopped"
    );
    match s.stop {
        colav_learner::StopReason::Interrupted => std::process::exit(130),
        colav_learner::StopReason::NoActors => anyhow::bail!(
            "no actor process was alive for {} s (learner.no_actor_seconds); the run ended unfinished",
            opts.cfg.learner.no_actor_seconds
        ),
        _ => Ok(()),
    }
}

/// Asks the kernel for SIGTERM when the parent ends, which stops this process as Ctrl-C
/// would. `parent` is the process that should be the parent: if it is not (it ended before the
/// request took effect, and this process was adopted), this one ends at once.
fn die_with_parent(parent: u32) -> Result<()> {
    // SAFETY: PR_SET_PDEATHSIG takes a signal number and sets only this process's own
    // parent-death signal; no memory is passed.
    let r = unsafe { libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM as libc::c_ulong) };
    anyhow::ensure!(r == 0, "prctl(PR_SET_PDEATHSIG): {}", std::io::Error::last_os_error());
    anyhow::ensure!(
        std::os::unix::process::parent_id() == parent,
        "process {parent}, which started this one, has already ended"
    );
    Ok(())
}

fn actor(args: ActorArgs) -> Result<()> {
    if let Some(parent) = args.die_with_parent {
        die_with_parent(parent)?;
    }
    // A remote actor takes the learner's configuration unless given its own file, and learns
    // from it what its actor id did before (as --resume-from tells a local one).
    let wait = std::time::Duration::from_secs(30);
    let (base, remote_past) = match &args.connect {
        Some(endpoint) => {
            let own_config = args.cfg.config.is_some();
            let names: &[&str] = if own_config { &["actors"] } else { &["actors", "config"] };
            let creds = match &args.credentials {
                Some(p) => Some(colav_remote::Credentials::read(p)?),
                None => None,
            };
            let docs = colav_remote::fetch(&args.run_id, endpoint, names, wait, creds.as_ref())?;
            let base = match docs.get(1) {
                Some(text) => Config::from_toml_str(text, &format!("the learner at {endpoint}"))?,
                None => Config::default(),
            };
            let past = &docs[0];
            let past: std::collections::BTreeMap<u32, colav_train::checkpoint::ActorResume> =
                serde_json::from_str(past).context("the learner's record of its actors")?;
            (base, past.get(&args.actor_id).copied())
        }
        None => (Config::default(), None),
    };
    let cfg = args.cfg.resolve_with(base, |cfg| {
        if let Some(s) = args.seed {
            cfg.run.seed = s;
        }
        if let Some(c) = &args.connect {
            cfg.transport.connect = c.clone();
            // The learner's own file is the learner's: an actor proves what it was given.
            cfg.transport.credentials =
                args.credentials.as_ref().map(|p| p.display().to_string()).unwrap_or_default();
        }
    })?;
    let resumed = match &args.resume_from {
        Some(path) => colav_train::checkpoint::read_state::<colav_train::checkpoint::ActorsResume>(
            path,
            colav_train::checkpoint::LEARNER_KIND,
        )?
        .actors
        .get(&args.actor_id)
        .copied()
        .unwrap_or_default(),
        None => remote_past.unwrap_or_default(),
    };
    let opts = colav_actor::ActorOptions {
        run_id: args.run_id,
        actor_id: args.actor_id,
        generation: args.generation,
        cfg,
        max_episodes: args.max_episodes,
        resumed,
    };
    let r = colav_actor::run_actor(&opts)?;
    tracing::info!(actor = opts.actor_id, reason = ?r.reason, episodes = r.episodes, "actor stopped");
    println!(
        "{}",
        serde_json::json!({
            "actor": opts.actor_id, "generation": opts.generation(), "episodes": r.episodes,
            "transitions": r.transitions, "last_version": r.last_version, "reason": format!("{:?}", r.reason),
        })
    );
    // launch.sh restarts an actor that exits non-zero while the learner lives: one that left
    // a silent learner comes back to wait again; one told to stop, or done, stays stopped.
    match r.reason {
        colav_actor::StopReason::Signal => std::process::exit(130),
        colav_actor::StopReason::LearnerGone => std::process::exit(3),
        colav_actor::StopReason::Stopped | colav_actor::StopReason::Done => Ok(()),
    }
}

fn bench_checkpoint(
    transitions: usize,
    repeats: u32,
    dir: &std::path::Path,
    json: bool,
) -> Result<()> {
    anyhow::ensure!(transitions >= 1 && repeats >= 1, "--transitions and --repeats must be >= 1");
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let r = colav_bench::checkpoint::checkpoint(transitions, repeats, dir)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(());
    }
    println!("checkpoint of {} transitions: {:.0} MB", r.transitions, r.bytes as f64 / 1e6);
    for s in [&r.stall_s, &r.write_s, &r.restore_s] {
        println!("  {:26} median {:.3} s (min {:.3}, max {:.3})", s.name, s.median, s.min, s.max);
    }
    Ok(())
}

fn bench_transport(
    (batches, repeats, echoes): (u64, u32, u32),
    zenoh: Option<String>,
    peer_netns: Option<String>,
    json: bool,
) -> Result<()> {
    anyhow::ensure!(
        batches >= 2 && repeats >= 1 && echoes >= 1,
        "--batches >= 2, --repeats and --echoes >= 1"
    );
    if let Some(e) = &zenoh {
        let mut check = Config::default();
        check.transport.listen = e.clone();
        colav_episode::validate(check).context("--zenoh")?;
    }
    let run_id = format!("bench-{}", std::process::id());
    let n_params = colav_train::layout_for(&Config::default()).n_params();
    let peer = |zenoh: Option<&str>| -> Result<std::process::Command> {
        let exe = std::env::current_exe()?;
        let mut c = match &peer_netns {
            Some(ns) if zenoh.is_some() => {
                let mut c = std::process::Command::new("ip");
                c.args(["netns", "exec", ns, "unshare", "-m", "sh", "-c"]);
                c.arg("mount -t tmpfs colav-shm /dev/shm && exec \"$0\" \"$@\"").arg(exe);
                c
            }
            _ => std::process::Command::new(exe),
        };
        c.args(["bench", "transport-peer", "--run-id", &run_id]).args([
            "--batches",
            &batches.to_string(),
            "--repeats",
            &repeats.to_string(),
            "--echoes",
            &echoes.to_string(),
        ]);
        if let Some(e) = zenoh {
            c.args(["--zenoh", e]);
        }
        Ok(c)
    };
    let r = colav_bench::transport::transport(
        &run_id,
        n_params,
        batches,
        repeats,
        echoes,
        peer(None)?,
    )?;
    let z = match &zenoh {
        Some(e) => {
            let sizes = (batches, repeats, echoes);
            Some(colav_bench::transport::zenoh(&run_id, e, n_params, sizes, peer(Some(e))?)?)
        }
        None => None,
    };
    if json {
        let both = serde_json::json!({ "iceoryx2": r, "zenoh": z });
        println!(
            "{}",
            serde_json::to_string_pretty(if z.is_some() { &both } else { &both["iceoryx2"] })?
        );
    } else {
        let (i, c, w) = (
            &r.iceoryx2_transitions_per_s,
            &r.crossbeam_transitions_per_s,
            &r.weights_round_trip_us,
        );
        println!(
            "iceoryx2, process to process: median {:.2} M transitions/s (min {:.2}, max {:.2})",
            i.median / 1e6,
            i.min / 1e6,
            i.max / 1e6
        );
        println!(
            "crossbeam, thread to thread:  median {:.2} M transitions/s (min {:.2}, max {:.2})",
            c.median / 1e6,
            c.min / 1e6,
            c.max / 1e6
        );
        println!(
            "weight broadcast ({} parameters, {:.0} KiB) round trip: median {:.1} us (min {:.1}, max {:.1})",
            r.n_params,
            r.n_params as f64 * 4.0 / 1024.0,
            w.median,
            w.min,
            w.max
        );
        if let Some(z) = &z {
            let (t, w) = (&z.transitions_per_s, &z.weights_round_trip_us);
            println!(
                "Zenoh at {}: median {:.3} M transitions/s (min {:.3}, max {:.3}); weight broadcast round trip median {:.0} us (min {:.0}, max {:.0})",
                z.endpoint,
                t.median / 1e6,
                t.min / 1e6,
                t.max / 1e6,
                w.median,
                w.min,
                w.max
            );
        }
    }
    Ok(())
}
