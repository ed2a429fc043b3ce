//! Knowledge transfer: replay files round-trip exactly, bad or foreign files are refused before
//! anything is written, the transferred weights and transitions are what training starts from.

mod common;

use std::path::{Path, PathBuf};

use colav_agent::replay::file as replay_file;
use colav_config::EnvKind;
use colav_naf::model::Model;
use colav_train::transfer::Init;
use common::{tiny, train};

/// A finished tiny run's directory.
fn source_run(root: &Path, kind: EnvKind) -> PathBuf {
    let dir = root.join(format!("source-{kind}"));
    train(&tiny(kind), &dir, &Init::default()).unwrap();
    dir
}

fn replay_init(paths: &[&Path]) -> Init {
    Init { replay: paths.iter().map(|p| p.to_path_buf()).collect(), ..Init::default() }
}

#[test]
fn a_run_s_replay_file_fills_the_next_run_s_buffer_exactly_and_counts_toward_the_warm_up() {
    let root = tempfile::tempdir().unwrap();
    let src = source_run(root.path(), EnvKind::Comau);
    let file = src.join("replay.safetensors");
    let (img, _) = replay_file::read(&file).unwrap();
    assert_eq!(img.len(), 160, "4 episodes of 40 steps");

    let cfg = tiny(EnvKind::Comau);
    let loaded = replay_init(&[&file, &file]).load(&cfg).unwrap();
    assert_eq!(loaded.transitions(), 320, "both files, in order");
    let replay = loaded.learning(&cfg).replay;
    for k in 0..320 {
        assert_eq!(replay.get(k), img.get(k % 160), "transition {k}");
    }

    // Filled past the warm-up (50), the new run updates from its first step: one update per
    // step, 160 steps; from scratch, only once the buffer holds 50.
    let fresh = train(&cfg, &root.path().join("fresh"), &Init::default()).unwrap();
    let seeded = train(&cfg, &root.path().join("seeded"), &replay_init(&[&file])).unwrap();
    assert_eq!((fresh.updates, seeded.updates), (160 - 49, 160));
    let (kept, _) = replay_file::read(&root.path().join("seeded/replay.safetensors")).unwrap();
    assert_eq!(kept.len(), 320);
    assert_eq!(kept.get(0), img.get(0), "the transferred transitions come first");
}

#[test]
fn model_transfer_starts_from_the_weights_with_a_fresh_optimiser_unless_asked() {
    let root = tempfile::tempdir().unwrap();
    let src = source_run(root.path(), EnvKind::Comau);
    let model_path = src.join("model.safetensors");
    let source = Model::load(&model_path).unwrap();
    assert!(source.adam.step > 0);
    // A warm-up longer than the run: no update changes what was transferred.
    let mut cfg = tiny(EnvKind::Comau);
    cfg.naf.warmup = 10_000;
    for keep in [false, true] {
        let dir = root.path().join(format!("to-{keep}"));
        let init =
            Init { model: Some(model_path.clone()), keep_optimizer: keep, ..Init::default() };
        let s = train(&cfg, &dir, &init).unwrap();
        assert_eq!(s.updates, 0);
        let m = Model::load(&dir.join("model.safetensors")).unwrap();
        assert_eq!(
            (&m.online, &m.target, &m.average),
            (&source.online, &source.target, &source.average)
        );
        assert_eq!(m.adam == source.adam, keep, "optimiser kept: {keep}");
        if !keep {
            assert_eq!(m.adam.step, 0);
        }
    }
}

