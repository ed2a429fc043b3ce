//! train-sync and finishing a run: the commands that train in this process.

use std::path::PathBuf;

use crate::evaluation::evaluate_model;
use crate::flags::TrainSyncArgs;
use anyhow::Result;
use colav_config::Config;

pub(crate) fn train_sync(args: TrainSyncArgs) -> Result<()> {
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
pub(crate) fn finish(dir: &std::path::Path, no_eval: bool) -> Result<()> {
    let run = colav_run::RunDir::new(dir);
    let model = colav_naf::model::Model::load(&run.file(colav_run::MODEL))?;
    if let Some(episode) = model.extra.get("policy_from_episode") {
        let reach = model.extra.get("policy_stop_reach").map_or("?", String::as_str);
        let under = match model.extra.get("policy_stop_behaviour_collisions") {
            Some(r) => format!(", collision rate under the stop behaviours {r}"),
            None => String::new(),
        };
        println!(
            "not solved on the stop episodes: the policy is the best the stop checks saw, after episode {episode} (stop reach {reach}{under})"
        );
    }
    if !no_eval {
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
