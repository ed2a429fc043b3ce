//! The greedy policy as an ONNX graph.
//!
//! The messages are the part of ONNX's `onnx.proto` (IR version 8) that a feed-forward graph
//! with stored weights uses, declared for prost with the field numbers of onnx.proto; prost
//! encodes them. The graph, for a layout with hidden widths h_1..h_n:
//!
//! ```text
//! observation [batch, obs_dim]
//!   -> Gemm(W_1, b_1, transB) -> Relu -> ... -> Gemm(W_n, b_n, transB) -> Relu
//!   -> Gemm(W_mu, b_mu, transB) -> Tanh                      = action [batch, act_dim]
//!   -> Mul(velocity_bound)                                   = joint_velocity [batch, act_dim]
//! ```
//!
//! W_mu and b_mu are the mu rows of the NAF output layer (V and L are not needed to act), so
//! `action` is colav's mu(s) and `joint_velocity` the command in rad/s it stands for.

use colav_naf::network::Layout;
use prost::Message;

/// The ONNX IR version written (ONNX 1.13 and later read it).
pub const IR_VERSION: i64 = 8;
/// The operator set imported: Gemm, Relu, Tanh and Mul as they are since opset 13 or 14.
pub const OPSET: i64 = 17;
/// The graph's input: the state vector, as `colav eval` feeds it to the network.
pub const INPUT: &str = "observation";
/// The graph's output of the normalised command, in [-1, 1] per joint.
pub const ACTION: &str = "action";
/// The graph's output of the joint velocity command, rad/s.
pub const JOINT_VELOCITY: &str = "joint_velocity";
/// The name of the batch dimension.
pub const BATCH: &str = "batch";

/// `ModelProto`.
#[derive(Clone, PartialEq, Message)]
pub struct ModelProto {
    #[prost(int64, tag = "1")]
    pub ir_version: i64,
    #[prost(message, repeated, tag = "8")]
    pub opset_import: Vec<OperatorSetIdProto>,
    #[prost(string, tag = "2")]
    pub producer_name: String,
    #[prost(string, tag = "3")]
    pub producer_version: String,
    #[prost(string, tag = "6")]
    pub doc_string: String,
    #[prost(message, optional, tag = "7")]
    pub graph: Option<GraphProto>,
    #[prost(message, repeated, tag = "14")]
    pub metadata_props: Vec<StringStringEntryProto>,
}

/// `OperatorSetIdProto`.
#[derive(Clone, PartialEq, Message)]
pub struct OperatorSetIdProto {
    #[prost(string, tag = "1")]
    pub domain: String,
    #[prost(int64, tag = "2")]
    pub version: i64,
}

/// `StringStringEntryProto`.
#[derive(Clone, PartialEq, Message)]
pub struct StringStringEntryProto {
    #[prost(string, tag = "1")]
    pub key: String,
    #[prost(string, tag = "2")]
    pub value: String,
}

/// `GraphProto`.
#[derive(Clone, PartialEq, Message)]
pub struct GraphProto {
    #[prost(message, repeated, tag = "1")]
    pub node: Vec<NodeProto>,
    #[prost(string, tag = "2")]
    pub name: String,
    #[prost(message, repeated, tag = "5")]
    pub initializer: Vec<TensorProto>,
    #[prost(string, tag = "10")]
    pub doc_string: String,
    #[prost(message, repeated, tag = "11")]
    pub input: Vec<ValueInfoProto>,
    #[prost(message, repeated, tag = "12")]
    pub output: Vec<ValueInfoProto>,
}

/// `NodeProto`.
#[derive(Clone, PartialEq, Message)]
pub struct NodeProto {
    #[prost(string, repeated, tag = "1")]
    pub input: Vec<String>,
    #[prost(string, repeated, tag = "2")]
    pub output: Vec<String>,
    #[prost(string, tag = "3")]
    pub name: String,
    #[prost(string, tag = "4")]
    pub op_type: String,
    #[prost(message, repeated, tag = "5")]
    pub attribute: Vec<AttributeProto>,
}

/// `AttributeProto` (integer attributes only).
#[derive(Clone, PartialEq, Message)]
pub struct AttributeProto {
    #[prost(string, tag = "1")]
    pub name: String,
    #[prost(int64, tag = "3")]
    pub i: i64,
    /// `AttributeType`: 2 is INT.
    #[prost(int32, tag = "20")]
    pub r#type: i32,
}

/// `TensorProto` (float tensors only).
#[derive(Clone, PartialEq, Message)]
pub struct TensorProto {
    #[prost(int64, repeated, tag = "1")]
    pub dims: Vec<i64>,
    /// `DataType`: 1 is FLOAT.
    #[prost(int32, tag = "2")]
    pub data_type: i32,
    #[prost(float, repeated, tag = "4")]
    pub float_data: Vec<f32>,
    #[prost(string, tag = "8")]
    pub name: String,
}

/// `ValueInfoProto`.
#[derive(Clone, PartialEq, Message)]
pub struct ValueInfoProto {
    #[prost(string, tag = "1")]
    pub name: String,
    #[prost(message, optional, tag = "2")]
    pub r#type: Option<TypeProto>,
    #[prost(string, tag = "3")]
    pub doc_string: String,
}

/// `TypeProto` (tensor types only: its `tensor_type`, field 1 of the oneof).
#[derive(Clone, PartialEq, Message)]
pub struct TypeProto {
    #[prost(message, optional, tag = "1")]
    pub tensor_type: Option<TensorTypeProto>,
}