/// Rewrites a safetensors file's metadata key `key` to `value`.
fn with_meta(src: &Path, dst: &Path, key: &str, value: Option<&str>) {
    use safetensors::tensor::SafeTensors;
    let bytes = std::fs::read(src).unwrap();
    let (_, header) = SafeTensors::read_metadata(&bytes).unwrap();
    let st = SafeTensors::deserialize(&bytes).unwrap();
    let mut meta: std::collections::BTreeMap<String, String> =
        header.metadata().clone().unwrap().into_iter().collect();
    match value {
        Some(v) => meta.insert(key.into(), v.into()),
        None => meta.remove(key),
    };
    let datas: Vec<(String, Vec<usize>, safetensors::Dtype, Vec<u8>)> = st
        .tensors()
        .into_iter()
        .map(|(n, t)| (n, t.shape().to_vec(), t.dtype(), t.data().to_vec()))
        .collect();
    let views: Vec<(String, safetensors::tensor::TensorView<'_>)> = datas
        .iter()
        .map(|(n, s, d, b)| {
            (n.clone(), safetensors::tensor::TensorView::new(*d, s.clone(), b).unwrap())
        })
        .collect();
    let meta: std::collections::HashMap<String, String> = meta.into_iter().collect();
    std::fs::write(dst, safetensors::serialize(views, Some(meta)).unwrap()).unwrap();
}

/// `src` as a replay file with `edit` made to its transitions, written to `dst` with the same
/// metadata.
fn with_transitions(src: &Path, dst: &Path, edit: impl Fn(&mut colav_agent::replay::ReplayImage)) {
    let (mut img, meta) = replay_file::read(src).unwrap();
    edit(&mut img);
    let extra: Vec<(&str, String)> = meta.iter().map(|(k, v)| (k.as_str(), v.clone())).collect();
    replay_file::save(&img, dst, &extra).unwrap();
}

#[test]
fn bad_and_foreign_transfer_files_are_refused_before_anything_is_written() {
    let root = tempfile::tempdir().unwrap();
    let comau = source_run(root.path(), EnvKind::Comau);
    let pendulum = source_run(root.path(), EnvKind::Pendulum);
    let good = comau.join("replay.safetensors");
    let bytes = std::fs::read(&good).unwrap();
    let bad = |name: &str| root.path().join(name);
    std::fs::write(bad("truncated"), &bytes[..bytes.len() / 2]).unwrap();
    let mut corrupt = bytes.clone();
    corrupt[20] ^= 0x5a; // inside the JSON header
    std::fs::write(bad("corrupt"), corrupt).unwrap();
    with_meta(&good, &bad("old-state"), "state", Some("comau-1"));
    with_meta(&good, &bad("future"), "format_version", Some("9"));
    let mut other_reward = tiny(EnvKind::Comau);
    other_reward.reward.c2 = 10.0;
    other_reward.obstacle.radius = 0.12;
    with_meta(&good, &bad("other-reward"), "config", Some(&other_reward.to_toml()));

    let obs_dim = colav_env::OBS_DIM;
    with_transitions(&good, &bad("nan-reward"), |i| i.reward[7] = f32::NAN);
    with_transitions(&good, &bad("action-5"), |i| i.act[6 * 3 + 2] = 5.0);
    with_transitions(&good, &bad("terminal-7"), |i| i.terminal[11] = 7);
    with_transitions(&good, &bad("huge-obs"), |i| i.next_obs[obs_dim * 4 + 1] = 1e30);
    with_transitions(&good, &bad("demo-2"), |i| i.demo[0] = 2);

    let model = comau.join("model.safetensors");
    let mut wide = tiny(EnvKind::Comau);
    wide.naf.hidden = vec![64, 32];
    let wide_dir = root.path().join("wide");
    train(&wide, &wide_dir, &Init::default()).unwrap();

    let cases: Vec<(&str, Init, &str)> = vec![
        ("truncated", replay_init(&[&good, &bad("truncated")]), "truncated"),
        ("corrupt", replay_init(&[&bad("corrupt")]), "truncated or corrupt"),
        ("another task", replay_init(&[&pendulum.join("replay.safetensors")]), "`pendulum`"),
        ("another state layout", replay_init(&[&bad("old-state")]), "`comau-1`"),
        ("a future format", replay_init(&[&bad("future")]), "format version 9"),
        (
            "other reward constants",
            replay_init(&[&good, &bad("other-reward")]),
            "obstacle.radius: 0.12 vs 0.1, reward.c2: 10.0 vs 50.0",
        ),
        ("a model file as replay", replay_init(&[&model]), "not a valid replay file"),
        (
            "a NaN reward",
            replay_init(&[&good, &bad("nan-reward")]),
            "nan-reward: transition 7 (of 160), reward: a non-finite value",
        ),
        (
            "an action of 5",
            replay_init(&[&bad("action-5")]),
            "transition 3 (of 160), action: a value outside",
        ),
        (
            "a terminal of 7",
            replay_init(&[&bad("terminal-7")]),
            "transition 11 (of 160), terminal: a flag",
        ),
        (
            "a state of 1e30",
            replay_init(&[&bad("huge-obs")]),
            "transition 4 (of 160), next_obs: a value outside",
        ),
        (
            "a demonstration mark of 2",
            replay_init(&[&bad("demo-2")]),
            "transition 0 (of 160), demo: a flag",
        ),
        ("absent", replay_init(&[&bad("absent")]), "absent"),
        (
            "other hidden sizes",
            Init { model: Some(wide_dir.join("model.safetensors")), ..Init::default() },
            "[64, 32]",
        ),
        (
            "a pendulum model",
            Init { model: Some(pendulum.join("model.safetensors")), ..Init::default() },
            "states",
        ),
    ];
    for (what, init, needle) in cases {
        let dir = root.path().join("refused");
        let err = train(&tiny(EnvKind::Comau), &dir, &init).expect_err(what);
        assert!(err.contains(needle), "{what}: `{err}` lacks `{needle}`");
        assert!(!dir.exists(), "{what}: the run directory was made");
    }
    assert_eq!(std::fs::read(&good).unwrap(), bytes, "the source file is untouched");
}

#[test]
fn resuming_a_finished_run_with_more_episodes_gives_the_longer_run_s_bits() {
    let root = tempfile::tempdir().unwrap();
    let mut cfg = tiny(EnvKind::Comau);
    cfg.naf.replay_capacity = 150; // the ring wraps before the checkpoint
    cfg.run.episodes = 8;
    let whole = root.path().join("whole");
    train(&cfg, &whole, &Init::default()).unwrap();
    cfg.run.episodes = 5;
    let part = root.path().join("part");
    train(&cfg, &part, &Init::default()).unwrap();
    let s = colav_train::resume_sync(&part, Some(8), false).unwrap();
    assert_eq!((s.resumed_at, s.episodes), (Some(5), 8));
    for f in ["model.safetensors", "replay.safetensors"] {
        assert!(
            std::fs::read(whole.join(f)).unwrap() == std::fs::read(part.join(f)).unwrap(),
            "{f}"
        );
    }
    let err = colav_train::resume_sync(&part, None, false).unwrap_err().to_string();
    assert!(err.contains("all its 8 episodes"), "{err}");
    let err = colav_train::resume_sync(&root.path().join("nothing"), None, false).unwrap_err();
    assert!(err.to_string().contains("no checkpoint"), "{err}");
}
