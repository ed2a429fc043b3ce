//! The files of a run directory (docs/design.md §6), owned in one place: their names, creating
//! a run (refused where one already is, before anything is written), reopening one to resume
//! it, the atomic writes of its configuration and summaries, and `metrics.csv`. train-sync,
//! the learner, the CLI and the viewer all reach a run's files through [`RunDir`].

pub mod metrics;

use std::path::{Path, PathBuf};

pub use metrics::{EpisodeRow, LearnerRow, Metrics};

/// `config.toml`: the run's whole resolved configuration.
pub const CONFIG: &str = "config.toml";
/// `metrics.csv`: episode and learner rows ([`metrics`]).
pub const METRICS: &str = "metrics.csv";
/// `model.safetensors`: the final model.
pub const MODEL: &str = "model.safetensors";
/// `replay.safetensors`: the final replay buffer.
pub const REPLAY: &str = "replay.safetensors";
/// `checkpoint.safetensors`: everything a run needs to go on.
pub const CHECKPOINT: &str = "checkpoint.safetensors";
/// `learner.json`: the learner process's summary.
pub const LEARNER_SUMMARY: &str = "learner.json";
/// `train.json`: train-sync's summary.
pub const TRAIN_SUMMARY: &str = "train.json";
/// `eval.json`: the final policy on the evaluation episodes.
pub const EVAL_SUMMARY: &str = "eval.json";
/// `eval_curve.csv`: train-sync's periodic evaluations.
pub const EVAL_CURVE: &str = "eval_curve.csv";
/// `training.png`: the training curves.
pub const TRAINING_PLOT: &str = "training.png";
/// `eval_curve.png`: train-sync's learning curve.
pub const EVAL_CURVE_PLOT: &str = "eval_curve.png";

/// Files whose presence means a directory already holds a run (a `config.toml` alone, as
/// launch.sh writes it before the learner starts, is not a run).
pub const RUN_FILES: [&str; 5] = [METRICS, MODEL, REPLAY, LEARNER_SUMMARY, CHECKPOINT];

/// Why a run directory could not be started, reopened or written.
#[derive(Debug, thiserror::Error)]
pub enum RunDirError {
    /// The directory already holds a run; nothing in it was touched.
    #[error(
        "{dir} already holds a run ({file} exists); nothing in it was changed: choose another --run, or continue it with --resume {dir}"
    )]
    Exists {
        /// The directory.
        dir: String,
        /// The file that shows it.
        file: &'static str,
    },
    /// The run's path is not a directory (a file, or a path through one).
    #[error(
        "{dir} is not a directory (a file is there, or on the way to it): choose another --run"
    )]
    NotADirectory {
        /// The path.
        dir: String,
    },
    /// A file could not be written.
    #[error("cannot write {path}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
}

/// The error of an I/O failure on `path`.
pub fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> RunDirError + '_ {
    move |source| RunDirError::Io { path: path.display().to_string(), source }
}

/// A run directory: where a run's files are, and the only writer of its configuration,
/// summaries and metrics.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunDir {
    dir: PathBuf,
}

