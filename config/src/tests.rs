#[test]
fn loopback_endpoints_are_told_apart() {
    for e in ["tcp/127.0.0.1:7447", "tcp/localhost:1", "tcp/[::1]:7447", "tcp/127.3.2.1:9"] {
        assert!(is_loopback(e), "{e}");
    }
    for e in ["tcp/0.0.0.0:7447", "tcp/10.0.0.2:7447", "tcp/example.com:7447", "tcp/[::]:1"] {
        assert!(!is_loopback(e), "{e}");
    }
}

use super::*;

/// The section checks alone (the robot's come from colav-env).
fn validate(cfg: &Config) -> Result<Valid, ConfigError> {
    cfg.clone().validated(|_| Vec::new())
}

fn invalid_fields(cfg: &Config) -> Vec<String> {
    match validate(cfg) {
        Err(ConfigError::Invalid(v)) => v.into_iter().map(|e| e.field).collect(),
        Err(e) => panic!("unexpected error {e}"),
        Ok(_) => vec![],
    }
}

#[test]
fn defaults_are_table_one_and_valid() {
    let c = Config::default();
    validate(&c).unwrap();
    assert_eq!((c.reward.c3, c.reward.p), (60.0, 8.0));
    let slope = c.reward.c1 * c.reward.delta;
    assert!((slope - 100.0).abs() < 0.02, "Table I's slope beyond the Huber's bowl: {slope}");
    assert_eq!(c.naf.gamma, 0.99);
    assert_eq!((c.noise.scale, c.noise.decay), (1.0, 0.01));
    assert_eq!((c.env.dt, c.env.episode_steps), (0.05, 360));
}

#[test]
fn table1_file_restores_the_paper_where_defaults_depart() {
    let c = Config::from_toml_str(include_str!("../table1.toml"), "table1.toml").unwrap();
    validate(&c).unwrap();
    assert_eq!((c.reward.c2, c.reward.d_ref, c.reward.scale), (100.0, 0.2, 1e-3));
    assert_eq!((c.reward.c1, c.reward.delta), (1000.0, 0.1));
    assert_eq!((c.naf.learning_rate, c.naf.tau, c.naf.huber_loss), (1e-3, 1e-3, false));
    assert_eq!(c.naf.average_rate, 1.0, "the paper acts with the online weights");
    let d = Config::default();
    assert_ne!((d.reward.d_ref, d.reward.scale), (c.reward.d_ref, c.reward.scale));
    assert_eq!(c.noise.min_scale, 0.0, "Table I's noise decays without a floor");
    assert!(!c.safety.enabled, "the paper's agent drives the arm without a safety filter");
    let (reward, naf, noise) = (d.reward.clone(), d.naf.clone(), d.noise.clone());
    assert_eq!(Config { reward, naf, noise, safety: d.safety, ..c.clone() }, d);
}

#[test]
fn a_file_without_a_safety_section_predates_the_filter() {
    assert!(Config::default().safety.enabled);
    let old = Config::from_toml_str("[env]\nsetting = \"iv\"\n", "old").unwrap();
    assert!(!old.safety.enabled, "models and runs from before the filter keep acting without it");
    let on = Config::from_toml_str("[safety]\nrate = 2.0\n", "new").unwrap();
    assert!(on.safety.enabled && on.safety.rate == 2.0);
    let mut c = Config::default();
    c.apply_override("obstacle.behaviour=pursue-tip").unwrap();
    assert_eq!(c.obstacle.behaviour, Behaviour::PursueTip);
    let e = c.apply_override("obstacle.behaviour=chase").unwrap_err().to_string();
    assert!(e.contains("obstacle.behaviour"), "{e}");
    for (text, field) in [
        ("safety.rate=0", "safety.rate"),
        ("safety.margin=-0.1", "safety.margin"),
        ("safety.rate=inf", "safety.rate"),
    ] {
        let mut c = Config::default();
        c.apply_override(text).unwrap();
        let errors = c.check();
        assert!(errors.iter().any(|e| e.field == field), "{text}: {errors:?}");
    }
}

#[test]
fn defaults_round_trip_through_toml() {
    let c = Config::default();
    let back = Config::from_toml_str(&c.to_toml(), "test").unwrap();
    assert_eq!(c, back);
}

