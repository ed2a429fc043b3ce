//! The processes of the actor-learner system that launch.sh starts: the learner and its actors.

use crate::flags::{ActorArgs, LearnerArgs};
use anyhow::Result;
use colav_config::Config;

pub(crate) fn learner(args: LearnerArgs) -> Result<()> {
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
    if let (Some(episode), Some(seconds)) = (s.solved_at_episode, s.solved_at_seconds) {
        println!("solved on the stop episodes after episode {episode}, {seconds:.1} s of training");
    }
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

/// A remote actor takes the learner's configuration unless given its own file, and learns from
/// it what its actor id did before (as --resume-from tells a local one).
#[cfg(feature = "remote")]
fn from_learner(
    args: &ActorArgs,
    endpoint: &str,
) -> Result<(Config, Option<colav_train::checkpoint::ActorResume>)> {
    use anyhow::Context;
    let wait = std::time::Duration::from_secs(30);
    let own_config = args.cfg.config.is_some();
    let names: &[&str] = if own_config { &["actors"] } else { &["actors", "config"] };
    let creds = match &args.credentials {
        Some(p) => Some(colav_remote::Credentials::read(p)?),
        None => None,
    };
    let docs =
        colav_remote::fetch(&args.run_id, endpoint, args.actor_id, names, wait, creds.as_ref())?;
    let base = match docs.get(1) {
        Some(text) => Config::from_toml_str(text, &format!("the learner at {endpoint}"))?,
        None => Config::default(),
    };
    let past: std::collections::BTreeMap<u32, colav_train::checkpoint::ActorResume> =
        serde_json::from_str(&docs[0]).context("the learner's record of its actors")?;
    Ok((base, past.get(&args.actor_id).copied()))
}

#[cfg(not(feature = "remote"))]
fn from_learner(
    _: &ActorArgs,
    _: &str,
) -> Result<(Config, Option<colav_train::checkpoint::ActorResume>)> {
    anyhow::bail!("--connect: {}", colav_shm_types::REMOTE_NOT_BUILT)
}

pub(crate) fn actor(args: ActorArgs) -> Result<()> {
    if let Some(parent) = args.die_with_parent {
        die_with_parent(parent)?;
    }
    let (base, remote_past) = match &args.connect {
        Some(endpoint) => from_learner(&args, endpoint)?,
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
