//! The benchmarks (`colav bench ...`): each runs the real code path of what it measures and prints medians.

use crate::flags::LatencyArgs;
use anyhow::{Context, Result};
use colav_config::{Config, Valid};

pub(crate) fn learner(
    cfg: &Config,
    updates: u32,
    repeats: u32,
    batches: &[usize],
    threads: &[usize],
    json: bool,
) -> Result<()> {
    anyhow::ensure!(updates >= 1 && repeats >= 1, "--updates and --repeats must be >= 1");
    anyhow::ensure!(batches.iter().all(|&b| b >= 1), "batch sizes must be >= 1");
    let (obs, act) = (colav_env::OBS_DIM, colav_env::ACT_DIM);
    let layout = colav_naf::Layout::new(obs, act, &cfg.naf.hidden);
    let peak = colav_bench::gemm_peak_gflops(1024, 15);
    let mut results = Vec::new();
    for (b, t) in batches.iter().flat_map(|&b| threads.iter().map(move |&t| (b, t))) {
        let naf = colav_config::NafConfig { threads: t, ..cfg.naf.clone() };
        let s = colav_bench::naf_updates_per_second(&naf, obs, act, b, updates, repeats);
        let flops = colav_bench::naf_update_flops(&layout, b);
        let gflops = s.median * flops / 1e9;
        let t = naf.update_threads().min(b);
        results.push(serde_json::json!({
            "batch": b, "threads": t, "updates_per_s": s, "mflop_per_update": flops / 1e6,
            "gflops": gflops, "share_of_gemm_peak": gflops / peak.max,
        }));
        if !json {
            println!(
                "batch {b:4}, {t} thread(s): median {:.0} updates/s (min {:.0}, max {:.0}); {:.1} MFLOP/update = {:.1} GFLOP/s, {:.0}% of the one-thread GEMM peak",
                s.median,
                s.min,
                s.max,
                flops / 1e6,
                gflops,
                100.0 * gflops / peak.max
            );
        }
    }
    let lat = colav_bench::policy_forward_micros(&cfg.naf, obs, act, 20_000, repeats);
    if json {
        let v = serde_json::json!({ "updates": results, "policy_forward_us": lat, "gemm_peak_gflops": peak });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "policy forward: median {:.2} us (min {:.2}, max {:.2})",
            lat.median, lat.min, lat.max
        );
        println!(
            "one-thread f32 GEMM peak (1024^3, faer): best {:.1} GFLOP/s (median {:.1})",
            peak.max, peak.median
        );
    }
    Ok(())
}

pub(crate) fn checkpoint(
    transitions: usize,
    repeats: u32,
    dir: &std::path::Path,
    json: bool,
) -> Result<()> {
    anyhow::ensure!(transitions >= 1 && repeats >= 1, "--transitions and --repeats must be >= 1");
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let r = colav_bench::checkpoint::checkpoint(transitions, repeats, dir)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(());
    }
    println!("checkpoint of {} transitions: {:.0} MB", r.transitions, r.bytes as f64 / 1e6);
    for s in [&r.stall_s, &r.write_s, &r.restore_s] {
        println!("  {:26} median {:.3} s (min {:.3}, max {:.3})", s.name, s.median, s.min, s.max);
    }
    Ok(())
}

pub(crate) fn transport(
    (batches, repeats, echoes): (u64, u32, u32),
    zenoh: Option<String>,
    peer_netns: Option<String>,
    json: bool,
) -> Result<()> {
    anyhow::ensure!(
        batches >= 2 && repeats >= 1 && echoes >= 1,
        "--batches >= 2, --repeats and --echoes >= 1"
    );
    if let Some(e) = &zenoh {
        let mut check = Config::default();
        check.transport.listen = e.clone();
        colav_episode::validate(check).context("--zenoh")?;
    }
    let run_id = format!("bench-{}", std::process::id());
    let n_params = colav_agent::layout_for(&Config::default()).n_params();
    let peer = |zenoh: Option<&str>| -> Result<std::process::Command> {
        let exe = std::env::current_exe()?;
        let mut c = match &peer_netns {
            Some(ns) if zenoh.is_some() => {
                let mut c = std::process::Command::new("ip");
                c.args(["netns", "exec", ns, "unshare", "-m", "sh", "-c"]);
                c.arg("mount -t tmpfs colav-shm /dev/shm && exec \"$0\" \"$@\"").arg(exe);
                c
            }
            _ => std::process::Command::new(exe),
        };
        c.args(["bench", "transport-peer", "--run-id", &run_id]).args([
            "--batches",
            &batches.to_string(),
            "--repeats",
            &repeats.to_string(),
            "--echoes",
            &echoes.to_string(),
        ]);
        if let Some(e) = zenoh {
            c.args(["--zenoh", e]);
        }
        Ok(c)
    };
    let r = colav_bench::transport::transport(
        &run_id,
        n_params,
        batches,
        repeats,
        echoes,
        peer(None)?,
    )?;
    let z: Option<colav_bench::transport::ZenohReport> = match &zenoh {
        #[cfg(feature = "remote")]
        Some(e) => {
            let sizes = (batches, repeats, echoes);
            Some(colav_bench::transport::zenoh(&run_id, e, n_params, sizes, peer(Some(e))?)?)
        }
        #[cfg(not(feature = "remote"))]
        Some(_) => anyhow::bail!("--zenoh: {}", colav_shm_types::REMOTE_NOT_BUILT),
        None => None,
    };
    if json {
        let both = serde_json::json!({ "iceoryx2": r, "zenoh": z });
        println!(
            "{}",
            serde_json::to_string_pretty(if z.is_some() { &both } else { &both["iceoryx2"] })?
        );
    } else {
        let (i, c, w) = (
            &r.iceoryx2_transitions_per_s,
            &r.crossbeam_transitions_per_s,
            &r.weights_round_trip_us,
        );
        println!(
            "iceoryx2, process to process: median {:.2} M transitions/s (min {:.2}, max {:.2})",
            i.median / 1e6,
            i.min / 1e6,
            i.max / 1e6
        );
        println!(
            "crossbeam, thread to thread:  median {:.2} M transitions/s (min {:.2}, max {:.2})",
            c.median / 1e6,
            c.min / 1e6,
            c.max / 1e6
        );
        println!(
            "weight broadcast ({} parameters, {:.0} KiB) round trip: median {:.1} us (min {:.1}, max {:.1})",
            r.n_params,
            r.n_params as f64 * 4.0 / 1024.0,
            w.median,
            w.min,
            w.max
        );
        if let Some(z) = &z {
            let (t, w) = (&z.transitions_per_s, &z.weights_round_trip_us);
            println!(
                "Zenoh at {}: median {:.3} M transitions/s (min {:.3}, max {:.3}); weight broadcast round trip median {:.0} us (min {:.0}, max {:.0})",
                z.endpoint,
                t.median / 1e6,
                t.min / 1e6,
                t.max / 1e6,
                w.median,
                w.min,
                w.max
            );
        }
    }
    Ok(())
}

