//! The peers chart shows each agent's trainings where they belong (decoded and looked at).

#[path = "../../plot/tests/common/pixels.rs"]
mod pixels;

use pixels::{decode, share};

const BLUE: [u8; 3] = [0, 114, 178];
const ORANGE: [u8; 3] = [213, 94, 0];

#[test]
fn the_peers_chart_puts_each_agent_s_seeds_in_its_setting_s_column() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("peers.csv");
    let mut t =
        String::from("agent,setting,seed,steps,train_seconds,collision_rate,reach_rate,cpu\n");
    for seed in 0..3 {
        let s = seed as f64;
        t += &format!("colav NAF,i,{seed},234000,{},0.0,1.0,\"AMD EPYC, no AVX-512\"\n", 150.0 + s);
        t += &format!("colav NAF,iv,{seed},234000,{},0.0,0.94,\"AMD EPYC, no AVX-512\"\n", 151.0);
        // The second agent has trained on setting iv alone.
        t += &format!("SB3 SAC,iv,{seed},234000,{},0.04,{},\"AMD\"\n", 4000.0 + s, 0.3 * s + 0.3);
    }
    std::fs::write(&csv, t).unwrap();
    let png = dir.path().join("peers.png");
    colav_research::peers::peers(&csv, &png).unwrap();
    let (w, h, px) = decode(&png);
    assert_eq!((w, h), colav_plot::SIZE);
    // Columns: setting i on the left, iv on the right; the second agent's dots (orange) only
    // in the right half, the first agent's (blue) in both.
    let column = |left: bool, rgb| {
        let half: Vec<[u8; 3]> = (0..h as usize)
            .flat_map(|r| {
                let row = &px[r * w as usize..(r + 1) * w as usize];
                let (a, b) = row.split_at(w as usize / 2);
                if left { a.to_vec() } else { b.to_vec() }
            })
            .collect();
        share(&half, (w / 2, h), rgb, 0.0, 1.0)
    };
    assert!(column(true, BLUE) > 0.0002 && column(false, BLUE) > 0.0002, "no NAF dots");
    assert!(column(false, ORANGE) > 0.0002, "no SAC dots on iv");
    assert!(column(true, ORANGE) < 0.0001, "SAC dots on setting i, where it has not trained");

    std::fs::write(&csv, "agent,setting,train_seconds\n").unwrap();
    let err = colav_research::peers::peers(&csv, &png).unwrap_err().to_string();
    assert!(err.contains("peers.csv") && err.contains("no training"), "{err}");
    std::fs::write(&csv, "agent,train_seconds\nNAF,1\n").unwrap();
    let err = colav_research::peers::peers(&csv, &png).unwrap_err().to_string();
    assert!(err.contains("no column `setting`"), "{err}");
}
