//! The exported graph computes colav's policy, and the contract describes colav's state vector.

use colav_config::Config;
use colav_env::ComauEnv;
use colav_export::onnx::{self, DimensionValue, ModelProto};
use colav_naf::network::Layout;
use prost::Message;
use rand::SeedableRng;

/// A network whose output layer is scaled up, so that its actions spread over (-1, 1) instead of
/// the near-zero actions of a fresh initialisation.
fn network(hidden: &[usize]) -> (Layout, Vec<f32>) {
    let layout = Layout::new(colav_env::OBS_DIM, colav_env::ACT_DIM, hidden);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
    let mut params = layout.init::<f32>(&mut rng);
    let (w, _) = *layout.offsets().last().unwrap();
    for p in &mut params[w..] {
        *p *= 300.0;
    }
    (layout, params)
}

/// The graph run as ONNX defines its operators (Gemm with transB: x W^T + b), in f64.
fn run_graph(m: &ModelProto, x: &[f32]) -> Vec<f64> {
    let g = m.graph.as_ref().unwrap();
    let init = |name: &str| g.initializer.iter().find(|t| t.name == name).unwrap();
    let mut values: std::collections::HashMap<String, Vec<f64>> = Default::default();
    values.insert(onnx::INPUT.into(), x.iter().map(|&v| v as f64).collect());
    for n in &g.node {
        let a = values[&n.input[0]].clone();
        let out = match n.op_type.as_str() {
            "Gemm" => {
                assert_eq!((n.attribute[0].name.as_str(), n.attribute[0].i), ("transB", 1));
                let (w, b) = (init(&n.input[1]), init(&n.input[2]));
                let (rows, cols) = (w.dims[0] as usize, w.dims[1] as usize);
                assert_eq!(cols, a.len());
                (0..rows)
                    .map(|r| {
                        let row = &w.float_data[r * cols..(r + 1) * cols];
                        b.float_data[r] as f64
                            + row.iter().zip(&a).map(|(&w, x)| w as f64 * x).sum::<f64>()
                    })
                    .collect()
            }
            "Relu" => a.iter().map(|v| v.max(0.0)).collect(),
            "Tanh" => a.iter().map(|v| v.tanh()).collect(),
            "Mul" => {
                a.iter().zip(&init(&n.input[1]).float_data).map(|(x, s)| x * *s as f64).collect()
            }
            other => panic!("unexpected operator {other}"),
        };
        values.insert(n.output[0].clone(), out);
    }
    values.remove(onnx::JOINT_VELOCITY).unwrap()
}

#[test]
fn the_graph_computes_colavs_policy_times_the_velocity_bound() {
    let cfg = Config::default();
    for hidden in [vec![64, 64], vec![32]] {
        let (layout, params) = network(&hidden);
        let bound: Vec<f32> = cfg.env.velocity_bound.iter().map(|&b| b as f32).collect();
        let model = onnx::policy(&layout, &params, &bound, &[]);
        // What the file holds, read back.
        let decoded = ModelProto::decode(&onnx::to_bytes(&model)[..]).unwrap();
        assert_eq!(decoded, model);
        let input = &decoded.graph.as_ref().unwrap().input[0];
        let shape = input.r#type.as_ref().unwrap().tensor_type.as_ref().unwrap().shape.as_ref();
        let dims: Vec<_> = shape.unwrap().dim.iter().map(|d| d.value.clone().unwrap()).collect();
        assert_eq!(dims, [DimensionValue::DimParam("batch".into()), DimensionValue::DimValue(24)]);

        let mut policy = colav_naf::Policy::new(layout.clone(), params.clone());
        let mut env = ComauEnv::new(&cfg.scene()).unwrap();
        let (mut obs, mut mu) = ([0.0f32; 24], [0.0f32; 6]);
        let (mut worst, mut spread) = (0.0f64, 0.0f64);
        for step in 0..300 {
            if step % 100 == 0 {
                env.reset(step);
            }
            env.observe(&mut obs);
            policy.mu(&obs, &mut mu);
            let graph = run_graph(&decoded, &obs);
            for j in 0..6 {
                let colav = mu[j] as f64 * cfg.env.velocity_bound[j];
                worst = worst.max((graph[j] - colav).abs());
                spread = spread.max(mu[j].abs() as f64);
            }
            env.step(&mu.map(|m| m as f64));
        }
        assert!(worst < 1e-5, "{hidden:?}: the graph is {worst} rad/s from colav's policy");
        assert!(spread > 0.5, "the test network acts ({spread})");
    }
}

