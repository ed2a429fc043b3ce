//! `colav serve`: the policy of a model file or of an exported policy.onnx, as a control node.

use crate::flags::{ServeArgs, Weights};
use anyhow::{Context, Result};
use colav_config::Config;

/// The policy and the configuration it was trained with, from a model file or from a
/// policy.onnx and the contract.json beside it.
fn load(args: &ServeArgs) -> Result<(colav_naf::Policy, Config)> {
    let path = &args.model;
    if path.extension().is_some_and(|e| e == "onnx") {
        let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
        let onnx =
            colav_export::import::policy(&bytes).with_context(|| path.display().to_string())?;
        let contract = path.with_file_name(colav_export::CONTRACT_FILE);
        let text = std::fs::read_to_string(&contract).with_context(|| {
            format!("reading {} (`colav export` writes it beside the graph)", contract.display())
        })?;
        let json: serde_json::Value = serde_json::from_str(&text)
            .with_context(|| format!("{}: not JSON", contract.display()))?;
        let cfg: Config = serde_json::from_value(json["trained_with"].clone())
            .with_context(|| format!("{}: its trained_with configuration", contract.display()))?;
        let bound: Vec<f32> = cfg.env.velocity_bound.iter().map(|&b| b as f32).collect();
        anyhow::ensure!(
            bound == onnx.velocity_bound,
            "{} scales by {:?}, but its contract's configuration by {bound:?}",
            path.display(),
            onnx.velocity_bound
        );
        return Ok((colav_naf::Policy::new(onnx.layout, onnx.params), cfg));
    }
    model_policy(path, args.weights)
}

/// The policy of a model file's `weights`, checked to fit the configuration it holds.
fn model_policy(path: &std::path::Path, weights: Weights) -> Result<(colav_naf::Policy, Config)> {
    let (model, cfg) = colav_agent::load_model(path)?;
    colav_agent::check_fits(&model, &cfg)?;
    Ok((weights.of(&model), cfg))
}

#[cfg(not(feature = "remote"))]
const NO_ZENOH: &str = "this colav was built without Zenoh, which `colav serve` talks over; \
     build it with `cargo build --release --bin colav --features colav-cli/remote`";

/// Whether a Zenoh endpoint is on this host's loopback.
#[cfg(feature = "remote")]
fn loopback(endpoint: &str) -> bool {
    let host = endpoint.split_once('/').map_or(endpoint, |(_, rest)| rest);
    ["127.", "localhost:", "[::1]:"].iter().any(|p| host.starts_with(p))
}

#[cfg(feature = "remote")]
pub(crate) fn serve(args: ServeArgs) -> Result<()> {
    anyhow::ensure!(
        loopback(&args.listen) || args.insecure,
        "`colav serve` has no authentication or encryption yet: listen on loopback \
         (tcp/127.0.0.1:PORT, the default) or pass --insecure to listen on {} anyway",
        args.listen
    );
    let (policy, base) = load(&args)?;
    let cfg = args.cfg.resolve_with(base, |_| {})?;
    let node = colav_serve::Node::new(&cfg, policy)?;
    let keys = colav_serve::wire::Keys::of(&args.name);
    println!(
        "serving {} on {} as node `{}`: states on {}, commands on {} (obstacle.speed {} m/s, dt {} s)",
        args.model.display(),
        args.listen,
        args.name,
        keys.state,
        keys.command,
        cfg.obstacle.speed,
        cfg.env.dt
    );
    static STOP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
    colav_serve::serve(node, &args.name, &args.listen, cfg.env.dt, &STOP)?;
    Ok(())
}

#[cfg(not(feature = "remote"))]
pub(crate) fn serve(args: ServeArgs) -> Result<()> {
    // The model is checked all the same, so that its errors come first.
    load(&args)?;
    anyhow::bail!(NO_ZENOH)
}

/// `colav bench serve`.
#[cfg(feature = "remote")]
pub(crate) fn bench(
    model: &std::path::Path,
    cfg: &crate::flags::ConfigArgs,
    episodes: u32,
    repeats: u32,
    json: bool,
) -> Result<()> {
    anyhow::ensure!(episodes >= 1 && repeats >= 1, "--episodes and --repeats must be >= 1");
    let (policy, base) = model_policy(model, Weights::Average)?;
    let cfg = cfg.resolve_with(base, |_| {})?;
    let r = colav_bench::serve::round_trip(&cfg, policy, episodes, repeats)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        println!(
            "colav serve on loopback, {} round trips at obstacle.speed {} m/s ({:.0}% braked): median over {repeats} repeats of p50 {:.3} ms, p99 {:.3} ms, slowest {:.3} ms",
            r.round_trips,
            cfg.obstacle.speed,
            100.0 * r.braked,
            r.p50_ms.median,
            r.p99_ms.median,
            r.max_ms.median
        );
    }
    Ok(())
}

#[cfg(not(feature = "remote"))]
pub(crate) fn bench(
    _: &std::path::Path,
    _: &crate::flags::ConfigArgs,
    _: u32,
    _: u32,
    _: bool,
) -> Result<()> {
    anyhow::bail!(NO_ZENOH)
}
