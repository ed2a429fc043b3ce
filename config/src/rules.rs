//! The rules, each with the message of what is allowed. Non-finite values (inf, NaN) are
//! named as such, not as out of range.

fn finite(x: f64) -> Option<String> {
    (!x.is_finite()).then(|| "must be a finite number".to_string())
}
pub fn positive(x: &f64) -> Option<String> {
    finite(*x).or_else(|| (*x <= 0.0).then(|| "must be > 0".into()))
}
pub fn non_negative(x: &f64) -> Option<String> {
    finite(*x).or_else(|| (*x < 0.0).then(|| "must be >= 0".into()))
}
pub fn any_finite(x: &f64) -> Option<String> {
    finite(*x)
}
pub fn unit(x: &f64) -> Option<String> {
    finite(*x).or_else(|| (!(0.0..=1.0).contains(x)).then(|| "must be in [0, 1]".into()))
}
pub fn rate(x: &f64) -> Option<String> {
    finite(*x).or_else(|| (*x <= 0.0 || *x > 1.0).then(|| "must be in (0, 1]".into()))
}
pub fn open_unit(x: &f64) -> Option<String> {
    finite(*x).or_else(|| {
        (*x <= 0.0 || *x >= 1.0)
            .then(|| "must be in (0, 1): the path lies between robot and target".into())
    })
}
pub fn decay(x: &f64) -> Option<String> {
    finite(*x).or_else(|| (!(0.0..1.0).contains(x)).then(|| "must be in [0, 1)".into()))
}
pub fn range(r: &[f64; 2]) -> Option<String> {
    (!(r[0].is_finite() && r[1].is_finite() && r[0] <= r[1]))
        .then(|| "must be a finite [low, high] with low <= high".into())
}
/// The longest wait a configuration may name: a week. Beyond it a value is a typo, and
/// past about 5.8e11 years it no longer converts to a `Duration` at all.
pub const MAX_SECONDS: f64 = 7.0 * 24.0 * 3600.0;
/// A wait in seconds: finite, > 0 and at most [`MAX_SECONDS`].
pub fn seconds(x: &f64) -> Option<String> {
    positive(x)
        .or_else(|| (*x > MAX_SECONDS).then(|| format!("must be at most {MAX_SECONDS} (a week)")))
}
pub fn at_least_one<T: PartialOrd + From<u8>>(x: &T) -> Option<String> {
    (*x < T::from(1)).then(|| "must be >= 1".into())
}
/// The widest hidden layer and the most layers: beyond these a network is a typo, and
/// would allocate gigabytes (and size shared memory) before failing.
pub const MAX_WIDTH: usize = 4096;
/// See [`MAX_WIDTH`].
pub const MAX_LAYERS: usize = 8;
// A rule takes `&T` of the field's own type, here `Vec<usize>`.
#[allow(clippy::ptr_arg)]
pub fn hidden(h: &Vec<usize>) -> Option<String> {
    (h.is_empty() || h.len() > MAX_LAYERS || h.iter().any(|w| !(1..=MAX_WIDTH).contains(w)))
        .then(|| format!("must list 1 to {MAX_LAYERS} layers, each of width 1 to {MAX_WIDTH}"))
}
/// Transitions: 20 M of the COMAU task's take about 4.5 GB.
pub const MAX_REPLAY: usize = 20_000_000;
pub fn replay_capacity(n: &usize) -> Option<String> {
    (*n > MAX_REPLAY).then(|| format!("must be at most {MAX_REPLAY} transitions"))
}
/// A Zenoh TCP or TLS endpoint, or empty for none.
#[allow(clippy::ptr_arg)]
pub fn endpoint(e: &String) -> Option<String> {
    let ok = e.is_empty()
        || e.strip_prefix("tcp/")
            .or_else(|| e.strip_prefix("tls/"))
            .and_then(|a| a.rsplit_once(':'))
            .is_some_and(|(host, port)| !host.is_empty() && port.parse::<u16>().is_ok());
    (!ok).then(|| "must be empty or a Zenoh endpoint, tcp/HOST:PORT or tls/HOST:PORT".into())
}
/// The longest control step: a control loop's period, not a pause (an arm's runs at
/// 1-50 ms); far beyond it the obstacle's and the arm's motion over one step leave the
/// workspace.
pub const MAX_DT: f64 = 1.0;
pub fn dt(x: &f64) -> Option<String> {
    positive(x).or_else(|| (*x > MAX_DT).then(|| format!("must be at most {MAX_DT} s")))
}
/// The fastest obstacle: five times ISO 13855's 2.0 m/s for a person's approach.
pub const MAX_OBSTACLE_SPEED: f64 = 10.0;
pub fn obstacle_speed(x: &f64) -> Option<String> {
    non_negative(x).or_else(|| {
        (*x > MAX_OBSTACLE_SPEED).then(|| {
            format!("must be at most {MAX_OBSTACLE_SPEED} m/s (five times a person's 2.0)")
        })
    })
}
/// The largest obstacle: a ball wider than the arm is long is no obstacle near it.
pub const MAX_OBSTACLE_RADIUS: f64 = 1.0;
pub fn obstacle_radius(x: &f64) -> Option<String> {
    positive(x).or_else(|| {
        (*x > MAX_OBSTACLE_RADIUS).then(|| format!("must be at most {MAX_OBSTACLE_RADIUS} m"))
    })
}
/// The most updates per inserted transition: beyond it a learner does nothing but update
/// and its actors stall.
pub const MAX_REPLAY_RATIO: f64 = 1024.0;
pub fn replay_ratio(x: &f64) -> Option<String> {
    non_negative(x).map(|m| m + " (0 runs free)").or_else(|| {
        (*x > MAX_REPLAY_RATIO).then(|| format!("must be at most {MAX_REPLAY_RATIO} (0 runs free)"))
    })
}
/// Adam's step: beyond 1 the first update already throws the weights out of any range
/// a network trains in.
pub fn learning_rate(x: &f64) -> Option<String> {
    positive(x).or_else(|| (*x > 1.0).then(|| "must be at most 1".into()))
}
/// The reward scale shrinks rewards for the network; one that grows them is a typo and,
/// large, makes the first TD target overflow.
pub fn reward_scale(x: &f64) -> Option<String> {
    positive(x).or_else(|| (*x > 1.0).then(|| "must be at most 1 (it shrinks the rewards)".into()))
}
pub fn batch_size(n: &usize) -> Option<String> {
    (*n < 1 || *n > 65_536).then(|| "must be in 1..=65536".into())
}
