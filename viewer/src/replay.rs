//! A trace (`--trace` of eval, baseline or render, or the viewer's own `--record`) played back
//! row by row.

use std::path::Path;

use colav_env::robot::{self, Frames};
use colav_plot::{PlotError, Table};
use nalgebra::Vector3;

use crate::live::scene_state;
use crate::protocol::{RewardFrame, State, finite};

/// One row of a trace, as the page needs it.
#[derive(Debug, Clone)]
struct Row {
    episode: u64,
    step: u32,
    q: [f64; 6],
    action: [f64; 6],
    target: Vector3<f64>,
    obstacle: Vector3<f64>,
    obstacle_vel: Vector3<f64>,
    d_target: f64,
    d_obstacle: f64,
    reward: RewardFrame,
    collided: bool,
}

/// A trace and the row shown.
pub struct Replay {
    rows: Vec<Row>,
    radius: f64,
    obstacle: bool,
    /// The row shown.
    pub at: usize,
}

impl Replay {
    /// Reads `path`; `radius` is the obstacle's (traces do not hold it), `obstacle` whether
    /// the scene has one.
    pub fn read(path: &Path, radius: f64, obstacle: bool) -> Result<Self, PlotError> {
        let t = Table::read_numbers(path, &[])?;
        let col = |name: &str| t.column(name);
        let many = |prefix: &str| -> Result<Vec<Vec<f64>>, PlotError> {
            (1..=6).map(|j| col(&format!("{prefix}{j}"))).collect()
        };
        let v3 = |p: &str| -> Result<[Vec<f64>; 3], PlotError> {
            Ok([col(&format!("{p}_x"))?, col(&format!("{p}_y"))?, col(&format!("{p}_z"))?])
        };
        let (q, a) = (many("q")?, many("a")?);
        let (target, obst) = (v3("target")?, v3("obst")?);
        let vel = [col("obst_vx")?, col("obst_vy")?, col("obst_vz")?];
        let (episode, step) = (col("episode")?, col("step")?);
        let (d_t, d_o, hit) = (col("d_target")?, col("d_obstacle")?, col("collided")?);
        let (r_t, r_a, r_o, r) =
            (col("r_target")?, col("r_action")?, col("r_obstacle")?, col("reward")?);
        let at = |c: &[Vec<f64>; 3], i: usize| Vector3::new(c[0][i], c[1][i], c[2][i]);
        let rows: Vec<Row> = (0..t.len())
            .map(|i| Row {
                episode: episode[i] as u64,
                step: step[i] as u32,
                q: std::array::from_fn(|j| q[j][i]),
                action: std::array::from_fn(|j| a[j][i]),
                target: at(&target, i),
                obstacle: at(&obst, i),
                obstacle_vel: at(&vel, i),
                d_target: d_t[i],
                d_obstacle: d_o[i],
                reward: RewardFrame {
                    total: r[i],
                    target: r_t[i],
                    action: r_a[i],
                    obstacle: r_o[i],
                },
                collided: hit[i] != 0.0,
            })
            .collect();
        if rows.is_empty() {
            let message = "the trace has no rows".into();
            return Err(PlotError::Data { path: path.display().to_string(), message });
        }
        Ok(Replay { rows, radius, obstacle, at: 0 })
    }

    /// How many rows.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether it has none (never: [`Replay::read`] refuses an empty trace).
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// Shows the next row; after the last, the first again.
    pub fn advance(&mut self) {
        self.at = (self.at + 1) % self.rows.len();
    }

    /// Shows row `frame`.
    pub fn seek(&mut self, frame: usize) -> Result<(), String> {
        if frame >= self.rows.len() {
            return Err(format!(
                "seek: frame {frame} is past the trace's {} rows",
                self.rows.len()
            ));
        }
        self.at = frame;
        Ok(())
    }

    /// The row shown, as the page draws it.
    pub fn state(&self, paused: bool, speed: f64) -> State {
        let row = &self.rows[self.at];
        let frames = Frames::at(&row.q);
        let obstacle = self.obstacle.then_some((row.obstacle, row.obstacle_vel));
        let mut s =
            scene_state(&robot::capsules(&frames), frames.tip(), row.target, obstacle, self.radius);
        s.episode = row.episode;
        s.step = row.step;
        s.q = row.q;
        s.action = row.action;
        s.d_target = row.d_target;
        s.clearance = finite(row.d_obstacle);
        s.reward = row.reward;
        s.collided = row.collided;
        s.paused = paused;
        s.speed = speed;
        s.frame = Some(self.at);
        s
    }
}
