//! A `policy.onnx` that `colav export` wrote, read back as colav's network, so that `colav
//! serve` acts with an exported policy exactly as with its model file. Only the graph
//! [`crate::onnx::policy`] writes is read: Gemm and Relu layers, the mu layer, Tanh, Mul.

use colav_naf::network::Layout;
use prost::Message;

use crate::onnx::{ModelProto, TensorProto};

/// Why an ONNX file is not a colav policy.
#[derive(Debug, thiserror::Error)]
#[error("{0}: not a policy.onnx written by `colav export`")]
pub struct ImportError(String);

/// The network and parameters of a `policy.onnx` (V's and L's rows of the output layer, which
/// acting does not use, as zeros), and its velocity bound.
#[derive(Debug, Clone, PartialEq)]
pub struct Imported {
    /// The network's shape.
    pub layout: Layout,
    /// Its parameters, colav's flat layout.
    pub params: Vec<f32>,
    /// The `velocity_bound` the graph scales its action by, rad/s.
    pub velocity_bound: Vec<f32>,
}

/// Reads the bytes of a `policy.onnx`.
pub fn policy(bytes: &[u8]) -> Result<Imported, ImportError> {
    let bad = |m: &str| ImportError(m.to_string());
    let model = ModelProto::decode(bytes).map_err(|e| ImportError(format!("undecodable ({e})")))?;
    let g = model.graph.ok_or_else(|| bad("no graph"))?;
    let init = |name: &str| g.initializer.iter().find(|t| t.name == name);
    // The layers: each a Gemm of the previous output, then Relu, until the Tanh.
    let mut layers: Vec<(&TensorProto, &TensorProto)> = Vec::new();
    let ops: Vec<&str> = g.node.iter().map(|n| n.op_type.as_str()).collect();
    let gemms = ops.iter().filter(|&&o| o == "Gemm").count();
    let mut want = ["Gemm", "Relu"].repeat(gemms.saturating_sub(1));
    want.extend(["Gemm", "Tanh", "Mul"]);
    if gemms < 2 || ops != want {
        return Err(ImportError(format!("operators {ops:?}")));
    }
    for n in g.node.iter().filter(|n| n.op_type == "Gemm") {
        let transposed = n.attribute.iter().any(|a| a.name == "transB" && a.i == 1);
        let (w, b) = (init(&n.input[1]), init(&n.input[2]));
        match (w, b, transposed) {
            (Some(w), Some(b), true) if w.dims.len() == 2 && b.dims.len() == 1 => {
                layers.push((w, b))
            }
            _ => return Err(bad("a Gemm without its weight, bias or transB")),
        }
    }
    let bound = g.node.last().and_then(|n| init(&n.input[1])).ok_or_else(|| bad("no scale"))?;
    let dims = |t: &TensorProto| t.dims.iter().map(|&d| d as usize).collect::<Vec<_>>();
    let (obs_dim, act_dim) = (dims(layers[0].0)[1], dims(layers[layers.len() - 1].0)[0]);
    let hidden: Vec<usize> = layers[..layers.len() - 1].iter().map(|(w, _)| dims(w)[0]).collect();
    if !(1..=colav_naf::network::MAX_ACT).contains(&act_dim) || bound.float_data.len() != act_dim {
        return Err(bad("an action size colav does not act with"));
    }
    let layout = Layout::new(obs_dim, act_dim, &hidden);
    let mut params = vec![0.0f32; layout.n_params()];
    let last = layers.len() - 1;
    for (l, ((w, b), (&(i, o), &(wo, bo)))) in
        layers.iter().zip(layout.layers().iter().zip(layout.offsets())).enumerate()
    {
        let (first, rows) = if l == last { (1, act_dim) } else { (0, o) };
        if dims(w) != [rows, i] || w.float_data.len() != rows * i || b.float_data.len() != rows {
            return Err(ImportError(format!("layer {} has shape {:?}", l + 1, w.dims)));
        }
        params[wo + first * i..wo + (first + rows) * i].copy_from_slice(&w.float_data);
        params[bo + first..bo + first + rows].copy_from_slice(&b.float_data);
    }
    Ok(Imported { layout, params, velocity_bound: bound.float_data.clone() })
}