#[test]
fn modified_config_round_trips() {
    let mut c = Config::default();
    c.apply_override("env.setting=ii").unwrap();
    c.apply_override("naf.hidden=[64, 32]").unwrap();
    c.apply_override("noise.kind=brownian").unwrap();
    c.apply_override("obstacle.speed=0.3125").unwrap();
    assert_eq!(c.env.setting, Setting::II);
    assert_eq!(c.naf.hidden, vec![64, 32]);
    assert_eq!(c.noise.kind, NoiseKind::Brownian);
    assert_eq!(c.obstacle.speed, 0.3125);
    assert_eq!(Config::from_toml_str(&c.to_toml(), "test").unwrap(), c);
}

#[test]
fn partial_file_takes_defaults() {
    let c = Config::from_toml_str("[naf]\ngamma = 0.95\n", "test").unwrap();
    assert_eq!(c.naf.gamma, 0.95);
    assert_eq!(c.naf.tau, NafConfig::default().tau);
    assert_eq!(c.env, EnvConfig::default());
}

#[test]
fn unknown_keys_are_rejected() {
    let e = Config::from_toml_str("[naf]\ngama = 0.95\n", "test").unwrap_err();
    assert!(e.to_string().contains("gama"), "{e}");
    let e = Config::from_toml_str("[nafs]\ngamma = 0.95\n", "test").unwrap_err();
    assert!(e.to_string().contains("nafs"), "{e}");
    let mut c = Config::default();
    let e = c.apply_override("naf.gama=0.9").unwrap_err();
    assert!(e.to_string().contains("gama"), "{e}");
    let e = c.apply_override("nothing").unwrap_err();
    assert!(e.to_string().contains("section.key=value"), "{e}");
}

#[test]
fn wrong_types_are_rejected_naming_the_field() {
    let mut c = Config::default();
    let e = c.apply_override("naf.batch_size=big").unwrap_err();
    assert!(e.to_string().contains("batch_size"), "{e}");
    assert_eq!(c, Config::default(), "a failed override changes nothing");
    let e = Config::from_toml_str("[env]\ndt = \"fast\"\n", "f.toml").unwrap_err();
    assert!(e.to_string().contains("dt"), "{e}");
}

