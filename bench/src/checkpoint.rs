//! What a checkpoint costs with a full replay buffer: the copy the learner takes (the only time
//! its updates stop; a thread writes the copy), the atomic write, and the restore of a resumed
//! run, all through the code the learner and train-sync use.

use std::path::Path;
use std::time::Instant;

use colav_agent::replay::Replay;
use colav_config::Config;
use colav_train::checkpoint::{self, LEARNER_KIND};
use rand::{RngExt, SeedableRng};
use serde::Serialize;

use crate::Summary;

/// The measurements, in seconds, and the file's size.
#[derive(Debug, Clone, Serialize)]
pub struct CheckpointBench {
    /// Transitions held.
    pub transitions: usize,
    /// Bytes of `checkpoint.safetensors`.
    pub bytes: u64,
    /// Copying model and replay buffer: the learner's stall.
    pub stall_s: Summary,
    /// Writing the file (fsync and rename included), on the writer's thread.
    pub write_s: Summary,
    /// Reading and checking the file and rebuilding the buffer.
    pub restore_s: Summary,
}

/// A buffer of `n` transitions (full, its ring wrapped) with random contents.
fn full_replay(n: usize, obs: usize, act: usize) -> Replay {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(1);
    let mut r = Replay::new(n, obs, act);
    let (mut o, mut a, mut o2) = (vec![0f32; obs], vec![0f32; act], vec![0f32; obs]);
    for k in 0..n + n / 3 {
        o.iter_mut().chain(a.iter_mut()).chain(o2.iter_mut()).for_each(|x| *x = rng.random());
        r.push(&o, &a, -rng.random::<f32>(), &o2, k % 97 == 0);
    }
    r
}

/// Checkpoints of the default network with `transitions` held, `repeats` times, in `dir`.
pub fn checkpoint(
    transitions: usize,
    repeats: u32,
    dir: &Path,
) -> Result<CheckpointBench, checkpoint::CheckpointError> {
    let mut cfg = Config::default();
    cfg.naf.replay_capacity = transitions;
    let colav_agent::Learning { agent, sgd, .. } = colav_agent::Learning::fresh(&cfg);
    let layout = agent.layout().clone();
    let replay = full_replay(transitions, layout.obs_dim, layout.act_dim);
    let path = dir.join(colav_run::CHECKPOINT);
    let (mut stall, mut write, mut restore) = (Vec::new(), Vec::new(), Vec::new());
    let state = sgd.state();
    for _ in 0..repeats {
        let t = Instant::now();
        let model = colav_agent::model_of(&agent, &cfg, &[]);
        let image = replay.image();
        stall.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        checkpoint::save(&path, LEARNER_KIND, &model, &image, &state)?;
        write.push(t.elapsed().as_secs_f64());
        drop(image);
        let t = Instant::now();
        let ck = checkpoint::load::<colav_agent::SgdState>(&path, LEARNER_KIND)?;
        let back = Replay::from_image(&ck.replay, transitions);
        restore.push(t.elapsed().as_secs_f64());
        assert_eq!(back.len(), replay.len());
    }
    let bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    let _ = std::fs::remove_file(&path);
    Ok(CheckpointBench {
        transitions,
        bytes,
        stall_s: Summary::of("copy for the writer (s)", stall),
        write_s: Summary::of("atomic write (s)", write),
        restore_s: Summary::of("load and rebuild (s)", restore),
    })
}
