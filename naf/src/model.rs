//! `model.safetensors`: online, target and averaged parameters, Adam's moments and step, and
//! metadata with the layout, so that the file loads with Python's `safetensors` and names its
//! tensors plainly (`online.l1.weight` is layer 1's `[out, in]` weight).

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use safetensors::tensor::{Dtype, SafeTensors};

use crate::adam::Adam;
use crate::network::Layout;

/// Version of the file layout written by this code (2 added the `average` tensors).
pub const FORMAT_VERSION: &str = "2";
/// Value of the `format` metadata key.
pub const FORMAT: &str = "colav-naf";

/// Why a model file could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// Reading or writing failed.
    #[error("model file {path}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The file could not be written; the previous one is unchanged.
    #[error(transparent)]
    Write(#[from] crate::tensors::WriteError),
    /// The model does not fit the task it is asked to act in.
    #[error("{0}")]
    Mismatch(String),
    /// A parameter is NaN or infinite: a diverged training, never written and never acted on.
    #[error("tensor `{tensor}` holds a non-finite value ({value} at flat index {index})")]
    NonFinite {
        /// The tensor's name in the file.
        tensor: String,
        /// Its first non-finite entry.
        index: usize,
        /// That entry.
        value: f32,
    },
    /// The file is not a valid colav model.
    #[error("{path}: not a valid colav model file: {message}")]
    Invalid {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
}

/// Everything a model file holds.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    /// Network shape.
    pub layout: Layout,
    /// Online parameters, flat.
    pub online: Vec<f32>,
    /// Target parameters, flat.
    pub target: Vec<f32>,
    /// Running average of the online parameters, flat: the policy evaluations act with.
    pub average: Vec<f32>,
    /// Optimiser state.
    pub adam: Adam<f32>,
    /// Further metadata (environment, setting, updates, ...).
    pub extra: BTreeMap<String, String>,
}

fn tensor_names(layout: &Layout, prefix: &str) -> Vec<(String, Vec<usize>)> {
    let mut v = Vec::new();
    for (k, &(i, o)) in layout.layers().iter().enumerate() {
        v.push((format!("{prefix}.l{}.weight", k + 1), vec![o, i]));
        v.push((format!("{prefix}.l{}.bias", k + 1), vec![o]));
    }
    v
}

const GROUPS: [&str; 5] = ["online", "target", "average", "adam.m", "adam.v"];

impl Model {
    /// The parameters and optimiser state of an agent, with `extra` metadata.
    pub fn from_agent(agent: &crate::Naf<f32>, extra: BTreeMap<String, String>) -> Self {
        Self {
            layout: agent.layout().clone(),
            online: agent.online.clone(),
            target: agent.target.clone(),
            average: agent.average.clone(),
            adam: agent.adam.clone(),
            extra,
        }
    }