impl RunDir {
    /// The run directory at `dir` (nothing is checked or made yet).
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        Self { dir: dir.into() }
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.dir
    }

    /// The path of one of its files (one of this crate's names).
    pub fn file(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    /// It holds no run yet (it may not exist): the check [`RunDir::create`] makes, alone, so
    /// that a caller can make it before it writes anything.
    pub fn check_fresh(&self) -> Result<(), RunDirError> {
        // The path, or the nearest part of it that exists, must be a directory.
        if let Some(up) = self.dir.ancestors().find(|a| a.exists())
            && !up.is_dir()
        {
            return Err(RunDirError::NotADirectory { dir: self.dir.display().to_string() });
        }
        match RUN_FILES.into_iter().find(|f| self.file(f).exists()) {
            Some(file) => Err(RunDirError::Exists { dir: self.dir.display().to_string(), file }),
            None => Ok(()),
        }
    }

    /// Starts a run as every training does: the folder, its `config.toml` and an empty
    /// `metrics.csv`, after [`RunDir::check_fresh`].
    pub fn create(&self, cfg: &colav_config::Config) -> Result<Metrics, RunDirError> {
        self.check_fresh()?;
        std::fs::create_dir_all(&self.dir).map_err(io_error(&self.dir))?;
        self.write_config(cfg)?;
        let path = self.file(METRICS);
        Metrics::create(&path).map_err(io_error(&path))
    }

    /// A resumed run's `metrics.csv`, cut back to the `bytes` its checkpoint covers (rows after
    /// them belong to episodes that run again), its clock going on from `seconds`; its
    /// `config.toml` follows `cfg`.
    pub fn reopen(
        &self,
        cfg: &colav_config::Config,
        bytes: u64,
        seconds: f64,
    ) -> Result<Metrics, RunDirError> {
        self.write_config(cfg)?;
        let path = self.file(METRICS);
        Metrics::reopen(&path, bytes, seconds).map_err(io_error(&path))
    }

    /// Writes `config.toml` atomically.
    pub fn write_config(&self, cfg: &colav_config::Config) -> Result<(), RunDirError> {
        self.write_atomic(CONFIG, cfg.to_toml().as_bytes())
    }

    /// Writes a summary (`learner.json`, `train.json`, `eval.json`) atomically, as pretty
    /// JSON.
    pub fn write_json(&self, name: &str, value: &impl serde::Serialize) -> Result<(), RunDirError> {
        let json = serde_json::to_string_pretty(value).expect("a summary serialises");
        self.write_atomic(name, format!("{json}\n").as_bytes())
    }

    /// Writes `name` whole to a temporary file and renames it over the old one, so that a
    /// failed write never leaves it truncated.
    fn write_atomic(&self, name: &str, bytes: &[u8]) -> Result<(), RunDirError> {
        let (path, tmp) = (self.file(name), self.file(&format!("{name}.tmp")));
        std::fs::write(&tmp, bytes).and_then(|()| std::fs::rename(&tmp, &path)).map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            io_error(&path)(e)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_is_refused_where_one_is_and_written_whole_where_none_is() {
        let tmp = tempfile::tempdir().unwrap();
        let run = RunDir::new(tmp.path().join("a"));
        // A config.toml alone (launch.sh's, before the learner starts) is not a run.
        std::fs::create_dir_all(run.path()).unwrap();
        std::fs::write(run.file(CONFIG), "old").unwrap();
        run.check_fresh().unwrap();
        let mut m = run.create(&colav_config::Config::default()).unwrap();
        m.flush().unwrap();
        let toml = std::fs::read_to_string(run.file(CONFIG)).unwrap();
        assert_eq!(colav_config::Config::from_toml_str(&toml, "test").unwrap(), Default::default());
        let e = run.create(&colav_config::Config::default()).unwrap_err().to_string();
        assert!(e.contains("metrics.csv exists"), "{e}");
        assert_eq!(std::fs::read_to_string(run.file(CONFIG)).unwrap(), toml, "untouched");
        run.write_json(EVAL_SUMMARY, &serde_json::json!({"reach_rate": 0.97})).unwrap();
        let back: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(run.file(EVAL_SUMMARY)).unwrap())
                .unwrap();
        assert_eq!(back["reach_rate"], 0.97);
        assert!(!run.file("eval.json.tmp").exists());
    }

    #[test]
    fn a_run_path_that_is_a_file_or_goes_through_one_is_refused_before_anything_is_written() {
        let root = tempfile::tempdir().unwrap();
        let file = root.path().join("notes.txt");
        std::fs::write(&file, "mine").unwrap();
        for dir in [file.clone(), file.join("run")] {
            let e = RunDir::new(&dir).check_fresh().unwrap_err().to_string();
            assert!(e.contains("is not a directory") && e.contains("--run"), "{e}");
        }
        assert_eq!(std::fs::read_to_string(&file).unwrap(), "mine");
        RunDir::new(root.path().join("a/b")).check_fresh().unwrap();
    }

    #[test]
    fn a_failed_write_leaves_the_old_file_and_no_temporary() {
        let tmp = tempfile::tempdir().unwrap();
        let run = RunDir::new(tmp.path());
        run.write_json(LEARNER_SUMMARY, &1).unwrap();
        // A directory where the temporary file would go: the write fails.
        std::fs::create_dir(run.file("learner.json.tmp")).unwrap();
        let e = run.write_json(LEARNER_SUMMARY, &2).unwrap_err().to_string();
        assert!(e.contains("learner.json"), "{e}");
        assert_eq!(std::fs::read_to_string(run.file(LEARNER_SUMMARY)).unwrap(), "1\n");
    }
}
