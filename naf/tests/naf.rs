//! NAF correctness: gradients against finite differences, the head's algebra, the optimiser on
//! a tiny problem, and model files.

use colav_naf::head::{precision, q_and_grad, q_value};
use colav_naf::model::Model;
use colav_naf::network::{Workspace, forward};
use colav_naf::{Batch, Hyper, Layout, Naf, Params};
use rand::{Rng, RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

fn hyper(huber: bool) -> Hyper {
    Hyper {
        gamma: 0.9,
        tau: 0.01,
        average_rate: 0.05,
        learning_rate: 1e-3,
        grad_clip: 0.0,
        log_diag_clamp: 5.0,
        huber_loss: huber,
        mu_penalty: 0.0,
        mu_bound: 2.0,
        bc_weight: 0.0,
    }
}

fn normal(rng: &mut impl Rng) -> f64 {
    // Box-Muller; good enough for test data.
    let u1: f64 = rng.random::<f64>().max(1e-12);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

fn random_batch(layout: &Layout, size: usize, rng: &mut impl Rng) -> Batch<f64> {
    let mut b = Batch::<f64>::new(layout, size);
    b.obs.iter_mut().for_each(|x| *x = normal(rng));
    b.next_obs.iter_mut().for_each(|x| *x = normal(rng));
    b.act.iter_mut().for_each(|x| *x = rng.random_range(-1.0..1.0));
    b.reward.iter_mut().for_each(|x| *x = normal(rng));
    for (k, nd) in b.not_done.iter_mut().enumerate() {
        *nd = if k % 3 == 0 { 0.0 } else { 1.0 };
    }
    for (k, d) in b.demo.iter_mut().enumerate() {
        *d = if k % 2 == 1 { 1.0 } else { 0.0 };
    }
    b
}

/// A network whose every part matters: weights large enough that V, mu and L vary, target
/// parameters different from the online ones.
fn random_agent(layout: &Layout, batch: usize, huber: bool, rng: &mut impl Rng) -> Naf<f64> {
    random_agent_with(layout, batch, hyper(huber), rng)
}

fn random_agent_with(layout: &Layout, batch: usize, h: Hyper, rng: &mut impl Rng) -> Naf<f64> {
    let n = layout.n_params();
    let online: Vec<f64> = (0..n).map(|_| 0.4 * normal(rng)).collect();
    let target: Vec<f64> = (0..n).map(|_| 0.4 * normal(rng)).collect();
    let params = Params { average: online.clone(), online, target };
    Naf::from_parts(layout.clone(), h, batch, params, colav_naf::adam::Adam::new(0))
}

#[test]
fn loss_gradient_matches_central_differences_for_every_parameter() {
    // The last two elements weigh the penalty on mu's pre-tanh values beyond 0.3 and the
    // behaviour-cloning term on the batch's demonstrated samples (0: off; that each adds to
    // the loss is asserted below).
    let cases = [
        (5, 3, vec![7, 6], 4, false, 0.0, 0.0),
        (4, 1, vec![9], 5, false, 0.0, 0.0),
        (6, 6, vec![8, 5], 3, true, 0.0, 0.0),
        (3, 2, vec![8, 8, 8], 6, true, 0.0, 0.0),
        (5, 4, vec![7, 6], 5, true, 0.7, 0.0),
        (4, 3, vec![6, 5], 6, false, 0.0, 1.3),
        (5, 4, vec![7, 6], 5, true, 0.7, 0.9),
    ];
    // Every thread count: one (the serial pass), two, and more shares than some batches have
    // samples for (uneven shares, single-sample shares).
    let counts = [1, 2, 5];
    for (case, threads) in (0..cases.len() * 3).map(|i| (i % cases.len(), counts[i / cases.len()]))
    {
        let (obs, act, hidden, batch, huber, mu_penalty, bc_weight) = cases[case].clone();
        let seed = case;
        let mut rng = Pcg64Mcg::seed_from_u64(seed as u64);
        let layout = Layout::new(obs, act, &hidden);
        let h = Hyper { mu_penalty, mu_bound: 0.3, bc_weight, ..hyper(huber) };
        let mut agent = random_agent_with(&layout, batch, h, &mut rng);
        agent.set_threads(threads);
        assert_eq!(agent.threads(), threads.min(batch));
        let data = random_batch(&layout, batch, &mut rng);
        let (loss, _) = agent.loss_and_grad(&data);
        let analytic = agent.grad().to_vec();
        for (weight, off) in [
            (mu_penalty, Hyper { mu_penalty: 0.0, ..h }),
            (bc_weight, Hyper { bc_weight: 0.0, ..h }),
        ] {
            if weight == 0.0 {
                continue;
            }
            let mut rng = Pcg64Mcg::seed_from_u64(seed as u64);
            let mut plain = random_agent_with(&layout, batch, off, &mut rng);
            plain.set_threads(threads);
            let (without, _) = plain.loss_and_grad(&data);
            assert!(loss > without + 0.1, "case {seed}: a term adds nothing: {loss} vs {without}");
        }
        let h = 1e-6;
        let mut worst: f64 = 0.0;
        for k in 0..layout.n_params() {
            let p = agent.online[k];
            agent.online[k] = p + h;
            let (plus, _) = agent.loss_and_grad(&data);
            agent.online[k] = p - h;
            let (minus, _) = agent.loss_and_grad(&data);
            agent.online[k] = p;
            let numeric = (plus - minus) / (2.0 * h);
            let err = (numeric - analytic[k]).abs() / (1.0 + numeric.abs());
            worst = worst.max(err);
            // Central differences in f64 with h = 1e-6 are accurate to about 1e-8 here.
            assert!(
                err < 1e-6,
                "case {seed}, {threads} threads, parameter {k}: analytic {} vs numeric {numeric}",
                analytic[k]
            );
        }
        assert!(
            analytic.iter().filter(|g| g.abs() > 1e-9).count() > layout.n_params() / 2,
            "gradient is not degenerate"
        );
        eprintln!(
            "case {seed}, {threads} threads: {} parameters, worst relative error {worst:.2e}",
            layout.n_params()
        );
    }
}

#[test]
fn threaded_updates_are_the_serial_update_up_to_rounding_and_reproducible() {
    let layout = Layout::new(6, 3, &[16, 12]);
    let mut rng = Pcg64Mcg::seed_from_u64(9);
    let serial = random_agent(&layout, 7, true, &mut rng);
    let batches: Vec<Batch<f64>> = (0..5).map(|_| random_batch(&layout, 7, &mut rng)).collect();
    let run = |threads: usize| {
        let mut a = serial.clone();
        a.set_threads(threads);
        let stats: Vec<_> = batches.iter().map(|b| a.update(b)).collect();
        (a, stats)
    };
    let (one, one_stats) = run(1);
    for threads in [2, 3, 7, 12] {
        let (many, stats) = run(threads);
        let worst =
            one.online.iter().zip(&many.online).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        assert!(worst < 1e-12, "{threads} threads: parameters differ by {worst}");
        assert!(many.online != serial.online, "the updates moved the parameters");
        for (a, b) in one_stats.iter().zip(&stats) {
            assert!((a.loss - b.loss).abs() < 1e-12 && (a.grad_norm - b.grad_norm).abs() < 1e-12);
        }
        let (again, _) = run(threads);
        assert_eq!(again.online, many.online, "{threads} threads: the same bits every time");
        assert_eq!(again.target, many.target);
        assert_eq!(again.average, many.average);
    }
}

#[test]
fn head_gradient_includes_clamped_diagonal() {
    // A raw log-diagonal beyond the clamp gets no gradient; inside, it does.
    let act = 2;
    let o = vec![0.3, 0.1, -0.2, 6.0, 0.4, -0.3];
    let a = [0.5, -0.5];
    let mut d = vec![0.0; o.len()];
    q_and_grad(&o, &a, act, 5.0, 1.0, &mut d);
    assert_eq!(d[3], 0.0, "clamped L_00");
    assert!(d[5] != 0.0, "free L_11");
}

#[test]
fn precision_is_positive_definite_and_mu_is_the_argmax() {
    let mut rng = Pcg64Mcg::seed_from_u64(5);
    for act in [1, 2, 6] {
        let tri = act * (act + 1) / 2;
        for _ in 0..200 {
            let o: Vec<f64> = (0..1 + act + tri).map(|_| 2.0 * normal(&mut rng)).collect();
            let p = precision(&o, act, 5.0);
            for r in 0..act {
                for c in 0..act {
                    assert!((p[r * act + c] - p[c * act + r]).abs() < 1e-12, "symmetric");
                }
            }
            for _ in 0..10 {
                let x: Vec<f64> = (0..act).map(|_| normal(&mut rng)).collect();
                let quad: f64 = (0..act)
                    .map(|r| (0..act).map(|c| x[r] * p[r * act + c] * x[c]).sum::<f64>())
                    .sum();
                assert!(quad > 0.0, "x^T P x = {quad}");
            }
            let mu: Vec<f64> = (0..act).map(|i| o[1 + i].tanh()).collect();
            let best = q_value(&o, &mu, act, 5.0);
            assert!((best - o[0]).abs() < 1e-12, "Q(s, mu) = V(s)");
            for _ in 0..50 {
                let a: Vec<f64> = (0..act).map(|_| rng.random_range(-1.0..1.0)).collect();
                assert!(q_value(&o, &a, act, 5.0) <= best + 1e-12);
            }
        }
    }
}

#[test]
fn policy_matches_the_batched_network() {
    let mut rng = Pcg64Mcg::seed_from_u64(9);
    // The default shape, and widths that leave partial vectors in the policy's rows.
    for (obs, act, hidden) in [(24, 6, vec![256, 256]), (7, 3, vec![30, 45]), (5, 1, vec![300])] {
        let layout = Layout::new(obs, act, &hidden);
        let params: Vec<f32> =
            (0..layout.n_params()).map(|_| (0.1 * normal(&mut rng)) as f32).collect();
        let mut policy = colav_naf::Policy::new(layout.clone(), params.clone());
        let batch = 5;
        let x: Vec<f32> = (0..obs * batch).map(|_| normal(&mut rng) as f32).collect();
        let mut ws = Workspace::new(&layout, batch);
        forward(&layout, &params, &x, &mut ws);
        let out_dim = layout.out_dim();
        for b in 0..batch {
            let mut mu = vec![0.0f32; act];
            policy.mu(&x[b * obs..(b + 1) * obs], &mut mu);
            for i in 0..act {
                let expect = ws.output()[b * out_dim + 1 + i].tanh();
                assert!(
                    (mu[i] - expect).abs() < 1e-5,
                    "{hidden:?}, sample {b}, action {i}: {} vs {expect}",
                    mu[i]
                );
            }
        }
        // New weights replace the old ones entirely.
        let zero = vec![0.0f32; layout.n_params()];
        policy.set_params(&zero);
        let mut mu = vec![1.0f32; act];
        policy.mu(&x[..obs], &mut mu);
        assert!(mu.iter().all(|&m| m == 0.0), "{mu:?}");
        assert_eq!(policy.params(), &zero[..]);
    }
}

/// A contextual bandit: the best action is a fixed function of the state, episodes end at once.
fn bandit_batch(layout: &Layout, size: usize, rng: &mut impl Rng) -> Batch<f32> {
    let mut b = Batch::<f32>::new(layout, size);
    for s in 0..size {
        let obs: Vec<f32> = (0..layout.obs_dim).map(|_| rng.random_range(-1.0..1.0)).collect();
        let a: Vec<f32> = (0..layout.act_dim).map(|_| rng.random_range(-1.0..1.0)).collect();
        let best = [0.5 * obs[0], -0.5 * obs[1]];
        b.reward[s] = -(0..2).map(|i| (a[i] - best[i]).powi(2)).sum::<f32>();
        b.obs[s * layout.obs_dim..(s + 1) * layout.obs_dim].copy_from_slice(&obs);
        b.act[s * 2..(s + 1) * 2].copy_from_slice(&a);
        b.not_done[s] = 0.0;
    }
    b
}

fn train_bandit(seed: u64) -> (Vec<f64>, Vec<f32>, Naf<f32>) {
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let layout = Layout::new(3, 2, &[32, 32]);
    let h = Hyper { learning_rate: 3e-3, grad_clip: 10.0, ..hyper(false) };
    let mut agent = Naf::<f32>::new(layout.clone(), h, 32, &mut rng);
    let mut losses = Vec::new();
    for _ in 0..1500 {
        let b = bandit_batch(&layout, 32, &mut rng);
        losses.push(agent.update(&b).loss);
    }
    let online = agent.online.clone();
    (losses, online, agent)
}

#[test]
fn short_training_reduces_the_loss_and_is_reproducible() {
    let (losses, online, agent) = train_bandit(1);
    let early: f64 = losses[..100].iter().sum::<f64>() / 100.0;
    let late: f64 = losses[losses.len() - 100..].iter().sum::<f64>() / 100.0;
    assert!(late < 0.2 * early, "loss {early} -> {late}");
    // The greedy action has learned the bandit's optimum.
    let mut policy = agent.policy();
    let mut mu = [0.0f32; 2];
    policy.mu(&[0.8, -0.6, 0.1], &mut mu);
    assert!((mu[0] - 0.4).abs() < 0.15 && (mu[1] - 0.3).abs() < 0.15, "{mu:?}");
    let (losses2, online2, _) = train_bandit(1);
    assert_eq!(losses, losses2);
    assert!(online.iter().zip(&online2).all(|(a, b)| a.to_bits() == b.to_bits()));
    let (_, online3, _) = train_bandit(2);
    assert_ne!(online, online3);
}

#[test]
fn the_average_follows_the_online_weights_at_its_rate_and_the_target_at_tau() {
    let mut rng = Pcg64Mcg::seed_from_u64(11);
    let layout = Layout::new(4, 2, &[5]);
    let mut agent = random_agent(&layout, 6, false, &mut rng);
    let b = random_batch(&layout, 6, &mut rng);
    let (avg0, target0) = (agent.average.clone(), agent.target.clone());
    agent.update(&b);
    let h = hyper(false);
    for k in 0..layout.n_params() {
        let o = agent.online[k];
        let want_avg = h.average_rate * o + (1.0 - h.average_rate) * avg0[k];
        let want_target = h.tau * o + (1.0 - h.tau) * target0[k];
        assert!((agent.average[k] - want_avg).abs() < 1e-12, "average {k}");
        assert!((agent.target[k] - want_target).abs() < 1e-12, "target {k}");
    }
    // Rate 1: the average is the online weights.
    let p = random_agent(&layout, 6, false, &mut rng);
    let params = Params { online: p.online, target: p.target, average: p.average };
    let mut agent = Naf::from_parts(layout, Hyper { average_rate: 1.0, ..h }, 6, params, p.adam);
    agent.update(&b);
    assert_eq!(agent.average, agent.online);
}

fn trained_model() -> Model {
    let (_, _, agent) = train_bandit(3);
    let mut extra = std::collections::BTreeMap::new();
    extra.insert("env".to_string(), "bandit".to_string());
    Model::from_agent(&agent, extra)
}

#[test]
fn model_save_load_is_bit_exact() {
    let m = trained_model();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("model.safetensors");
    m.save(&path).unwrap();
    let back = Model::load(&path).unwrap();
    assert_eq!(back.layout, m.layout);
    assert_eq!(back.adam.step, 1500);
    assert_eq!(back.extra.get("env").map(String::as_str), Some("bandit"));
    for (a, b) in [
        (&m.online, &back.online),
        (&m.target, &back.target),
        (&m.average, &back.average),
        (&m.adam.m, &back.adam.m),
        (&m.adam.v, &back.adam.v),
    ] {
        assert!(a.iter().zip(b.iter()).all(|(x, y)| x.to_bits() == y.to_bits()));
        assert_eq!(a.len(), b.len());
    }
    assert!(!dir.path().join("model.safetensors.tmp").exists());
}

fn rewrite(
    m: &Model,
    edit: impl Fn(
        &mut Vec<(String, Vec<usize>, Vec<u8>)>,
        &mut std::collections::HashMap<String, String>,
    ),
) -> Vec<u8> {
    use safetensors::tensor::{Dtype, SafeTensors, TensorView};
    let bytes = m.to_bytes();
    let (_, header) = SafeTensors::read_metadata(&bytes).unwrap();
    let st = SafeTensors::deserialize(&bytes).unwrap();
    let mut tensors: Vec<(String, Vec<usize>, Vec<u8>)> =
        st.tensors().into_iter().map(|(n, t)| (n, t.shape().to_vec(), t.data().to_vec())).collect();
    let mut meta = header.metadata().clone().unwrap();
    edit(&mut tensors, &mut meta);
    let views: Vec<(String, TensorView<'_>)> = tensors
        .iter()
        .map(|(n, s, d)| {
            let dtype =
                if d.len() == s.iter().product::<usize>() * 8 { Dtype::F64 } else { Dtype::F32 };
            (n.clone(), TensorView::new(dtype, s.clone(), d).unwrap())
        })
        .collect();
    safetensors::serialize(views, Some(meta)).unwrap()
}

#[test]
fn every_kind_of_bad_model_file_is_rejected_clearly() {
    let m = trained_model();
    let good = m.to_bytes();
    assert!(Model::from_bytes(&good).is_ok());
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("truncated", good[..good.len() - 100].to_vec(), "truncated"),
        ("garbage", b"not a model at all".to_vec(), "truncated or corrupt"),
        ("empty", Vec::new(), "truncated or corrupt"),
        (
            "missing tensor",
            rewrite(&m, |t, _| t.retain(|(n, _, _)| n != "target.l2.bias")),
            "`target.l2.bias` is missing",
        ),
        (
            "version 1 (no averaged weights)",
            rewrite(&m, |t, meta| {
                t.retain(|(n, _, _)| !n.starts_with("average."));
                meta.insert("format_version".into(), "1".into());
            }),
            "format version 1 is not supported",
        ),
        (
            "missing average",
            rewrite(&m, |t, _| t.retain(|(n, _, _)| n != "average.l3.weight")),
            "`average.l3.weight` is missing",
        ),
        (
            "wrong shape",
            rewrite(&m, |t, _| {
                let e = t.iter_mut().find(|(n, _, _)| n == "online.l1.weight").unwrap();
                e.1 = vec![e.1[1], e.1[0]];
            }),
            "`online.l1.weight` has shape",
        ),
        (
            "wrong dtype",
            rewrite(&m, |t, _| {
                let e = t.iter_mut().find(|(n, _, _)| n == "online.l1.bias").unwrap();
                e.2 =
                    e.2.chunks(4)
                        .flat_map(|c| {
                            (f32::from_le_bytes([c[0], c[1], c[2], c[3]]) as f64).to_le_bytes()
                        })
                        .collect();
            }),
            "`online.l1.bias` is F64",
        ),
        (
            "extra tensor",
            rewrite(&m, |t, _| t.push(("online.l9.weight".into(), vec![1], vec![0; 4]))),
            "unexpected tensors",
        ),
        (
            "wrong hidden",
            rewrite(&m, |_, meta| {
                meta.insert("hidden".into(), "32,16".into());
            }),
            "shape",
        ),
        (
            "no layout",
            rewrite(&m, |_, meta| {
                meta.remove("obs_dim");
            }),
            "`obs_dim` is missing",
        ),
        (
            "future version",
            rewrite(&m, |_, meta| {
                meta.insert("format_version".into(), "99".into());
            }),
            "version 99",
        ),
        (
            "not ours",
            rewrite(&m, |_, meta| {
                meta.insert("format".into(), "other".into());
            }),
            "`format`",
        ),
    ];
    for (what, bytes, needle) in cases {
        let err = Model::from_bytes(&bytes).expect_err(what);
        assert!(err.contains(needle), "{what}: `{err}` lacks `{needle}`");
    }
    let dir = tempfile::tempdir().unwrap();
    let e = Model::load(&dir.path().join("absent.safetensors")).unwrap_err().to_string();
    assert!(e.contains("absent.safetensors"), "{e}");
}

#[test]
fn a_model_with_a_non_finite_weight_is_neither_read_nor_written() {
    let m = trained_model();
    for (tensor, bad) in [
        ("average.l2.weight", f32::NAN),
        ("online.l1.bias", f32::INFINITY),
        ("adam.v.l3.bias", f32::NEG_INFINITY),
    ] {
        let bytes = rewrite(&m, |tensors, _| {
            let t = tensors.iter_mut().find(|t| t.0 == tensor).unwrap();
            t.2[4..8].copy_from_slice(&bad.to_le_bytes());
        });
        let err = Model::from_bytes(&bytes).expect_err(tensor);
        assert!(err.contains(&format!("tensor `{tensor}`")) && err.contains("non-finite"), "{err}");
        assert!(err.contains("flat index 1"), "names where: {err}");
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("model.safetensors");
    m.save(&path).unwrap();
    let before = std::fs::read(&path).unwrap();
    let mut diverged = m.clone();
    let n = diverged.average.len();
    diverged.average[n - 1] = f32::NAN;
    let e = diverged.save(&path).unwrap_err().to_string();
    assert!(e.contains("average.l") && e.contains("NaN"), "{e}");
    assert_eq!(std::fs::read(&path).unwrap(), before, "the last finite model is kept");
}
