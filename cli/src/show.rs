//! What people look at: charts of runs, GIFs of episodes, the live viewer.

use std::path::PathBuf;

use crate::evaluation::ensure_controller_acts_alone;
use crate::flags::{PlotArgs, RenderArgs, ViewArgs};
use crate::suite;
use anyhow::{Context, Result};
use colav_baselines::Controller;
use colav_config::{Config, EnvKind};

pub(crate) fn plot(args: PlotArgs) -> Result<()> {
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

pub(crate) fn render(args: RenderArgs) -> Result<()> {
    let file_name =
        |p: &std::path::Path| p.file_name().unwrap_or_default().to_string_lossy().into_owned();
    let (cfg, trace, episode, who) = match (&args.trace, &args.model, args.controller) {
        (Some(t), _, _) => (args.cfg.resolve()?, t.clone(), args.episode, file_name(t)),
        (None, Some(m), _) => {
            let (model, base) = colav_agent::load_model(m)?;
            let cfg = args.cfg.resolve_with(base, |_| {})?;
            colav_agent::check_fits(&model, &cfg)?;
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

pub(crate) fn view(args: ViewArgs) -> Result<()> {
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
            let (model, base) = colav_agent::load_model(m)?;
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
            colav_agent::check_fits(model, &cfg)?;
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