/// `TypeProto.Tensor`.
#[derive(Clone, PartialEq, Message)]
pub struct TensorTypeProto {
    #[prost(int32, tag = "1")]
    pub elem_type: i32,
    #[prost(message, optional, tag = "2")]
    pub shape: Option<TensorShapeProto>,
}

/// `TensorShapeProto`.
#[derive(Clone, PartialEq, Message)]
pub struct TensorShapeProto {
    #[prost(message, repeated, tag = "1")]
    pub dim: Vec<Dimension>,
}

/// `TensorShapeProto.Dimension`: a fixed size (`dim_value`, 1) or a named one (`dim_param`, 2).
#[derive(Clone, PartialEq, Message)]
pub struct Dimension {
    #[prost(oneof = "DimensionValue", tags = "1, 2")]
    pub value: Option<DimensionValue>,
}

/// The oneof of [`Dimension`].
#[derive(Clone, PartialEq, prost::Oneof)]
pub enum DimensionValue {
    #[prost(int64, tag = "1")]
    DimValue(i64),
    #[prost(string, tag = "2")]
    DimParam(String),
}

/// ONNX's FLOAT element type.
const FLOAT: i32 = 1;
/// ONNX's INT attribute type.
const INT: i32 = 2;

/// The ONNX model of the greedy policy of the network `layout` with parameters `params`
/// (colav's flat layout), its command scaled by `velocity_bound` (rad/s per unit), with
/// `metadata` as its metadata properties.
pub fn policy(
    layout: &Layout,
    params: &[f32],
    velocity_bound: &[f32],
    metadata: &[(String, String)],
) -> ModelProto {
    assert_eq!(params.len(), layout.n_params(), "parameters do not match the layout");
    assert_eq!(velocity_bound.len(), layout.act_dim, "one velocity bound per joint");
    let mut g = GraphProto { name: "colav_policy".into(), ..Default::default() };
    let last = layout.layers().len() - 1;
    let mut x = INPUT.to_string();
    for (l, (&(i, o), &(w, b))) in layout.layers().iter().zip(layout.offsets()).enumerate() {
        // The output layer's rows are V, then mu, then L: acting needs mu's.
        let (first, rows) = if l == last { (1, layout.act_dim) } else { (0, o) };
        let (wn, bn, z) =
            (format!("l{}.weight", l + 1), format!("l{}.bias", l + 1), format!("z{}", l + 1));
        let weight = params[w + first * i..w + (first + rows) * i].to_vec();
        g.initializer.push(tensor(&wn, &[rows, i], weight));
        g.initializer.push(tensor(&bn, &[rows], params[b + first..b + first + rows].to_vec()));
        let gemm = node("Gemm", &[&x, &wn, &bn], &z);
        g.node.push(NodeProto { attribute: vec![int_attribute("transB", 1)], ..gemm });
        x = if l == last {
            g.node.push(node("Tanh", &[&z], ACTION));
            ACTION.into()
        } else {
            let a = format!("a{}", l + 1);
            g.node.push(node("Relu", &[&z], &a));
            a
        };
    }
    g.initializer.push(tensor("velocity_bound", &[layout.act_dim], velocity_bound.to_vec()));
    g.node.push(node("Mul", &[ACTION, "velocity_bound"], JOINT_VELOCITY));
    let act = layout.act_dim;
    g.input.push(value(INPUT, layout.obs_dim, "the state vector, contract.json `observation`"));
    g.output.push(value(ACTION, act, "the normalised command mu(s), in [-1, 1] per joint"));
    g.output.push(value(JOINT_VELOCITY, act, "the joint velocity command, rad/s"));
    ModelProto {
        ir_version: IR_VERSION,
        opset_import: vec![OperatorSetIdProto { domain: String::new(), version: OPSET }],
        producer_name: "colav".into(),
        producer_version: env!("CARGO_PKG_VERSION").into(),
        doc_string: "colav's greedy NAF policy mu(s); what its input and outputs mean is in \
                     contract.json beside it"
            .into(),
        graph: Some(g),
        metadata_props: metadata
            .iter()
            .map(|(k, v)| StringStringEntryProto { key: k.clone(), value: v.clone() })
            .collect(),
    }
}

/// The bytes of an `.onnx` file.
pub fn to_bytes(model: &ModelProto) -> Vec<u8> {
    model.encode_to_vec()
}

fn tensor(name: &str, dims: &[usize], data: Vec<f32>) -> TensorProto {
    debug_assert_eq!(dims.iter().product::<usize>(), data.len());
    TensorProto {
        dims: dims.iter().map(|&d| d as i64).collect(),
        data_type: FLOAT,
        float_data: data,
        name: name.into(),
    }
}

fn node(op: &str, inputs: &[&str], output: &str) -> NodeProto {
    NodeProto {
        input: inputs.iter().map(|s| s.to_string()).collect(),
        output: vec![output.into()],
        name: output.into(),
        op_type: op.into(),
        attribute: Vec::new(),
    }
}

fn int_attribute(name: &str, i: i64) -> AttributeProto {
    AttributeProto { name: name.into(), i, r#type: INT }
}

/// A float tensor of shape [batch, width].
fn value(name: &str, width: usize, doc: &str) -> ValueInfoProto {
    let dim = |v| Dimension { value: Some(v) };
    let shape = TensorShapeProto {
        dim: vec![
            dim(DimensionValue::DimParam(BATCH.into())),
            dim(DimensionValue::DimValue(width as i64)),
        ],
    };
    ValueInfoProto {
        name: name.into(),
        r#type: Some(TypeProto {
            tensor_type: Some(TensorTypeProto { elem_type: FLOAT, shape: Some(shape) }),
        }),
        doc_string: doc.into(),
    }
}
