//! `colav`: trains and evaluates collision-avoiding reaching on a COMAU SMART3-S2.
//! This binary only parses arguments and dispatches to the library crates.
// The argument structs' doc comments (flags.rs) are the `--help` text, written for a terminal
// (`<seed>`, `[safety]`), not rustdoc markup.
#![allow(rustdoc::invalid_html_tags, rustdoc::broken_intra_doc_links)]

mod bench;
mod evaluation;
mod flags;
mod processes;
mod serving;
mod show;
mod suite;
mod training;

use crate::flags::{BenchCommand, Cli, Command};
use anyhow::Result;
use clap::Parser;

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
        std::process::exit(if no_learner(&e) { 3 } else { 1 });
    }
}

/// Whether `e` says that no learner answered: as for a learner that went,
/// scripts/remote-actors.sh does not restart such an actor.
fn no_learner(e: &anyhow::Error) -> bool {
    #[cfg(feature = "remote")]
    {
        use colav_remote::RemoteError::NoLearner;
        e.chain().any(|c| {
            matches!(c.downcast_ref(), Some(NoLearner { .. }))
                || matches!(
                    c.downcast_ref(),
                    Some(colav_actor::ActorError::Remote(NoLearner { .. }))
                )
        })
    }
    #[cfg(not(feature = "remote"))]
    {
        let _ = e;
        false
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Config { cfg, run: None, get: Some(key) } => {
            println!("{}", cfg.resolve()?.config().value(&key)?)
        }
        Command::Config { cfg, run: None, get: None } => print!("{}", cfg.resolve()?.to_toml()),
        Command::Config { cfg, run: Some(dir), .. } => {
            colav_run::RunDir::new(dir).write_config(cfg.resolve()?.config())?
        }
        Command::Baseline(args) => evaluation::baseline(args)?,
        Command::TrainSync(args) => training::train_sync(args)?,
        Command::Eval(args) => evaluation::eval(args)?,
        Command::Export(args) => evaluation::export(args)?,
        Command::Serve(args) => serving::serve(args)?,
        Command::Learner(args) => processes::learner(args)?,
        Command::Actor(args) => processes::actor(args)?,
        Command::Bench {
            what: BenchCommand::Learner { updates, repeats, batch, threads, json, cfg },
        } => bench::learner(cfg.resolve()?.config(), updates, repeats, &batch, &threads, json)?,
        Command::Bench {
            what: BenchCommand::Transport { batches, repeats, echoes, zenoh, peer_netns, json },
        } => bench::transport((batches, repeats, echoes), zenoh, peer_netns, json)?,
        Command::Bench {
            what: BenchCommand::TransportPeer { run_id, batches, repeats, echoes, zenoh },
        } => bench::transport_peer(&run_id, (batches, repeats, echoes), zenoh)?,
        Command::Bench { what: BenchCommand::Checkpoint { transitions, repeats, dir, json } } => {
            bench::checkpoint(transitions, repeats, &dir, json)?
        }
        Command::Finish { run, no_eval } => training::finish(&run, no_eval)?,
        Command::Plot(args) => show::plot(args)?,
        Command::Render(args) => show::render(args)?,
        Command::View(args) => show::view(args)?,
        Command::Cleanup { run_id } => {
            colav_shm_types::check_run_id(&run_id)?;
            let n = colav_shm_types::remove_domain_files(&run_id);
            tracing::info!(run_id, removed = n, "removed the run's shared-memory files");
        }
        Command::Bench { what: BenchCommand::Env { episodes, repeats, json, cfg } } => {
            bench::env(&cfg.resolve()?, episodes, repeats, json)?
        }
        Command::Bench { what: BenchCommand::Shield(args) } => bench::shield(&args)?,
        Command::Bench { what: BenchCommand::Serve { model, episodes, repeats, json, cfg } } => {
            serving::bench(&model, &cfg, episodes, repeats, json)?
        }
        Command::Bench { what: BenchCommand::Safety(args) } => bench::safety(&args)?,
    }
    Ok(())
}
