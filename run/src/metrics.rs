//! `metrics.csv` (docs/design.md §6): one row per finished episode and learner rows, under one
//! header; fields that do not apply to a row are left empty.

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// The columns of `metrics.csv`.
pub const COLUMNS: &str = "kind,time_s,actor,episode,steps,return,final_distance,min_distance,min_clearance,collided,policy_version,updates,loss,mean_q,updates_per_s,replay_size,inserts_per_s,policy_lag";

/// A finished episode.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EpisodeRow {
    /// Actor that ran it (0 in synchronous training).
    pub actor: u32,
    /// Episode index within that actor.
    pub episode: u64,
    /// Steps taken.
    pub steps: u32,
    /// Sum of unscaled rewards.
    pub ret: f64,
    /// Final tip-target distance, metres; `None` for a task without the arm (Pendulum: no
    /// target, no obstacle), whose field is then left empty.
    pub final_distance: Option<f64>,
    /// Smallest tip-target distance, metres; `None` as `final_distance`.
    pub min_distance: Option<f64>,
    /// Smallest arm-obstacle clearance, metres; `None` as `final_distance`.
    pub min_clearance: Option<f64>,
    /// Any collision.
    pub collided: bool,
    /// Version of the policy that acted.
    pub policy_version: u64,
}

impl EpisodeRow {
    /// The row of episode `episode` of `actor`, begun with weights of version `version`.
    pub fn new(actor: u32, episode: u64, s: &colav_episode::EpisodeStats, version: u64) -> Self {
        Self {
            actor,
            episode,
            steps: s.steps,
            ret: s.ret,
            final_distance: Some(s.final_distance),
            min_distance: Some(s.min_distance),
            min_clearance: Some(s.min_clearance),
            collided: s.collided(),
            policy_version: version,
        }
    }

    /// The row of a task without the arm: its distance and clearance fields left empty, as
    /// fields that do not apply are.
    pub fn without_arm(self) -> Self {
        Self { final_distance: None, min_distance: None, min_clearance: None, ..self }
    }
}

/// A field that may not apply: empty where it does not, the number (a NaN too, which readers
/// then refuse) where it does.
pub fn field(x: Option<f64>) -> String {
    x.map(|x| x.to_string()).unwrap_or_default()
}

/// The learner's state at one moment.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LearnerRow {
    /// Updates so far.
    pub updates: u64,
    /// Mean loss of the updates since the last row: the TD loss, plus the mu penalty and the
    /// cloning term when they are on.
    pub loss: f64,
    /// Mean Q since the last row.
    pub mean_q: f64,
    /// Updates per second since the last row.
    pub updates_per_s: f64,
    /// Transitions in the replay buffer.
    pub replay_size: u64,
    /// Transitions inserted per second since the last row.
    pub inserts_per_s: f64,
    /// Newest policy version minus the version that acted in the latest data, in versions.
    pub policy_lag: f64,
}

/// Opens `path` for appending after cutting it back to its first `len` bytes.
pub fn reopen_at(path: &Path, len: u64) -> std::io::Result<BufWriter<std::fs::File>> {
    let f = std::fs::OpenOptions::new().write(true).open(path)?;
    let have = f.metadata()?.len();
    if have < len {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("it has {have} bytes, fewer than the {len} the checkpoint covers"),
        ));
    }
    f.set_len(len)?;
    drop(f);
    Ok(BufWriter::new(std::fs::OpenOptions::new().append(true).open(path)?))
}

/// Writes `metrics.csv`.
#[derive(Debug)]
pub struct Metrics {
    path: PathBuf,
    out: BufWriter<std::fs::File>,
    start: std::time::Instant,
    offset: f64,
}

impl Metrics {
    /// Creates the file and writes its header.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        let mut out = BufWriter::new(std::fs::File::create(path)?);
        writeln!(out, "{COLUMNS}")?;
        Ok(Self { path: path.to_path_buf(), out, start: std::time::Instant::now(), offset: 0.0 })
    }

    /// Goes on with a resumed run's file: its first `len` bytes kept, the clock going on from
    /// `seconds`.
    pub fn reopen(path: &Path, len: u64, seconds: f64) -> std::io::Result<Self> {
        let out = reopen_at(path, len)?;
        Ok(Self {
            path: path.to_path_buf(),
            out,
            start: std::time::Instant::now(),
            offset: seconds,
        })
    }

    /// The file it writes.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Seconds on the file's clock.
    pub fn seconds(&self) -> f64 {
        self.offset + self.start.elapsed().as_secs_f64()
    }

    /// Appends an episode row.
    pub fn episode(&mut self, r: &EpisodeRow) -> std::io::Result<()> {
        writeln!(
            self.out,
            "episode,{:.3},{},{},{},{},{},{},{},{},{},,,,,,,",
            self.seconds(),
            r.actor,
            r.episode,
            r.steps,
            r.ret,
            field(r.final_distance),
            field(r.min_distance),
            field(r.min_clearance),
            r.collided as u8,
            r.policy_version
        )
    }

    /// Appends a learner row.
    pub fn learner(&mut self, r: &LearnerRow) -> std::io::Result<()> {
        writeln!(
            self.out,
            "learner,{:.3},,,,,,,,,,{},{},{},{:.1},{},{:.1},{}",
            self.seconds(),
            r.updates,
            r.loss,
            r.mean_q,
            r.updates_per_s,
            r.replay_size,
            r.inserts_per_s,
            r.policy_lag
        )
    }

    /// Flushes to disk.
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}
