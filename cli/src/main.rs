//! `colav`: trains and evaluates collision-avoiding reaching on a COMAU SMART3-S2.
//! This binary only parses arguments and dispatches to the library crates.
// The argument structs' doc comments (flags.rs) are the `--help` text, written for a terminal
// (`<seed>`, `[safety]`), not rustdoc markup.
#![allow(rustdoc::invalid_html_tags, rustdoc::broken_intra_doc_links)]

mod flags;
mod suite;

use std::path::PathBuf;

use crate::flags::{
    ActorArgs, BaselineArgs, BenchCommand, Cli, Command, EvalArgs, LearnerArgs, PlotArgs,
    RenderArgs, TrainSyncArgs, ViewArgs, Weights,
};
use anyhow::{Context, Result};
use clap::Parser;
use colav_baselines::Controller;
use colav_config::{Config, EnvKind};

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
        Command::Config { cfg, run: None } => print!("{}", cfg.resolve()?.to_toml()),
        Command::Config { cfg, run: Some(dir) } => {
            colav_run::RunDir::new(dir).write_config(cfg.resolve()?.config())?
        }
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
        Command::Finish { run, no_eval } => finish(&run, no_eval)?,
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
            args.runs.iter().filter(|r| r.join(colav_run::EVAL_CURVE).exists()).cloned().collect();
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
            let file = run.join(colav_run::CONFIG);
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

/// After train-sync: the summary logged (train-sync wrote it to train.json), then the run
/// finished as every training is.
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
    finish(dir, no_eval)
}

/// What every training does at its end (train-sync here, launch.sh through `colav finish`):
/// unless `no_eval`, the final policy on the evaluation episodes, printed and written to
/// `eval.json`; then the run's plots.
fn finish(dir: &std::path::Path, no_eval: bool) -> Result<()> {
    let run = colav_run::RunDir::new(dir);
    if !no_eval {
        let model = colav_naf::model::Model::load(&run.file(colav_run::MODEL))?;
        let cfg = match model.config() {
            Some(c) => colav_episode::validate(c?)?,
            None => anyhow::bail!("{}: the model names no configuration", dir.display()),
        };
        print!("{}", evaluate_model(&cfg, &model, &run)?);
    }
    for p in colav_plot::run_plots(dir, dir)? {
        println!("plot: {}", p.display());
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
    run: &colav_run::RunDir,
) -> Result<String> {
    let mut policy = Weights::Average.of(model);
    let (episodes, seed) = (cfg.run.eval_episodes, cfg.run.eval_seed);
    let name = colav_run::EVAL_SUMMARY;
    Ok(match cfg.env.kind {
        EnvKind::Comau => {
            let r = colav_eval::evaluate_policy(cfg, &mut policy, "model", episodes, seed, None)?;
            run.write_json(name, &r)?;
            r.to_text()
        }
        EnvKind::Pendulum => {
            let r = colav_eval::evaluate_returns(cfg, &mut policy, episodes, seed)?;
            run.write_json(name, &r)?;
            format!(
                "greedy evaluation, {} episodes (seed {}): mean return {:.1}\n",
                r.episodes, r.seed, r.mean_return
            )
        }
    })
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