    /// Its tensors, named `<group>.l<k>.weight|bias`, for a safetensors file.
    pub fn tensors(&self) -> Vec<crate::tensors::Tensor<'_>> {
        let n = self.layout.n_params();
        assert!(
            self.online.len() == n
                && self.target.len() == n
                && self.average.len() == n
                && self.adam.m.len() == n
                && self.adam.v.len() == n,
            "model parts do not match the layout"
        );
        let flats = [&self.online, &self.target, &self.average, &self.adam.m, &self.adam.v];
        let mut out = Vec::new();
        for (group, flat) in GROUPS.iter().zip(flats) {
            let mut off = 0;
            for (name, shape) in tensor_names(&self.layout, group) {
                let len: usize = shape.iter().product();
                out.push(crate::tensors::Tensor::f32(name, shape, &flat[off..off + len]));
                off += len;
            }
        }
        out
    }

    /// Its metadata: `extra`, the format and the layout.
    pub fn metadata(&self) -> BTreeMap<String, String> {
        let mut meta = self.extra.clone();
        meta.insert("format".into(), FORMAT.into());
        meta.insert("format_version".into(), FORMAT_VERSION.into());
        meta.insert("obs_dim".into(), self.layout.obs_dim.to_string());
        meta.insert("act_dim".into(), self.layout.act_dim.to_string());
        meta.insert(
            "hidden".into(),
            self.layout.hidden.iter().map(|h| h.to_string()).collect::<Vec<_>>().join(","),
        );
        meta.insert("adam_step".into(), self.adam.step.to_string());
        meta
    }

    /// The file's bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        crate::tensors::to_bytes(&self.tensors(), &self.metadata())
    }

    /// An agent's model with a run's metadata: the task, the state layout its observations
    /// follow, the setting, the whole configuration and the given counters.
    pub fn for_run(
        agent: &crate::Naf<f32>,
        cfg: &colav_config::Config,
        state: &str,
        counters: &[(&str, String)],
    ) -> Self {
        let mut extra = BTreeMap::new();
        extra.insert("env".to_string(), cfg.env.kind.to_string());
        extra.insert("state".to_string(), state.to_string());
        extra.insert("setting".to_string(), cfg.env.setting.to_string());
        extra.insert("config".to_string(), cfg.to_toml());
        for (k, v) in counters {
            extra.insert(k.to_string(), v.clone());
        }
        Self::from_agent(agent, extra)
    }

    /// The configuration the model was trained with, if its metadata holds one.
    pub fn config(&self) -> Option<Result<colav_config::Config, colav_config::ConfigError>> {
        self.extra
            .get("config")
            .map(|t| colav_config::Config::from_toml_str(t, "the model's metadata"))
    }

    /// Checks that the model fits a task `env` of network `layout` whose states follow
    /// `state`.
    pub fn check_fits(&self, layout: &Layout, env: &str, state: &str) -> Result<(), ModelError> {
        let m = &self.layout;
        if m.obs_dim != layout.obs_dim || m.act_dim != layout.act_dim {
            return Err(ModelError::Mismatch(format!(
                "the model maps {} states to {} actions, but env `{env}` has {} and {}",
                m.obs_dim, m.act_dim, layout.obs_dim, layout.act_dim
            )));
        }
        match self.extra.get("state") {
            Some(s) if s == state => Ok(()),
            Some(s) => Err(ModelError::Mismatch(format!(
                "the model was trained on the state `{s}`, but env `{env}` now gives `{state}`: retrain it"
            ))),
            None => Err(ModelError::Mismatch(format!(
                "the model names no state layout: it predates `{state}`; retrain it"
            ))),
        }
    }

    /// Writes the file atomically: to a temporary file beside it, then renamed over it, so a
    /// crash never leaves a half-written model.
    /// A model with a non-finite parameter is refused: the file keeps its last finite model.
    pub fn save(&self, path: &Path) -> Result<(), ModelError> {
        self.check_finite()?;
        Ok(crate::tensors::write_atomic(path, &self.tensors(), &self.metadata())?)
    }

    /// The first non-finite parameter, named as in the file, if there is one.
    pub fn check_finite(&self) -> Result<(), ModelError> {
        let flats = [&self.online, &self.target, &self.average, &self.adam.m, &self.adam.v];
        for (group, flat) in GROUPS.iter().zip(flats) {
            let mut start = 0;
            for (name, shape) in tensor_names(&self.layout, group) {
                let len: usize = shape.iter().product();
                let part = &flat[start..start + len];
                if let Some(index) = part.iter().position(|x| !x.is_finite()) {
                    return Err(ModelError::NonFinite { tensor: name, index, value: part[index] });
                }
                start += len;
            }
        }
        Ok(())
    }

    /// Reads and checks a model file.
    pub fn load(path: &Path) -> Result<Self, ModelError> {
        let bytes = std::fs::read(path)
            .map_err(|source| ModelError::Io { path: path.display().to_string(), source })?;
        Self::from_bytes(&bytes)
            .map_err(|message| ModelError::Invalid { path: path.display().to_string(), message })
    }

    /// Parses and checks bytes: every tensor present with the right dtype and shape, nothing
    /// extra, metadata consistent.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, String> {
        let (st, meta) = crate::tensors::parse(bytes)?;
        let format = meta.get("format").map(String::as_str).unwrap_or("");
        if format != FORMAT {
            return Err(format!("metadata `format` is `{format}`, expected `{FORMAT}`"));
        }
        Self::from_tensors(&st, meta, true)
    }

    /// The model held in `st` (also inside a checkpoint, whose other tensors `strict == false`
    /// allows), checked as [`Model::from_bytes`] does.
    pub fn from_tensors(
        st: &SafeTensors<'_>,
        meta: HashMap<String, String>,
        strict: bool,
    ) -> Result<Self, String> {
        let get = |k: &str| meta.get(k).ok_or_else(|| format!("metadata key `{k}` is missing"));
        if get("format_version")? != FORMAT_VERSION {
            return Err(format!(
                "format version {} is not supported (this build reads {FORMAT_VERSION})",
                get("format_version")?
            ));
        }
        let num = |k: &str| -> Result<usize, String> {
            get(k)?.parse::<usize>().map_err(|_| format!("metadata `{k}` is not a number"))
        };
        let (obs_dim, act_dim) = (num("obs_dim")?, num("act_dim")?);
        let hidden: Vec<usize> = get("hidden")?
            .split(',')
            .map(|h| {
                h.trim()
                    .parse::<usize>()
                    .map_err(|_| "metadata `hidden` is not a list of widths".to_string())
            })
            .collect::<Result<_, _>>()?;
        if obs_dim == 0
            || !(1..=crate::network::MAX_ACT).contains(&act_dim)
            || hidden.is_empty()
            || hidden.contains(&0)
        {
            return Err(format!(
                "metadata describes an impossible network: obs {obs_dim}, act {act_dim}, hidden {hidden:?}"
            ));
        }
        let layout = Layout::new(obs_dim, act_dim, &hidden);
        let step = get("adam_step")?
            .parse::<u64>()
            .map_err(|_| "metadata `adam_step` is not a number".to_string())?;

        let mut flats: Vec<Vec<f32>> = Vec::new();
        let mut expected = 0;
        for group in GROUPS {
            let mut flat = Vec::with_capacity(layout.n_params());
            for (name, shape) in tensor_names(&layout, group) {
                expected += 1;
                let t = st.tensor(&name).map_err(|_| format!("tensor `{name}` is missing"))?;
                if t.dtype() != Dtype::F32 {
                    return Err(format!("tensor `{name}` is {:?}, expected F32", t.dtype()));
                }
                if t.shape() != shape.as_slice() {
                    return Err(format!(
                        "tensor `{name}` has shape {:?}, expected {shape:?}",
                        t.shape()
                    ));
                }
                flat.extend(
                    t.data().chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])),
                );
            }
            flats.push(flat);
        }
        if strict && st.len() != expected {
            let known: Vec<String> =
                GROUPS.iter().flat_map(|g| tensor_names(&layout, g)).map(|(n, _)| n).collect();
            let extra: Vec<String> = st
                .names()
                .into_iter()
                .filter(|n| !known.iter().any(|k| k == *n))
                .map(String::from)
                .collect();
            return Err(format!("unexpected tensors {extra:?}"));
        }
        let reserved = ["format", "format_version", "obs_dim", "act_dim", "hidden", "adam_step"];
        let extra = meta.into_iter().filter(|(k, _)| !reserved.contains(&k.as_str())).collect();
        let [online, target, average, m, v]: [Vec<f32>; 5] =
            flats.try_into().expect("one flat vector per group");
        let model = Self { layout, online, target, average, adam: Adam { m, v, step }, extra };
        model.check_finite().map_err(|e| e.to_string())?;
        Ok(model)
    }
}
