//! train-sync is bit-identical to the build before the episode-loop refactor (commit fb5fd05):
//! the hashes below were printed by that build (`COLAV_PRINT_FIXTURE=1 cargo test -p
//! colav-train --test fixture -- --nocapture`). A change to the seed streams' order, the
//! exploration step, the replay insertion or the update changes them; so would a change to the
//! maths, which must then say so and renew them. Renewed: "comau defaults" when the elbow
//! became two capsules (its clearances, so its obstacle rewards, changed; the tiny
//! configuration's hashes did not); the learning curves' when the evaluation policy's layers
//! became fused multiply-adds over input-major weights (same maths, other roundings of the
//! returns; the tensors' hashes did not change). The safety filter (on in the defaults) has a
//! case of its own (renewed when the filter changed: see [`FILTERED`]); the older cases run
//! without it and keep their hashes. Since the tip term's Huber bowl narrowed to 3 cm
//! (`reward.delta`, `reward.c1`) the older cases keep Table I's tip term, and keep their
//! hashes; the defaults as they are have [`DEFAULTS`].

mod common;

use colav_config::{Config, EnvKind};
use colav_naf::model::Model;
use colav_train::transfer::Init;
use common::{tiny, train};

/// FNV-1a over bytes: a stable fingerprint, no dependency.
fn fnv(bytes: impl IntoIterator<Item = u8>) -> u64 {
    bytes
        .into_iter()
        .fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ b as u64).wrapping_mul(0x100_0000_01b3))
}

/// Every parameter and optimiser value of the run's model, and its learning curve without the
/// wall-clock column.
fn fingerprint(cfg: &Config) -> (u64, u64) {
    let dir = tempfile::tempdir().unwrap();
    train(cfg, dir.path(), &Init::default()).unwrap();
    let m = Model::load(&dir.path().join("model.safetensors")).unwrap();
    let tensors = [&m.online, &m.target, &m.average, &m.adam.m, &m.adam.v]
        .into_iter()
        .flat_map(|v| v.iter().flat_map(|x| x.to_bits().to_le_bytes()))
        .collect::<Vec<u8>>();
    let curve = std::fs::read_to_string(dir.path().join("eval_curve.csv")).unwrap();
    // Without the wall clock (column 3); a field a task has not (Pendulum's reach, collision
    // and distance) is empty now and was `NaN` when the fixtures were taken, so it
    // reads as `NaN` here: the numbers must not have changed.
    let stable: String = curve
        .lines()
        .map(|l| {
            let f: Vec<&str> = l.split(',').map(|x| if x.is_empty() { "NaN" } else { x }).collect();
            [&f[..3], &f[4..]].concat().join(",") + "\n"
        })
        .collect();
    (fnv(tensors), fnv(stable.into_bytes()))
}

/// `cfg` without the safety filter: the fixtures from before it, which it must not change.
fn unfiltered(mut cfg: Config) -> Config {
    cfg.safety.enabled = false;
    cfg
}

/// `cfg` with Table I's tip term (`reward.c1` 1000, `reward.delta` 0.1): the fixtures from
/// before the defaults narrowed its Huber bowl, which that must not change.
fn table1_tip(mut cfg: Config) -> Config {
    (cfg.reward.c1, cfg.reward.delta) = (1000.0, 0.1);
    cfg
}

/// The defaults as they are (3 episodes, [`defaults_short`]): the tip term's Huber bowl of
/// 3 cm. Printed by the build that made it the default.
const DEFAULTS: (u64, u64) = (0x7607d983548b01b9, 0xbf379cdefca88125);

/// The defaults with the safety filter as it was at rate 12 (margin 0.05 m whatever the
/// obstacle does): the build that gave the filter its floor rows, the obstacle's observed
/// velocity (`safety.turn`) and rate 12 printed these, and they still hold with those settings.
const FILTERED_RATE_12: (u64, u64) = (0x9905f05e286c0322, 0x65a03b9d49afbf03);

/// The defaults with the safety filter as it is: a margin of 0.08 m from an obstacle that
/// closes at full speed, 0.35 of it from one that passes (`safety.passing_fraction`). Printed
/// by the build that made them the defaults.
const FILTERED: (u64, u64) = (0xd5746ae9ad2834af, 0x2850ec24eb0dbc10);

/// [`defaults_short`] with the filter's settings of [`FILTERED_RATE_12`].
fn filtered_rate_12() -> Config {
    let mut c = defaults_short();
    c.safety.margin = 0.05;
    c.safety.passing_fraction = 1.0;
    c
}

/// The defaults' network, batch and episode length, three episodes and an evaluation.
fn defaults_short() -> Config {
    let mut c = Config::default();
    c.run.episodes = 3;
    c.run.eval_every = 3;
    c.run.eval_curve_episodes = 3;
    c.run.seed = 7;
    c
}

#[test]
fn train_sync_is_bit_identical_to_the_build_before_the_refactor() {
    let cases = [
        (
            "comau tiny",
            table1_tip(unfiltered(tiny(EnvKind::Comau))),
            (0xef0f77bd9e3e4548, 0xd08e0d9dccda34fe),
        ),
        ("pendulum tiny", tiny(EnvKind::Pendulum), (0x360bc63c5b6d9420, 0x24e18f72d3e9e602)),
        (
            "comau defaults, 3 episodes",
            table1_tip(unfiltered(defaults_short())),
            (0xf63604a93da94e7f, 0xa18750e35eeb5ad8),
        ),
        (
            "comau defaults with the safety filter at rate 12",
            table1_tip(filtered_rate_12()),
            FILTERED_RATE_12,
        ),
        ("comau defaults with the safety filter", table1_tip(defaults_short()), FILTERED),
        ("comau defaults", defaults_short(), DEFAULTS),
    ];
    let print = std::env::var_os("COLAV_PRINT_FIXTURE").is_some();
    for (name, cfg, want) in cases {
        let got = fingerprint(&cfg);
        if print {
            println!("{name}: ({:#018x}, {:#018x})", got.0, got.1);
        } else {
            assert_eq!(got, want, "{name}: tensors or learning curve differ from the fixture");
        }
    }
}
