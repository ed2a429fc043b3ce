//! A trained policy out of colav (`colav export`): `policy.onnx`, the greedy policy mu(s) from
//! colav's state vector to the joint velocity command, its action scale baked in
//! ([`onnx::policy`]); and `contract.json` beside it, what the state vector's every entry and
//! the command mean ([`contract::Contract`]).
//!
//! Only a policy whose action is the command itself is exported: a residual policy's action
//! is a correction to a classic controller's command, and the controller is not in the graph.

pub mod contract;
pub mod import;
pub mod onnx;

use std::path::{Path, PathBuf};

use colav_config::{Config, EnvKind, Residual};
use colav_naf::network::Layout;
use sha2::{Digest, Sha256};

/// The ONNX file's name in the output directory.
pub const ONNX_FILE: &str = "policy.onnx";
/// The contract's name in the output directory.
pub const CONTRACT_FILE: &str = "contract.json";

/// Why a policy could not be exported.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The policy is not one that ONNX alone can stand for.
    #[error("{0}")]
    Unsupported(String),
    /// Writing failed.
    #[error("{path}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// The policy to export: a network, its parameters and where they come from.
#[derive(Debug, Clone, Copy)]
pub struct Source<'a> {
    /// The network's shape.
    pub layout: &'a Layout,
    /// Its parameters, colav's flat layout.
    pub params: &'a [f32],
    /// The model file they come from.
    pub path: &'a Path,
    /// Which of its parameter sets they are.
    pub weights: &'a str,
    /// The model file's metadata.
    pub metadata: &'a std::collections::BTreeMap<String, String>,
}

/// What [`export`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Exported {
    /// The ONNX file.
    pub onnx: PathBuf,
    /// The contract.
    pub contract: PathBuf,
    /// SHA-256 of the exported parameters, hex.
    pub weights_sha256: String,
}

/// Writes `policy.onnx` and `contract.json` for `source`, a policy of `cfg`'s task, into
/// `out` (created if missing; each file written whole, then renamed into place).
pub fn export(cfg: &Config, source: Source<'_>, out: &Path) -> Result<Exported, ExportError> {
    check_exportable(cfg)?;
    let sha = weights_sha256(source.params);
    let bound: Vec<f32> = cfg.env.velocity_bound.iter().map(|&b| b as f32).collect();
    let meta = [
        ("colav.weights_sha256".to_string(), sha.clone()),
        ("colav.state".to_string(), colav_env::state_layout(cfg.env.state).to_string()),
        ("colav.contract".to_string(), CONTRACT_FILE.to_string()),
    ];
    let model = onnx::policy(source.layout, source.params, &bound, &meta);
    let contract = contract::Contract::new(
        cfg,
        source.path.display().to_string(),
        source.weights.to_string(),
        sha.clone(),
        source.metadata.clone(),
    );
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ExportError::Io { path, source }
    };
    std::fs::create_dir_all(out).map_err(io(out))?;
    let (onnx_path, contract_path) = (out.join(ONNX_FILE), out.join(CONTRACT_FILE));
    let json = serde_json::to_vec_pretty(&contract).expect("the contract serialises");
    write_atomic(&onnx_path, &onnx::to_bytes(&model)).map_err(io(&onnx_path))?;
    write_atomic(&contract_path, &json).map_err(io(&contract_path))?;
    Ok(Exported { onnx: onnx_path, contract: contract_path, weights_sha256: sha })
}

/// Refuses a task whose policy ONNX alone cannot stand for.
pub fn check_exportable(cfg: &Config) -> Result<(), ExportError> {
    if cfg.env.kind != EnvKind::Comau {
        let kind = cfg.env.kind;
        return Err(ExportError::Unsupported(format!(
            "the model is for the {kind} task; export is for policies of the comau arm"
        )));
    }
    if cfg.env.residual != Residual::None {
        let r = cfg.env.residual;
        return Err(ExportError::Unsupported(format!(
            "the model was trained with env.residual = {r}: its action is a correction to the \
             {r} controller's command, and that controller is not in an ONNX graph; export a \
             model trained with env.residual = none"
        )));
    }
    Ok(())
}

/// SHA-256 of parameters as their little-endian bytes, hex.
pub fn weights_sha256(params: &[f32]) -> String {
    let mut h = Sha256::new();
    for p in params {
        h.update(p.to_le_bytes());
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    std::fs::write(&tmp, bytes).and_then(|()| std::fs::rename(&tmp, path)).inspect_err(|_| {
        let _ = std::fs::remove_file(&tmp);
    })
}
