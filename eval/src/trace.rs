//! Per-step CSV traces of episodes, one row per step, with a header naming each column.

use std::io::{BufWriter, Write};

use colav_env::{ACT_DIM, ComauEnv, StepInfo};
use colav_episode::Observer;

/// The columns of a trace, in order: a1-a6 the agent's action, c1-c6 the normalised command the
/// arm took, `changed_by` the stage of the safety layer that made them differ
/// ([`colav_env::Intervention::code`]: 0 none, 1 filter, 2 gate, 3 limits, 4 evade, 5 brake),
/// `arm_speed` the largest joint speed after the step (rad/s) and `sp_margin` the separation's
/// margin over ISO's S_p (metres).
pub const COLUMNS: [&str; 48] = [
    "episode",
    "step",
    "q1",
    "q2",
    "q3",
    "q4",
    "q5",
    "q6",
    "qd1",
    "qd2",
    "qd3",
    "qd4",
    "qd5",
    "qd6",
    "a1",
    "a2",
    "a3",
    "a4",
    "a5",
    "a6",
    "tip_x",
    "tip_y",
    "tip_z",
    "target_x",
    "target_y",
    "target_z",
    "obst_x",
    "obst_y",
    "obst_z",
    "obst_vx",
    "obst_vy",
    "obst_vz",
    "d_target",
    "d_obstacle",
    "r_target",
    "r_action",
    "r_obstacle",
    "reward",
    "collided",
    "c1",
    "c2",
    "c3",
    "c4",
    "c5",
    "c6",
    "changed_by",
    "arm_speed",
    "sp_margin",
];

/// A CSV trace being written; as an episode [`Observer`] it writes a row per step.
pub struct Trace {
    out: BufWriter<Box<dyn Write + Send>>,
    origin: String,
    episode: u32,
}

impl Trace {
    /// Starts a trace on `out` by writing its header.
    pub fn new(out: Box<dyn Write + Send>) -> std::io::Result<Self> {
        let mut out = BufWriter::new(out);
        writeln!(out, "{}", COLUMNS.join(","))?;
        Ok(Self { out, origin: "trace".into(), episode: 0 })
    }

    /// Creates (or truncates) a trace file; its errors name it.
    pub fn create(path: &std::path::Path) -> std::io::Result<Self> {
        let origin = format!("trace {}", path.display());
        let named = |e: std::io::Error| std::io::Error::new(e.kind(), format!("{origin}: {e}"));
        let mut t =
            Self::new(Box::new(std::fs::File::create(path).map_err(named)?)).map_err(named)?;
        t.origin = origin;
        Ok(t)
    }

    fn named(&self, e: std::io::Error) -> std::io::Error {
        std::io::Error::new(e.kind(), format!("{}: {e}", self.origin))
    }

    /// Writes the row of the step that just ended in `env` after `action`.
    pub fn row(
        &mut self,
        episode: u32,
        env: &ComauEnv,
        action: &[f64; ACT_DIM],
        info: &StepInfo,
    ) -> std::io::Result<()> {
        let o = &mut self.out;
        write!(o, "{},{}", episode, env.steps())?;
        for v in env.q().iter().chain(env.qd()).chain(action) {
            write!(o, ",{v}")?;
        }
        let (po, vo) = env.obstacle_state();
        for v in [env.tip(), env.target(), po, vo] {
            write!(o, ",{},{},{}", v.x, v.y, v.z)?;
        }
        let t = &info.terms;
        write!(
            o,
            ",{},{},{},{},{},{},{}",
            info.d_target,
            info.d_obstacle,
            t.target,
            t.action,
            t.obstacle,
            info.reward,
            info.collided as u8
        )?;
        for c in &info.command {
            write!(o, ",{c}")?;
        }
        let by = info.intervention.code();
        writeln!(o, ",{by},{},{}", info.arm_speed, info.separation_margin)
    }

    /// Flushes buffered rows.
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush().map_err(|e| self.named(e))
    }
}

impl Observer<ComauEnv> for Trace {
    fn on_reset(&mut self, episode: u64, _: &ComauEnv) -> std::io::Result<()> {
        self.episode = episode as u32;
        Ok(())
    }

    fn on_step(&mut self, env: &ComauEnv, action: &[f64], info: &StepInfo) -> std::io::Result<()> {
        let a: [f64; ACT_DIM] = std::array::from_fn(|i| action[i]);
        self.row(self.episode, env, &a, info).map_err(|e| self.named(e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::{Arc, Mutex};

    #[derive(Clone, Default)]
    struct Shared(Arc<Mutex<Vec<u8>>>);
    impl Write for Shared {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn rows_have_one_field_per_column_and_match_the_step() {
        let buf = Shared::default();
        let mut t = Trace::new(Box::new(buf.clone())).unwrap();
        let mut env = ComauEnv::new(&colav_config::Config::default().scene()).unwrap();
        env.reset(9);
        let a = [0.5, -0.25, 0.0, 0.125, 0.0, -1.0];
        let mut infos = Vec::new();
        for _ in 0..3 {
            let info = env.step(&a);
            t.row(7, &env, &a, &info).unwrap();
            infos.push(info);
        }
        t.flush().unwrap();
        let text = String::from_utf8(buf.0.lock().unwrap().clone()).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 4);
        assert_eq!(lines[0].split(',').collect::<Vec<_>>(), COLUMNS.to_vec());
        for (k, line) in lines[1..].iter().enumerate() {
            let f: Vec<&str> = line.split(',').collect();
            assert_eq!(f.len(), COLUMNS.len());
            let col = |name: &str| f[COLUMNS.iter().position(|c| *c == name).unwrap()];
            assert_eq!(col("episode"), "7");
            assert_eq!(col("step"), (k + 1).to_string());
            assert_eq!(col("a4").parse::<f64>().unwrap(), 0.125);
            assert_eq!(col("reward").parse::<f64>().unwrap(), infos[k].reward);
            assert_eq!(col("d_target").parse::<f64>().unwrap(), infos[k].d_target);
        }
    }
}
