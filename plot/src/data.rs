//! The CSV files the charts read: a header naming the columns, numbers below (empty fields are
//! NaN), as colav writes them; a field in double quotes may hold commas (Python's csv module
//! quotes the CPU's name in the peers experiment's file).

use std::path::Path;

use crate::PlotError;

/// Columns where +inf is a value: the clearance to an obstacle that is not there.
const INFINITE_ALLOWED: [&str; 2] = ["min_clearance", "d_obstacle"];

/// A CSV file as columns of numbers, and its first column as text (a row's kind).
pub struct Table {
    path: String,
    header: Vec<String>,
    rows: Vec<Vec<String>>,
    kinds: Vec<String>,
    /// The rows as read, for [`Table::text`].
    lines: Vec<String>,
}

/// A CSV line's fields, a field in double quotes taken whole and without its quotes.
fn split(line: &str) -> Vec<String> {
    if !line.contains('"') {
        return line.split(',').map(str::to_string).collect();
    }
    let (mut out, mut field, mut quoted) = (Vec::new(), String::new(), false);
    for c in line.chars() {
        match c {
            '"' => quoted = !quoted,
            ',' if !quoted => out.push(std::mem::take(&mut field)),
            c => field.push(c),
        }
    }
    out.push(field);
    out
}

impl Table {
    /// Reads `path`.
    pub fn read(path: &Path) -> Result<Self, PlotError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|source| PlotError::Io { path: name.clone(), source })?;
        let mut lines = text.lines();
        let header: Vec<String> = lines
            .next()
            .ok_or_else(|| PlotError::Data { path: name.clone(), message: "empty file".into() })?
            .split(',')
            .map(str::to_string)
            .collect();
        let mut rows = Vec::new();
        let mut kinds = Vec::new();
        let mut raw = Vec::new();
        for l in lines.filter(|l| !l.is_empty()) {
            let f = split(l);
            kinds.push(f[0].clone());
            rows.push(f.iter().map(|f| f.trim().to_string()).collect());
            raw.push(l.to_string());
        }
        Ok(Self { path: name, header, rows, kinds, lines: raw })
    }

    /// Reads `path` and checks that every column but `text` ones holds numbers only (see
    /// [`Table::column`]): a file that would draw a NaN, an infinity or a typo is refused,
    /// naming its line and column.
    pub fn read_numbers(path: &Path, text: &[&str]) -> Result<Self, PlotError> {
        let t = Self::read(path)?;
        for name in t.header.iter().filter(|h| !text.contains(&h.as_str())) {
            t.column(name)?;
        }
        Ok(t)
    }

    /// Column `name` as text, one value per row.
    pub fn text(&self, name: &str) -> Result<Vec<String>, PlotError> {
        let i = self.index(name)?;
        Ok(self.lines.iter().map(|l| split(l).into_iter().nth(i).unwrap_or_default()).collect())
    }

    fn index(&self, name: &str) -> Result<usize, PlotError> {
        self.header.iter().position(|h| h == name).ok_or_else(|| PlotError::Data {
            path: self.path.clone(),
            message: format!("no column `{name}`"),
        })
    }

    /// Column `name`, one value per row: NaN where a row leaves it empty (a row of another
    /// kind); an error naming the row and column where a field is not a finite number (+inf
    /// is one only for an absent obstacle's clearance).
    pub fn column(&self, name: &str) -> Result<Vec<f64>, PlotError> {
        let i = self.index(name)?;
        let infinite_ok = INFINITE_ALLOWED.contains(&name);
        self.rows
            .iter()
            .enumerate()
            .map(|(r, row)| {
                let field = row.get(i).map_or("", String::as_str);
                if field.is_empty() {
                    return Ok(f64::NAN);
                }
                match field.parse::<f64>() {
                    Ok(x) if x.is_finite() || (infinite_ok && x == f64::INFINITY) => Ok(x),
                    _ => Err(PlotError::Data {
                        path: self.path.clone(),
                        // Line 1 is the header.
                        message: format!(
                            "line {}, column `{name}`: `{field}` is not a finite number",
                            r + 2
                        ),
                    }),
                }
            })
            .collect()
    }

    /// The first column of each row, as text.
    pub fn kinds(&self) -> &[String] {
        &self.kinds
    }

    /// Rows.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// The rows of episode `episode` of a trace (its first episode if `None`), and the
    /// episode's number; an error naming the file if it has none.
    pub fn episode_rows(&self, episode: Option<u64>) -> Result<(u64, Vec<usize>), PlotError> {
        let ep = self.column("episode")?;
        let k = episode.map(|e| e as f64).unwrap_or_else(|| ep.first().copied().unwrap_or(0.0));
        let rows: Vec<usize> = (0..ep.len()).filter(|&i| ep[i] == k).collect();
        if rows.is_empty() {
            let message = format!("no episode {k} (the file has {} rows)", ep.len());
            return Err(PlotError::Data { path: self.path.clone(), message });
        }
        Ok((k as u64, rows))
    }

    /// Whether it has no rows.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }
}

/// `metrics.csv`: episode rows and learner rows.
pub struct Metrics {
    table: Table,
}

impl Metrics {
    /// Reads a run's `metrics.csv`.
    pub fn read(path: &Path) -> Result<Self, PlotError> {
        let table = Table::read_numbers(path, &["kind"])?;
        if !table.kinds.iter().any(|k| k == "episode") {
            return Err(PlotError::Data {
                path: table.path.clone(),
                message: "no episode has finished yet".into(),
            });
        }
        Ok(Self { table })
    }

    fn of_kind(&self, kind: &str, column: &str) -> Result<Vec<f64>, PlotError> {
        let c = self.table.column(column)?;
        Ok(self.table.kinds.iter().zip(c).filter(|(k, _)| *k == kind).map(|(_, v)| v).collect())
    }

    /// (n, return) of the n-th episode finished.
    pub fn returns(&self) -> Vec<(f64, f64)> {
        let r = self.of_kind("episode", "return").unwrap_or_default();
        r.into_iter().enumerate().map(|(i, v)| (i as f64 + 1.0, v)).collect()
    }

    /// (episodes finished, mean loss) of each learner row that reports a loss: train-sync
    /// writes one per episode, the learner one per `learner.metrics_seconds`, placed at the
    /// number of episodes finished by then.
    pub fn loss_by_episode(&self) -> Vec<(f64, f64)> {
        let Ok(loss) = self.table.column("loss") else {
            return Vec::new();
        };
        let mut done = 0.0;
        let mut out = Vec::new();
        for (k, l) in self.table.kinds.iter().zip(&loss) {
            match k.as_str() {
                "episode" => done += 1.0,
                "learner" if l.is_finite() && *l != 0.0 && done > 0.0 => out.push((done, *l)),
                _ => {}
            }
        }
        out
    }
}

/// `eval_curve.csv`.
pub struct Curve {
    table: Table,
}

impl Curve {
    /// Reads a run's `eval_curve.csv`.
    pub fn read(path: &Path) -> Result<Self, PlotError> {
        let table = Table::read_numbers(path, &[])?;
        if table.is_empty() {
            return Err(PlotError::Data {
                path: table.path.clone(),
                message: "no point yet".into(),
            });
        }
        Ok(Self { table })
    }

    /// (episode, value) of column `name`.
    pub fn column(&self, name: &str) -> Result<Vec<(f64, f64)>, PlotError> {
        let x = self.table.column("episode")?;
        Ok(x.into_iter().zip(self.table.column(name)?).collect())
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.table.len()
    }

    /// Whether it has no points.
    pub fn is_empty(&self) -> bool {
        self.table.is_empty()
    }
}