#[test]
fn the_contract_names_every_entry_and_decodes_the_state_colav_builds() {
    for layout in ["comau-2", "comau-3", "comau-3t"] {
        let mut cfg = Config::default();
        cfg.apply_override(&format!("env.state={layout}")).unwrap();
        let entries = colav_export::contract::entries(&cfg);
        assert_eq!(entries.len(), colav_env::OBS_DIM, "{layout}");
        let names: std::collections::BTreeSet<_> = entries.iter().map(|e| &e.name).collect();
        assert_eq!(names.len(), entries.len(), "{layout}: every name is its own");
        assert!(entries.iter().enumerate().all(|(i, e)| e.index == i && e.scale > 0.0));

        let mut env = ComauEnv::new(&cfg.scene()).unwrap();
        env.reset(3);
        for _ in 0..40 {
            env.step(&[0.5, -0.3, 0.4, 0.2, -0.6, 0.1]);
        }
        let (po, vo) = env.obstacle_state();
        let (tip, target) = (env.tip(), env.target());
        let quantity = |name: &str| -> Option<f64> {
            let axis = |s: &str| match &s[s.len() - 1..] {
                "x" => 0,
                "y" => 1,
                _ => 2,
            };
            let j = |s: &str| s[s.len() - 1..].parse::<usize>().unwrap() - 1;
            Some(match name {
                n if n.starts_with("qd") => env.qd()[j(n)],
                n if n.starts_with('q') => env.q()[j(n)],
                n if n.starts_with("tip_") => tip[axis(n)],
                n if n.starts_with("target_offset_") => target[axis(n)] - tip[axis(n)],
                n if n.starts_with("obstacle_velocity_") => vo[axis(n)],
                n if n.starts_with("obstacle_") && n.len() == 10 => po[axis(n)],
                "obstacle_speed" => vo.norm(),
                _ => return None,
            })
        };
        let s = env.observation();
        let mut affine = 0;
        for e in &entries {
            match (quantity(&e.name), &e.formula) {
                (Some(x), None) => {
                    let want = (x - e.offset) / e.scale;
                    assert!(
                        (s[e.index] - want).abs() < 1e-12,
                        "{layout} {}: {} vs {want}",
                        e.name,
                        s[e.index]
                    );
                    affine += 1;
                }
                (None, Some(_)) => {}
                other => panic!("{layout} {}: {other:?}", e.name),
            }
        }
        assert_eq!(
            affine,
            if layout == "comau-2" {
                24
            } else if layout == "comau-3" {
                21
            } else {
                19
            }
        );
    }
}

#[test]
fn a_residual_or_pendulum_policy_is_refused_with_the_reason() {
    let mut cfg = Config::default();
    cfg.apply_override("env.residual=apf").unwrap();
    let e = colav_export::check_exportable(&cfg).unwrap_err().to_string();
    assert!(e.contains("env.residual = apf") && e.contains("correction"), "{e}");
    let mut cfg = Config::default();
    cfg.apply_override("env.kind=pendulum").unwrap();
    assert!(colav_export::check_exportable(&cfg).unwrap_err().to_string().contains("pendulum"));
    colav_export::check_exportable(&Config::default()).unwrap();
}

#[test]
fn export_writes_both_files_and_the_contract_holds_the_weights_hash() {
    let cfg = Config::default();
    let (layout, params) = network(&cfg.naf.hidden);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("deploy");
    let meta = Default::default();
    let src = colav_export::Source {
        layout: &layout,
        params: &params,
        path: std::path::Path::new("m.safetensors"),
        weights: "average",
        metadata: &meta,
    };
    let done = colav_export::export(&cfg, src, &out).unwrap();
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&done.contract).unwrap()).unwrap();
    assert_eq!(json["model"]["weights_sha256"], done.weights_sha256);
    assert_eq!(json["observation"]["entries"].as_array().unwrap().len(), 24);
    assert_eq!(json["dt"], cfg.env.dt);
    let m = ModelProto::decode(&std::fs::read(&done.onnx).unwrap()[..]).unwrap();
    let sha = m.metadata_props.iter().find(|p| p.key == "colav.weights_sha256").unwrap();
    assert_eq!(sha.value, done.weights_sha256);
    let mut other = params.clone();
    other[0] += 1e-3;
    assert_ne!(colav_export::weights_sha256(&other), done.weights_sha256);
    let names: Vec<_> = std::fs::read_dir(&out).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names.len(), 2, "no temporary file is left: {names:?}");
}

#[test]
fn an_exported_policy_reads_back_as_the_same_policy_and_other_graphs_are_refused() {
    let cfg = Config::default();
    let (layout, params) = network(&[64, 48]);
    let bound: Vec<f32> = cfg.env.velocity_bound.iter().map(|&b| b as f32).collect();
    let bytes = onnx::to_bytes(&onnx::policy(&layout, &params, &bound, &[]));
    let back = colav_export::import::policy(&bytes).unwrap();
    assert_eq!((back.layout.clone(), back.velocity_bound.clone()), (layout.clone(), bound));
    let (mut a, mut b) =
        (colav_naf::Policy::new(layout, params), colav_naf::Policy::new(back.layout, back.params));
    let mut env = ComauEnv::new(&cfg.scene()).unwrap();
    let (mut obs, mut mu_a, mut mu_b) = ([0.0f32; 24], [0.0f32; 6], [0.0f32; 6]);
    for _ in 0..100 {
        env.observe(&mut obs);
        a.mu(&obs, &mut mu_a);
        b.mu(&obs, &mut mu_b);
        assert_eq!(mu_a, mu_b, "the same network, bit for bit");
        env.step(&mu_a.map(|m| m as f64));
    }
    let mut m = ModelProto::decode(&bytes[..]).unwrap();
    m.graph.as_mut().unwrap().node.pop();
    let e = colav_export::import::policy(&onnx::to_bytes(&m)).unwrap_err().to_string();
    assert!(e.contains("not a policy.onnx written by `colav export`") && e.contains("Tanh"), "{e}");
    assert!(colav_export::import::policy(b"not onnx").is_err());
}