#[test]
fn only_the_training_scene_takes_the_training_behaviours() {
    let mut c = Config::default();
    let mut ungated = c.scene();
    ungated.safety.backup_steps = 0;
    ungated.shield.enabled = false;
    assert!(c.scene().safety.backup_steps > 0, "evaluations run the backup's gate");
    assert!(c.scene().shield.enabled, "and the shield");
    assert_eq!(c.training_scene(), ungated, "none named: the training runs the scene, ungated");
    c.shield.train = true;
    assert!(c.training_scene().shield.enabled, "shield.train: the training runs the shield");
    c.shield.train = false;
    c.apply_override(r#"obstacle.train_behaviours=["setting","random-walk"]"#).unwrap();
    let train = c.training_scene().obstacle;
    assert_eq!(train.behaviour, Behaviour::Mixture);
    assert_eq!(train.mixture, [Behaviour::Setting, Behaviour::RandomWalk]);
    assert_eq!(c.scene().obstacle.behaviour, Behaviour::Setting, "evaluations keep it");
    c.apply_override(r#"obstacle.train_behaviours=["mixture"]"#).unwrap();
    assert_eq!(invalid_fields(&c), ["obstacle.train_behaviours"]);
}

#[test]
fn each_bad_value_is_named() {
    let cases: &[(&str, &str)] = &[
        ("naf.gamma=1.5", "naf.gamma"),
        ("naf.gamma=-0.1", "naf.gamma"),
        ("env.dt=0.0", "env.dt"),
        ("env.dt=-0.05", "env.dt"),
        ("env.substeps=0", "env.substeps"),
        ("naf.tau=0.0", "naf.tau"),
        ("naf.tau=1.5", "naf.tau"),
        ("naf.average_rate=0.0", "naf.average_rate"),
        ("naf.average_rate=2.0", "naf.average_rate"),
        ("naf.learning_rate=-1e-3", "naf.learning_rate"),
        ("naf.hidden=[]", "naf.hidden"),
        ("naf.batch_size=0", "naf.batch_size"),
        ("obstacle.crossing_fraction=1.2", "obstacle.crossing_fraction"),
        ("obstacle.height_above_target=-1.5", "obstacle.height_above_target"),
        ("obstacle.radius=0.0", "obstacle.radius"),
        ("obstacle.stop_min=3.0", "obstacle.stop_max"),
        ("reward.delta=0.0", "reward.delta"),
        ("reward.c1=-1.0", "reward.c1"),
        ("run.stop_collision=1.5", "run.stop_collision"),
        ("run.stop_collision=-0.1", "run.stop_collision"),
        ("run.stop_behaviours_reach=0.99", "run.stop_behaviours_reach"),
        ("safety.backup_gain=0", "safety.backup_gain"),
        ("safety.backup_distance=-0.1", "safety.backup_distance"),
        ("safety.backup_turn=-1", "safety.backup_turn"),
        ("shield.latency=-0.01", "shield.latency"),
        ("shield.latency=0.8", "shield.latency"),
        ("shield.sensing_error=-0.01", "shield.sensing_error"),
        ("shield.sensing_error=inf", "shield.sensing_error"),
        ("run.stop_behaviours_reach=-0.5", "run.stop_behaviours_reach"),
        (r#"run.stop_behaviours=["adversary","mixture"]"#, "run.stop_behaviours"),
        ("noise.decay=1.0", "noise.decay"),
        ("actors.queue_batches=0", "actors.queue_batches"),
        ("noise.min_scale=-1", "noise.min_scale"),
        ("target.random_x=[1.5, 1.0]", "target.random_x"),
        ("env.velocity_bound=[1.0, 1.0, 0.0, 1.0, 1.0, 1.0]", "env.velocity_bound[2]"),
        ("obstacle.adversary_min=[0.3, 2.0, 0.3]", "obstacle.adversary_max[1]"),
    ];
    for (ov, field) in cases {
        let mut c = Config::default();
        c.apply_override(ov).unwrap();
        let fields = invalid_fields(&c);
        assert_eq!(fields, vec![field.to_string()], "override {ov}");
        let msg = validate(&c).unwrap_err().to_string();
        assert!(msg.contains(field) && msg.contains("must"), "{msg}");
    }
}

#[test]
fn a_state_layout_is_named_or_refused_with_the_known_ones() {
    let mut c = Config::default();
    c.apply_override("env.state=\"comau-3\"").unwrap();
    assert_eq!(c.env.state, StateLayout::Comau3);
    c.apply_override("env.state=comau-2").unwrap();
    assert_eq!(c.env.state, StateLayout::Comau2);
    c.apply_override("env.state=comau-3t").unwrap();
    assert_eq!(c.env.state, StateLayout::Comau3t);
    let msg = c.apply_override("env.state=comau-9").unwrap_err().to_string();
    assert!(msg.contains("comau-9") && msg.contains("comau-3t"), "{msg}");
}

#[test]
fn a_residual_names_a_controller_or_is_refused_with_the_known_ones() {
    let mut c = Config::default();
    assert_eq!(c.env.residual, Residual::None);
    c.apply_override("env.residual=apf").unwrap();
    assert_eq!(c.env.residual, Residual::Apf);
    let msg = c.apply_override("env.residual=pid").unwrap_err().to_string();
    assert!(msg.contains("pid") && msg.contains("straight"), "{msg}");
}

#[test]
fn the_new_bounds_are_refused_naming_the_field() {
    let cases: &[(&str, &str, &str)] = &[
        ("naf.hidden=[100000]", "naf.hidden", "width 1 to 4096"),
        ("naf.hidden=[8, 8, 8, 8, 8, 8, 8, 8, 8]", "naf.hidden", "1 to 8 layers"),
        ("naf.hidden=[0, 8]", "naf.hidden", "width 1 to 4096"),
        ("naf.replay_capacity=1000000000", "naf.replay_capacity", "at most"),
        ("naf.batch_size=1000000", "naf.batch_size", "1..=65536"),
        ("env.dt=inf", "env.dt", "finite"),
        ("naf.learning_rate=nan", "naf.learning_rate", "finite"),
        ("obstacle.speed=-inf", "obstacle.speed", "finite"),
        ("reward.c1=inf", "reward.c1", "finite"),
        ("actors.learner_patience_seconds=0", "actors.learner_patience_seconds", "> 0"),
        ("learner.no_actor_seconds=-1", "learner.no_actor_seconds", "> 0"),
        ("actors.learner_patience_seconds=1e300", "actors.learner_patience_seconds", "a week"),
        ("learner.checkpoint_seconds=1e12", "learner.checkpoint_seconds", "a week"),
        ("actors.send_wait_ms=100000", "actors.send_wait_ms", "1..=60000"),
        ("transport.listen=tcp/0.0.0.0:7447", "transport.insecure", "--insecure"),
        ("transport.connect=tls/10.0.0.1:7447", "transport.credentials", "tls/"),
        ("env.step_cost_ms=-1", "env.step_cost_ms", ">= 0"),
        ("env.residual_scale=0", "env.residual_scale", "(0, 1]"),
        ("env.residual_scale=1.5", "env.residual_scale", "(0, 1]"),
        ("env.residual_gate=-0.1", "env.residual_gate", ">= 0"),
        ("env.residual_gate=2", "env.residual_gate", "at most 1"),
        ("reward.target_window=-1", "reward.target_window", ">= 0"),
        ("reward.target_window=2", "reward.target_window", "comau-3t"),
        ("controllers.apf_gain=0", "controllers.apf_gain", "> 0"),
        ("controllers.apf_eta=-1", "controllers.apf_eta", ">= 0"),
        (
            "controllers.apf_min_clearance=0.2",
            "controllers.apf_min_clearance",
            "below apf_influence (0.1)",
        ),
        ("transport.listen=\"udp/1.2.3.4:5\"", "transport.listen", "tcp/HOST:PORT"),
        ("transport.connect=\"tcp/host\"", "transport.connect", "tcp/HOST:PORT"),
        ("transport.connect=\"tcp/:80\"", "transport.connect", "tcp/HOST:PORT"),
        ("transport.window_batches=0", "transport.window_batches", "1..=1024"),
        ("env.dt=1e300", "env.dt", "at most 1 s"),
        ("obstacle.speed=1e300", "obstacle.speed", "at most 10 m/s"),
        ("obstacle.radius=1e300", "obstacle.radius", "at most 1 m"),
        ("learner.replay_ratio=1e300", "learner.replay_ratio", "at most 1024"),
        ("reward.scale=1e300", "reward.scale", "at most 1"),
        ("naf.learning_rate=1e300", "naf.learning_rate", "at most 1"),
        ("safety.backup_steps=4294967295", "safety.backup_steps", "at most 1000"),
    ];
    for (ov, field, says) in cases {
        let mut c = Config::default();
        c.apply_override(ov).unwrap();
        assert_eq!(invalid_fields(&c), vec![field.to_string()], "override {ov}");
        let msg = validate(&c).unwrap_err().to_string();
        assert!(msg.contains(field) && msg.contains(says), "{ov}: {msg}");
    }
}

#[test]
fn a_target_window_shorter_than_half_a_step_is_refused() {
    let mut c = Config::default();
    c.apply_override("env.state=comau-3t").unwrap();
    c.apply_override("reward.target_window=0.02").unwrap();
    assert_eq!(invalid_fields(&c), vec!["reward.target_window"]);
    let msg = validate(&c).unwrap_err().to_string();
    assert!(msg.contains("half of env.dt (0.025 s)"), "{msg}");
    c.apply_override("reward.target_window=0.025").unwrap();
    assert!(invalid_fields(&c).is_empty(), "half a step rounds to one");
}

#[test]
fn every_error_is_listed_at_once() {
    let mut c = Config::default();
    for ov in ["naf.gamma=2", "env.dt=0", "actors.count=0"] {
        c.apply_override(ov).unwrap();
    }
    assert_eq!(invalid_fields(&c), vec!["env.dt", "naf.gamma", "actors.count"]);
}

#[test]
fn setting_parses_roman_and_arabic() {
    assert_eq!("iv".parse::<Setting>().unwrap(), Setting::IV);
    assert_eq!("3".parse::<Setting>().unwrap(), Setting::III);
    assert!("vi".parse::<Setting>().is_err());
    for s in Setting::ALL {
        assert_eq!(s.name().parse::<Setting>().unwrap(), s);
    }
}