pub(crate) fn env(cfg: &Valid, episodes: u32, repeats: u32, json: bool) -> Result<()> {
    anyhow::ensure!(episodes >= 1 && repeats >= 1, "--episodes and --repeats must be >= 1");
    let s = colav_bench::env_steps_per_second(cfg, episodes, repeats)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&s)?);
    } else {
        println!(
            "{}: median {:.0} (min {:.0}, max {:.0}) over {} repeats of {} episodes",
            s.name, s.median, s.min, s.max, repeats, episodes
        );
    }
    Ok(())
}

pub(crate) fn shield(args: &LatencyArgs) -> Result<()> {
    let cfg = checked(args)?;
    let (speed, episodes, repeats) = (args.speed, args.episodes, args.repeats);
    let r = colav_bench::shield::shield_latency(&cfg, speed, episodes, repeats)?;
    let mode = match cfg.shield.mode {
        colav_config::ShieldMode::Verified => "shield (verified mode)",
        colav_config::ShieldMode::Separation => "shield (separation mode)",
    };
    print_latency(mode, &r, args)
}

pub(crate) fn safety(args: &LatencyArgs) -> Result<()> {
    let cfg = checked(args)?;
    let (speed, episodes, repeats) = (args.speed, args.episodes, args.repeats);
    let r = colav_bench::shield::safety_latency(&cfg, speed, episodes, repeats)?;
    print_latency("safety layer (filter, gate, shield)", &r, args)
}

/// The configuration of a latency benchmark, its counts and speed checked.
fn checked(args: &LatencyArgs) -> Result<Valid> {
    anyhow::ensure!(
        args.episodes >= 1 && args.repeats >= 1,
        "--episodes and --repeats must be >= 1"
    );
    let speed = args.speed;
    anyhow::ensure!(speed.is_finite() && speed >= 0.0, "--speed must be a finite speed >= 0 m/s");
    args.cfg.resolve()
}

fn print_latency(what: &str, r: &colav_bench::shield::ShieldBench, a: &LatencyArgs) -> Result<()> {
    let (speed, repeats) = (a.speed, a.repeats);
    if a.json {
        println!("{}", serde_json::to_string_pretty(r)?);
    } else {
        println!(
            "{what}, {} states at {speed} m/s ({:.0}% braked): median over {repeats} repeats of p50 {:.2} us, p99 {:.2} us, slowest {:.2} us",
            r.states,
            100.0 * r.braked,
            r.p50_us.median,
            r.p99_us.median,
            r.max_us.median
        );
    }
    Ok(())
}

/// The other end of `bench transport`, which starts it.
pub(crate) fn transport_peer(
    run_id: &str,
    sizes: (u64, u32, u32),
    zenoh: Option<String>,
) -> Result<()> {
    let (batches, repeats, echoes) = sizes;
    match zenoh {
        #[cfg(feature = "remote")]
        Some(endpoint) => {
            let n_params = colav_agent::layout_for(&Config::default()).n_params();
            colav_bench::transport::transport_peer_zenoh(run_id, &endpoint, n_params, sizes)?
        }
        #[cfg(not(feature = "remote"))]
        Some(_) => anyhow::bail!("--zenoh: {}", colav_shm_types::REMOTE_NOT_BUILT),
        None => colav_bench::transport::transport_peer(run_id, batches, repeats, echoes)?,
    }
    Ok(())
}
