//! The charts are PNGs of the documented size that show their data (decoded and looked at).

#[path = "common/pixels.rs"]
mod pixels;

use std::path::Path;

use pixels::{decode, share};

fn write_run(dir: &Path, seed_shift: f64) {
    std::fs::create_dir_all(dir).unwrap();
    let mut m = String::from(
        "kind,time_s,actor,episode,steps,return,final_distance,min_distance,min_clearance,collided,policy_version,updates,loss,mean_q,updates_per_s,replay_size,inserts_per_s,policy_lag\n",
    );
    let mut c = String::from(
        "episode,steps,updates,train_seconds,mean_return,collision_rate,reach_rate,mean_final_distance\n",
    );
    for e in 0..200u32 {
        let x = e as f64;
        let ret = -40000.0 * (-x / 50.0).exp() - 3000.0 + 500.0 * (x * 0.7).sin();
        m += &format!("episode,{x},0,{e},360,{ret},0.1,0.05,0.02,0,{e},,,,,,,\n");
        m += &format!(
            "learner,{x},,,,,,,,,,{},{},-3,900,{},360,0\n",
            e * 360,
            2.0 * (-x / 40.0).exp() + 0.01,
            e * 360
        );
        if e % 20 == 19 {
            let reach = (x / 200.0 + seed_shift).min(1.0);
            c += &format!("{},0,0,{x},{ret},{},{reach},0.1\n", e + 1, 0.5 * (1.0 - reach));
        }
    }
    std::fs::write(dir.join("metrics.csv"), m).unwrap();
    std::fs::write(dir.join("eval_curve.csv"), c).unwrap();
}

const BLUE: [u8; 3] = [0, 114, 178];
const ORANGE: [u8; 3] = [213, 94, 0];
const GREEN: [u8; 3] = [0, 158, 115];

#[test]
fn a_run_s_charts_have_the_size_and_show_both_panels() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("scratch-s0");
    write_run(&run, 0.0);
    let made = colav_plot::run_plots(&run, &run).unwrap();
    assert_eq!(made.len(), 2);
    let (w, h, px) = decode(&run.join("training.png"));
    assert_eq!((w, h), colav_plot::SIZE);
    // Not blank: the return in blue in the top half, the loss in orange in the bottom half.
    assert!(share(&px, (w, h), BLUE, 0.05, 0.45) > 0.002, "no return curve");
    assert!(share(&px, (w, h), ORANGE, 0.55, 0.95) > 0.002, "no loss curve");
    assert!(share(&px, (w, h), ORANGE, 0.05, 0.45) < 0.0005, "loss in the return's panel");
    // Text is drawn: dark pixels beyond the grid and curves.
    assert!(share(&px, (w, h), [0, 0, 0], 0.0, 1.0) > 0.001, "no text");
    let (w, h, px) = decode(&run.join("eval_curve.png"));
    assert_eq!((w, h), colav_plot::SIZE);
    assert!(share(&px, (w, h), GREEN, 0.0, 1.0) > 0.001, "no reach curve");
}

#[test]
fn several_seeds_make_bands_and_a_trace_shows_one_episode() {
    let dir = tempfile::tempdir().unwrap();
    let runs: Vec<_> = ["scratch-s0", "scratch-s1", "model-s0", "model-s1"]
        .iter()
        .enumerate()
        .map(|(i, n)| {
            let r = dir.path().join(n);
            write_run(&r, 0.1 * i as f64);
            r
        })
        .collect();
    let groups = colav_plot::group(&runs);
    assert_eq!(
        groups.iter().map(|g| (g.0.as_str(), g.1.len())).collect::<Vec<_>>(),
        vec![("scratch", 2), ("model", 2)]
    );
    let out = dir.path().join("compare.png");
    colav_plot::compare(&groups, &out).unwrap();
    let (w, h, px) = decode(&out);
    assert_eq!((w, h), colav_plot::SIZE);
    assert!(
        share(&px, (w, h), BLUE, 0.0, 0.5) > 0.001 && share(&px, (w, h), ORANGE, 0.0, 0.5) > 0.001
    );
    // The band: a light tint of the first colour, not only its line.
    let tint = [209, 227, 240];
    assert!(share(&px, (w, h), tint, 0.0, 0.5) > 0.001, "no spread band");

    let trace = dir.path().join("t.csv");
    let mut t = String::from("episode,step,d_target,d_obstacle\n");
    for e in 0..2 {
        for s in 1..=360 {
            let x = s as f64;
            t += &format!("{e},{s},{},{}\n", 0.7 * (-x / 30.0).exp(), 0.2 + 0.1 * (x / 20.0).sin());
        }
    }
    std::fs::write(&trace, t).unwrap();
    let png = dir.path().join("trace.png");
    colav_plot::trace(&trace, Some(1), 0.05, &png).unwrap();
    let (w, h, px) = decode(&png);
    assert_eq!((w, h), colav_plot::SIZE);
    assert!(
        share(&px, (w, h), BLUE, 0.05, 0.45) > 0.001
            && share(&px, (w, h), ORANGE, 0.55, 0.95) > 0.001
    );
    let err = colav_plot::trace(&trace, Some(7), 0.05, &png).unwrap_err().to_string();
    assert!(err.contains("no episode 7"), "{err}");
}

#[test]
fn a_non_finite_or_unparsable_number_is_refused_naming_its_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("bad");
    for (bad, column) in [
        ("NaN", "return"),
        ("inf", "return"),
        ("-inf", "min_clearance"),
        ("1.2.3", "min_clearance"),
    ] {
        write_run(&run, 0.0);
        let path = run.join("metrics.csv");
        let text = std::fs::read_to_string(&path).unwrap();
        let mut lines: Vec<String> = text.lines().map(String::from).collect();
        let header: Vec<&str> = lines[0].split(',').collect();
        let i = header.iter().position(|h| *h == column).unwrap();
        let mut f: Vec<String> = lines[5].split(',').map(String::from).collect();
        f[i] = bad.into();
        lines[5] = f.join(",");
        std::fs::write(&path, lines.join("\n") + "\n").unwrap();
        let e = colav_plot::run_plots(&run, &run).unwrap_err().to_string();
        assert!(e.contains("line 6") && e.contains(column) && e.contains(bad), "{bad}: {e}");
    }
    // An absent obstacle's clearance is +inf, and a row of another kind leaves fields empty.
    write_run(&run, 0.0);
    let path = run.join("metrics.csv");
    let text = std::fs::read_to_string(&path).unwrap().replace(",0.02,0,", ",inf,0,");
    std::fs::write(&path, text).unwrap();
    colav_plot::run_plots(&run, &run).expect("+inf clearances and empty fields are data");
}
