//! Animated GIFs of one episode of a trace: the arm's capsules, the target, the obstacle with
//! its radius and the shortest line between them, from the side (x-z) and from above (x-y),
//! with the step's tip-target distance and clearance written on each frame.

use std::path::{Path, PathBuf};

use colav_env::robot::{self, CAPSULES, Capsule, Frames};
use nalgebra::Vector3;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::{FONT, PALETTE, PlotError, Table, draw_err, register_font};

/// One traced step: what a frame shows.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Step within the episode (1 is the state after the first action).
    pub step: u32,
    /// Joint angles, radians.
    pub q: [f64; 6],
    /// The target, metres.
    pub target: Vector3<f64>,
    /// The obstacle's centre, metres.
    pub obstacle: Vector3<f64>,
    /// Tip-target distance, metres.
    pub d_target: f64,
    /// Clearance between the arm and the obstacle's surface, metres (infinite: no obstacle).
    pub clearance: f64,
    /// The arm touched the obstacle or the floor.
    pub collided: bool,
}

/// Episode `episode` of `trace` (the first in the file if `None`), one frame per step, and
/// the episode's number.
pub fn frames(trace: &Path, episode: Option<u64>) -> Result<(u64, Vec<Frame>), PlotError> {
    let t = Table::read_numbers(trace, &[])?;
    let col = |name: &str| t.column(name);
    let (k, rows) = t.episode_rows(episode)?;
    let q: Vec<Vec<f64>> = (1..=6).map(|j| col(&format!("q{j}"))).collect::<Result<_, _>>()?;
    let v3 = |p: &str| -> Result<[Vec<f64>; 3], PlotError> {
        Ok([col(&format!("{p}_x"))?, col(&format!("{p}_y"))?, col(&format!("{p}_z"))?])
    };
    let (target, obstacle) = (v3("target")?, v3("obst")?);
    let (step, d_t, d_o, hit) =
        (col("step")?, col("d_target")?, col("d_obstacle")?, col("collided")?);
    let at = |c: &[Vec<f64>; 3], i: usize| Vector3::new(c[0][i], c[1][i], c[2][i]);
    let frames = rows
        .iter()
        .map(|&i| Frame {
            step: step[i] as u32,
            q: std::array::from_fn(|j| q[j][i]),
            target: at(&target, i),
            obstacle: at(&obstacle, i),
            d_target: d_t[i],
            clearance: d_o[i],
            collided: hit[i] != 0.0,
        })
        .collect();
    Ok((k, frames))
}

/// How an episode is drawn.
#[derive(Debug, Clone)]
pub struct Style {
    /// Title on every frame (who acts, which setting and episode).
    pub title: String,
    /// The obstacle's radius, metres (`obstacle.radius`); 0 draws none.
    pub obstacle_radius: f64,
    /// Seconds per step (`env.dt`).
    pub dt: f64,
    /// Draw every `every`th step (the GIF plays in real time whatever it is).
    pub every: usize,
}

/// Width and height of a GIF, pixels: two square views side by side under two lines of text.
pub const GIF_SIZE: (u32, u32) = (1000, 580);

