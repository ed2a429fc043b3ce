//! Is the task solvable? For each evaluation target, searches (random restarts + damped least
//! squares IK) for a pose with the tip on the target whose every capsule stays clear of the
//! whole volume the obstacle sweeps along its path, and reports the best clearance found.
//! Run: `cargo run --release -p colav-research --example feasibility [setting]`

use colav_baselines::inverse_kinematics;
use colav_config::{Config, Setting};
use colav_env::geometry::closest_on_segment;
use colav_env::robot::{self, Frames, JOINTS};
use colav_env::{ComauEnv, derive_seed};
use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};

/// Distance between two segments, by dense sampling of one (enough for a feasibility scan).
fn segment_distance(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>, d: &Vector3<f64>) -> f64 {
    (0..=64)
        .map(|k| {
            let p = a + (b - a) * (k as f64 / 64.0);
            (p - closest_on_segment(c, d, &p)).norm()
        })
        .fold(f64::INFINITY, f64::min)
}

fn main() {
    let setting: Setting =
        std::env::args().nth(1).map(|s| s.parse().unwrap()).unwrap_or(Setting::IV);
    let mut cfg = Config::default();
    // Its results were made without the safety filter (docs/design.md §3.1).
    cfg.safety.enabled = false;
    cfg.env.setting = setting;
    let mut env = ComauEnv::new(&cfg.scene()).unwrap();
    let (lo, hi) = (robot::min_limits(), robot::max_limits());
    let mut rng = colav_env::SimRng::seed_from_u64(0);
    let mut feasible = 0;
    let n = 20;
    for k in 0..n {
        env.reset(derive_seed(cfg.run.eval_seed, k));
        let target = env.target();
        let path = *env.obstacle().path();
        let (p0, p1) = (path.start, path.point(path.length));
        let mut best = f64::NEG_INFINITY;
        for _ in 0..400 {
            let start: [f64; JOINTS] = std::array::from_fn(|i| rng.random_range(lo[i]..hi[i]));
            let q = inverse_kinematics(&start, &target, 200);
            let f = Frames::at(&q);
            if (f.tip() - target).norm() > 0.01 {
                continue;
            }
            let caps = robot::capsules(&f);
            let floor = caps[1..]
                .iter()
                .map(colav_env::geometry::capsule_floor)
                .fold(f64::INFINITY, f64::min);
            if floor <= 0.0 {
                continue;
            }
            let clear = caps
                .iter()
                .map(|c| segment_distance(&c.a, &c.b, &p0, &p1) - c.radius - cfg.obstacle.radius)
                .fold(f64::INFINITY, f64::min);
            best = best.max(clear);
        }
        feasible += (best > 0.0) as u32;
        println!(
            "target {:?}: best clearance from the swept path {best:.3} m",
            [target.x, target.y, target.z]
        );
    }
    println!(
        "setting {setting}: a pose on the target clear of the whole path exists for {feasible} of {n} targets"
    );
}
