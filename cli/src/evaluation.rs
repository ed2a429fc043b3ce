//! Evaluations: a model's greedy policy, a classic controller, and the shared printing of their reports.

use crate::flags::{BaselineArgs, EvalArgs, ExportArgs, Weights};
use crate::suite;
use anyhow::Result;
use colav_config::{Config, EnvKind};

pub(crate) fn eval(args: EvalArgs) -> Result<()> {
    let (model, base) = colav_agent::load_model(&args.model)?;
    let cfg = args.cfg.resolve_with(base, |_| {})?;
    colav_agent::check_fits(&model, &cfg)?;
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

pub(crate) fn export(args: ExportArgs) -> Result<()> {
    let (model, cfg) = colav_agent::load_model(&args.model)?;
    colav_agent::check_fits(&model, &cfg)?;
    let source = colav_export::Source {
        layout: &model.layout,
        params: args.weights.params(&model),
        path: &args.model,
        weights: args.weights.name(),
        metadata: &model.extra,
    };
    let done = colav_export::export(&cfg, source, &args.out)?;
    println!(
        "wrote {} and {} ({} weights, sha256 {})",
        done.onnx.display(),
        done.contract.display(),
        args.weights.name(),
        done.weights_sha256
    );
    Ok(())
}

/// Evaluates a model after training on the fixed episodes, writes `eval.json` into the run
/// directory and returns the text to print.
pub(crate) fn evaluate_model(
    cfg: &Config,
    model: &colav_naf::model::Model,
    run: &colav_run::RunDir,
) -> Result<String> {
    let mut policy = Weights::Average.of(model);
    let (episodes, seed) = (cfg.run.eval_episodes, cfg.run.eval_seed);
    let name = colav_run::EVAL_SUMMARY;
    Ok(match cfg.env.kind {
        EnvKind::Comau => {
            let path = run.file(colav_run::MODEL).display().to_string();
            let r = colav_eval::evaluate_policy(cfg, &mut policy, &path, episodes, seed, None)?;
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

pub(crate) fn baseline(args: BaselineArgs) -> Result<()> {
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
        seed = colav_env::derive_seed(cfg.run.seed, colav_agent::seeds::DEMOS);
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

/// Refuses to run a classic controller through a residual task (`env.residual`), where its
/// action would be taken as a correction to a controller's and so added to one.
pub(crate) fn ensure_controller_acts_alone(cfg: &Config, command: &str) -> Result<()> {
    anyhow::ensure!(
        cfg.env.residual == colav_config::Residual::None,
        "colav {command} runs a controller alone, but env.residual = {r} makes every action a \
         correction to the {r} controller's: leave env.residual at none",
        r = cfg.env.residual
    );
    Ok(())
}