/// Writes `frames` as an animated GIF to `path` (through a temporary file, so that a failure
/// leaves no half-written GIF).
pub fn gif(frames: &[Frame], style: &Style, path: &Path) -> Result<PathBuf, PlotError> {
    register_font();
    let err = draw_err(path);
    if frames.is_empty() {
        return Err(err("no frames".into()));
    }
    let every = style.every.max(1);
    let delay_ms = (style.dt * every as f64 * 1000.0).round() as u32;
    let tmp = path.with_extension("gif.tmp");
    let view = View::around(frames, style.obstacle_radius);
    let result = (|| {
        let root = BitMapBackend::gif(&tmp, GIF_SIZE, delay_ms)
            .map_err(|e| err(e.to_string()))?
            .into_drawing_area();
        let last = frames.len() - 1;
        for (i, f) in frames.iter().enumerate() {
            if i % every == 0 || i == last {
                draw_frame(&root, f, frames.len(), style, &view).map_err(|e| err(e.to_string()))?;
                root.present().map_err(|e| err(e.to_string()))?;
            }
        }
        Ok(())
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    std::fs::rename(&tmp, path).map_err(|e| err(e.to_string()))?;
    Ok(path.to_path_buf())
}

/// The square region both views show, the same for every frame: everything the episode
/// shows, with a margin.
struct View {
    centre: Vector3<f64>,
    half: f64,
}

impl View {
    fn around(frames: &[Frame], radius: f64) -> Self {
        let mut lo = Vector3::repeat(f64::INFINITY);
        let mut hi = Vector3::repeat(f64::NEG_INFINITY);
        let mut grow = |p: Vector3<f64>, r: f64| {
            lo = lo.inf(&(p - Vector3::repeat(r)));
            hi = hi.sup(&(p + Vector3::repeat(r)));
        };
        for f in frames {
            for c in robot::capsules(&Frames::at(&f.q)) {
                grow(c.a, c.radius);
                grow(c.b, c.radius);
            }
            grow(f.target, 0.02);
            if radius > 0.0 && f.obstacle.z > -0.5 {
                grow(f.obstacle, radius);
            }
        }
        grow(Vector3::new(0.0, 0.0, 0.0), 0.0);
        let half = (hi - lo).max() / 2.0 + 0.08;
        Self { centre: (lo + hi) / 2.0, half }
    }

    fn range(&self, axis: usize) -> std::ops::Range<f64> {
        self.centre[axis] - self.half..self.centre[axis] + self.half
    }
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
type Failure = Box<dyn std::error::Error>;

fn draw_frame(
    root: &Area<'_>,
    f: &Frame,
    steps: usize,
    style: &Style,
    view: &View,
) -> Result<(), Failure> {
    root.fill(&WHITE)?;
    let (head, body) = root.split_vertically(80);
    let text = |size| (FONT, size).into_font().color(&BLACK);
    head.draw_text(&style.title, &text(22), (16, 8))?;
    let clearance = if f.clearance.is_finite() {
        format!("clearance {:.1} cm", f.clearance * 100.0)
    } else {
        "no obstacle".into()
    };
    let status = format!(
        "step {} / {}   t = {:.2} s   tip-target {:.1} cm   {}",
        f.step,
        steps,
        f.step as f64 * style.dt,
        f.d_target * 100.0,
        clearance
    );
    head.draw_text(&status, &text(20), (16, 42))?;
    if f.collided {
        let red = (FONT, 22).into_font().color(&RGBColor(200, 0, 0));
        head.draw_text("COLLISION", &red, (860, 40))?;
    }
    let caps = robot::capsules(&Frames::at(&f.q));
    let (side, top) = body.split_horizontally(GIF_SIZE.0 / 2);
    draw_view(&side, "side view (x-z)", (0, 2), &caps, f, style, view)?;
    draw_view(&top, "top view (x-y)", (0, 1), &caps, f, style, view)?;
    Ok(())
}

/// One projection of the scene onto axes `(h, v)` of the world.
fn draw_view(
    area: &Area<'_>,
    caption: &str,
    (h, v): (usize, usize),
    caps: &[Capsule; CAPSULES],
    f: &Frame,
    style: &Style,
    view: &View,
) -> Result<(), Failure> {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 18))
        .margin(8)
        .x_label_area_size(28)
        .y_label_area_size(40)
        .build_cartesian_2d(view.range(h), view.range(v))?;
    chart
        .configure_mesh()
        // Flat areas keep the GIF small: the major grid only.
        .light_line_style(TRANSPARENT)
        .bold_line_style(RGBColor(225, 225, 225))
        .label_style((FONT, 13))
        .draw()?;
    let px_per_m = chart.plotting_area().get_pixel_range().0.len() as f64 / (2.0 * view.half);
    let p = |x: &Vector3<f64>| (x[h], x[v]);
    if v == 2 {
        let floor = [(view.range(h).start, 0.0), (view.range(h).end, 0.0)];
        chart.draw_series(LineSeries::new(floor, RGBColor(120, 90, 60).stroke_width(2)))?;
    }
    // A capsule's projection is a thick segment with round ends.
    let link = RGBColor(90, 110, 140);
    for c in caps {
        let w = (2.0 * c.radius * px_per_m).round().max(1.0) as u32;
        chart.draw_series(std::iter::once(PathElement::new(
            vec![p(&c.a), p(&c.b)],
            link.stroke_width(w),
        )))?;
        for end in [&c.a, &c.b] {
            chart.draw_series(std::iter::once(Circle::new(p(end), w as i32 / 2, link.filled())))?;
        }
    }
    let target = PALETTE[2];
    chart.draw_series(std::iter::once(Cross::new(p(&f.target), 9, target.stroke_width(3))))?;
    if style.obstacle_radius > 0.0 && f.clearance.is_finite() {
        let r = (style.obstacle_radius * px_per_m).round() as i32;
        let colour = if f.collided { RGBColor(200, 0, 0) } else { PALETTE[1] };
        chart.draw_series(std::iter::once(Circle::new(
            p(&f.obstacle),
            r,
            colour.mix(0.55).filled(),
        )))?;
        chart.draw_series(std::iter::once(Circle::new(
            p(&f.obstacle),
            r,
            colour.stroke_width(2),
        )))?;
        let (a, b) = colav_env::scenario::closest_line(caps, &f.obstacle, style.obstacle_radius);
        chart.draw_series(std::iter::once(PathElement::new(
            vec![p(&a), p(&b)],
            RGBColor(200, 0, 0).stroke_width(2),
        )))?;
    }
    Ok(())
}
