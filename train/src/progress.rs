//! Progress of long work on stderr: a redrawn bar on a terminal, a log line every tenth of
//! the work elsewhere (so logs of CI and background runs stay readable).

use std::io::{IsTerminal, Write};
use std::time::Instant;

/// A progress display for `total` units.
pub struct Progress {
    total: u64,
    start: Instant,
    tty: bool,
    enabled: bool,
    next_log: u64,
    first: u64,
}

impl Progress {
    /// A display; `enabled = false` shows nothing.
    pub fn new(total: u64, enabled: bool) -> Self {
        Self {
            total: total.max(1),
            start: Instant::now(),
            tty: std::io::stderr().is_terminal(),
            enabled,
            next_log: 0,
            first: 0,
        }
    }

    /// The same, for work resumed with `done` units already finished (the rate counts from
    /// here).
    pub fn resumed(mut self, done: u64) -> Self {
        (self.first, self.next_log) = (done, done);
        self
    }

    /// Shows `done` units finished with a status text.
    pub fn update(&mut self, done: u64, status: &str) {
        if !self.enabled {
            return;
        }
        let elapsed = self.start.elapsed().as_secs_f64();
        let eta = if done > self.first {
            elapsed * (self.total - done.min(self.total)) as f64 / (done - self.first) as f64
        } else {
            0.0
        };
        if self.tty {
            let width = 24;
            let filled = (width as u64 * done / self.total) as usize;
            eprint!(
                "\r[{}{}] {done}/{} {status} | {:.0}s, eta {:.0}s\x1b[K",
                "#".repeat(filled),
                " ".repeat(width - filled),
                self.total,
                elapsed,
                eta
            );
            let _ = std::io::stderr().flush();
        } else if done >= self.next_log || done == self.total {
            let (total, elapsed_s, eta_s) = (self.total, elapsed.round(), eta.round());
            tracing::info!(done, total, elapsed_s, eta_s, "{status}");
            self.next_log = done + (self.total / 10).max(1);
        }
    }

    /// Ends the bar's line.
    pub fn finish(&self) {
        if self.enabled && self.tty {
            eprintln!();
        }
    }
}
