//! An episode's GIF has a frame per drawn step, of the documented size, and shows what the
//! trace holds: the obstacle, and red where the arm collides.

use std::path::Path;

use colav_config::{Config, Setting};
use colav_env::ComauEnv;
use colav_plot::episode::{GIF_SIZE, Style, frames, gif};

/// Frames of a GIF as RGB pixels.
fn decode(path: &Path) -> (u16, u16, Vec<Vec<[u8; 3]>>) {
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let mut d = opts.read_info(std::fs::File::open(path).unwrap()).unwrap();
    let (w, h) = (d.width(), d.height());
    let mut out = Vec::new();
    while let Some(f) = d.read_next_frame().unwrap() {
        assert_eq!((f.width, f.height), (w, h), "whole frames");
        out.push(f.buffer.chunks(4).map(|c| [c[0], c[1], c[2]]).collect());
    }
    (w, h, out)
}

fn count(px: &[[u8; 3]], test: impl Fn(&[u8; 3]) -> bool) -> usize {
    px.iter().filter(|p| test(p)).count()
}

/// A trace of the straight reacher in setting iv: it drives through the obstacle.
fn straight_trace(path: &Path, steps: u32) -> Config {
    let mut cfg = Config::default();
    cfg.env.setting = Setting::IV;
    cfg.env.episode_steps = steps;
    // As published: behind the safety filter it would not collide.
    cfg.safety.enabled = false;
    let mut actor =
        colav_eval::StateFeedback(|e: &ComauEnv| colav_baselines::Controller::Straight.act(e));
    let mut trace = colav_eval::Trace::create(path).unwrap();
    colav_eval::run_episodes(&cfg, 3..4, cfg.run.eval_seed, &mut actor, &mut [&mut trace]).unwrap();
    trace.flush().unwrap();
    cfg
}

#[test]
fn an_episode_becomes_one_frame_per_drawn_step_showing_obstacle_and_collision() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("straight.csv");
    let cfg = straight_trace(&csv, 240);
    let (k, fr) = frames(&csv, None).unwrap();
    assert_eq!((k, fr.len()), (3, 240));
    let first_hit = fr.iter().position(|f| f.collided).expect("the straight reacher collides");
    let style = Style {
        title: "straight".into(),
        obstacle_radius: cfg.obstacle.radius,
        dt: cfg.env.dt,
        every: 8,
    };
    let out = dir.path().join("straight.gif");
    assert_eq!(gif(&fr, &style, &out).unwrap(), out);
    assert!(!dir.path().join("straight.gif.tmp").exists());
    let (w, h, px) = decode(&out);
    assert_eq!((w as u32, h as u32), GIF_SIZE);
    assert_eq!(px.len(), 240 / 8 + 1, "steps 0, 8, ..., 232 and the last");
    assert_ne!(px[0], px[px.len() - 1], "the arm moves");
    let orange = |p: &[u8; 3]| p[0] > 200 && (100..190).contains(&p[1]) && p[2] < 140;
    assert!(count(&px[0], orange) > 500, "the obstacle is drawn");
    let red = |p: &[u8; 3]| p[0] > 170 && p[1] < 60 && p[2] < 60;
    let frame_of = |step: usize| (step / 8).min(px.len() - 1);
    let hit = frames_from(first_hit, &fr).map(frame_of).expect("a drawn colliding step");
    assert!(count(&px[hit], red) > 500, "a collision is red (frame {hit})");
    assert!(count(&px[0], red) < count(&px[hit], red) / 4, "no collision at the start");
}

/// The first step at or after `from` that a GIF drawn every 8th step shows and that collides.
fn frames_from(from: usize, fr: &[colav_plot::episode::Frame]) -> Option<usize> {
    (from..fr.len()).find(|&i| i % 8 == 0 && fr[i].collided)
}

#[test]
fn a_missing_episode_or_column_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("t.csv");
    straight_trace(&csv, 10);
    let e = frames(&csv, Some(7)).unwrap_err().to_string();
    assert!(e.contains("t.csv") && e.contains("no episode 7"), "{e}");
    std::fs::write(&csv, "episode,step\n0,1\n").unwrap();
    let e = frames(&csv, None).unwrap_err().to_string();
    assert!(e.contains("t.csv") && e.contains("no column `q1`"), "{e}");
}
