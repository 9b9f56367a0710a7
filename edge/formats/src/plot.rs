//! SVG plots of a scenario run, after the paper's Figs. 7 and 9.
//!
//! The figure has two panels. The main panel shows the world x–y plane at an
//! equal aspect ratio: the ground-truth path (one colour per phase), the
//! odometry estimate (dashed, grey), the body's heading as arrows every
//! ~0.5 m of travel and at the start and end, the robot's footprint (the
//! polygon through its wheel mounts) at the start and end, and each phase's
//! goal with its heading. The insert below it shows one wheel's heading
//! relative to the body over time (wheel index 1, the paper's "wheel 2"),
//! on a background coloured by the motion mode in effect, each span named.
//!
//! plotters is built without its `ttf` feature; its SVG backend writes text
//! as native `<text>` elements and only estimates text extents, so no font
//! files are needed.

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use newheel_schemas::{MotionMode, Pose2};
use plotters::coord::types::RangedCoordf64;
use plotters::drawing::DrawingAreaErrorKind;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::trace::Trace;

/// Figure size, px.
const SIZE: (u32, u32) = (900, 1100);
/// Height of the main panel, px; the insert takes the rest.
const MAIN_HEIGHT: u32 = 790;
/// Smallest side of the main panel's square range, m.
const MIN_SPAN: f64 = 1.0;
/// Nominal path length between heading arrows, m.
const ARROW_STEP: f64 = 0.5;
/// At most this many heading arrows along the path.
const MAX_ARROWS: f64 = 60.0;
/// Smallest vertical span of the insert, rad.
const MIN_HEADING_SPAN: f64 = 0.5;
/// One colour per phase, cycled.
const PHASE_COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
];
const GOAL_COLOUR: RGBColor = RGBColor(214, 39, 40);
const ODOM_COLOUR: RGBColor = RGBColor(130, 130, 130);
const ARROW_COLOUR: RGBColor = RGBColor(40, 40, 40);

type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;
type Area<'b> = DrawingArea<SVGBackend<'b>, plotters::coord::Shift>;

/// Why a plot could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The trace has no samples.
    #[error("the trace has no samples to plot")]
    Empty,
    /// The SVG file could not be written.
    #[error("cannot write the plot to {}", path.display())]
    Io {
        /// The file that was being written.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// plotters failed while drawing (its error type is generic over the
    /// backend, so it is kept as text).
    #[error("drawing the plot failed: {0}")]
    Draw(String),
}

impl<E: std::error::Error + Send + Sync> From<DrawingAreaErrorKind<E>> for PlotError {
    fn from(e: DrawingAreaErrorKind<E>) -> Self {
        PlotError::Draw(e.to_string())
    }
}

/// Renders the trace as an SVG document (about 900×1100 px) in memory.
///
/// Fails with [`PlotError::Empty`] if the trace has no samples.
pub fn render_svg(trace: &Trace) -> Result<String, PlotError> {
    if trace.samples.is_empty() {
        return Err(PlotError::Empty);
    }
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, SIZE).into_drawing_area();
        root.fill(&WHITE)?;
        let (top, bottom) = root.split_vertically(MAIN_HEIGHT);
        draw_main(trace, &top)?;
        draw_insert(trace, &bottom)?;
        root.present()?;
    }
    Ok(buf)
}

/// Renders the trace (see [`render_svg`]) and writes it to `path`.
pub fn write_svg(trace: &Trace, path: &Path) -> Result<(), PlotError> {
    let svg = render_svg(trace)?;
    std::fs::write(path, svg).map_err(|source| PlotError::Io {
        path: path.to_path_buf(),
        source,
    })
}

fn finite(p: &Pose2) -> bool {
    p.x.is_finite() && p.y.is_finite() && p.theta.is_finite()
}

/// The finite ground-truth poses.
fn ground_truth(trace: &Trace) -> Vec<Pose2> {
    trace
        .samples
        .iter()
        .map(|s| s.pose)
        .filter(finite)
        .collect()
}

/// The smallest and largest finite value, if any.
fn extent(vals: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    vals.into_iter()
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// `(lo, hi)` widened symmetrically to span at least `min`.
fn at_least((lo, hi): (f64, f64), min: f64) -> (f64, f64) {
    let half = (hi - lo).max(min) / 2.0;
    let c = (lo + hi) / 2.0;
    (c - half, c + half)
}

/// Body-frame point `(x, y)` in the world, for the body at `pose`.
fn to_world(pose: &Pose2, (x, y): (f64, f64)) -> (f64, f64) {
    let (s, c) = pose.theta.sin_cos();
    (pose.x + c * x - s * y, pose.y + s * x + c * y)
}

/// The wheel mounts in angular order around their centroid (the footprint
/// polygon, body frame).
fn footprint(mounts: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let n = mounts.len().max(1) as f64;
    let cx = mounts.iter().map(|m| m.0).sum::<f64>() / n;
    let cy = mounts.iter().map(|m| m.1).sum::<f64>() / n;
    let angle = |m: &(f64, f64)| (m.1 - cy).atan2(m.0 - cx);
    let mut pts = mounts.to_vec();
    pts.sort_by(|a, b| angle(a).total_cmp(&angle(b)));
    pts
}

/// An arrow of length `len` from the pose along its heading, as one
/// polyline: base, tip, one barb, tip, the other barb.
fn arrow(p: &Pose2, len: f64, style: ShapeStyle) -> PathElement<(f64, f64)> {
    let tip = (p.x + len * p.theta.cos(), p.y + len * p.theta.sin());
    let barb = |d: f64| {
        let a = p.theta + PI + d;
        (tip.0 + 0.35 * len * a.cos(), tip.1 + 0.35 * len * a.sin())
    };
    PathElement::new(vec![(p.x, p.y), tip, barb(0.5), tip, barb(-0.5)], style)
}

/// A short horizontal line for a legend entry.
fn legend_line(style: ShapeStyle) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style)
}

/// Splits `pts` into runs of at least two points, dropping points that fail
/// `keep` and breaking wherever `jump` says two neighbours must not be joined.
fn runs(
    pts: impl IntoIterator<Item = (f64, f64)>,
    keep: impl Fn((f64, f64)) -> bool,
    jump: impl Fn((f64, f64), (f64, f64)) -> bool,
) -> Vec<Vec<(f64, f64)>> {
    let mut out = vec![Vec::new()];
    for p in pts {
        let cur = out
            .last_mut()
            .filter(|c: &&mut Vec<_>| c.last().is_some_and(|&q| !jump(q, p)));
        match (keep(p), cur) {
            (true, Some(cur)) => cur.push(p),
            (true, None) => out.push(vec![p]),
            (false, _) => out.push(Vec::new()),
        }
    }
    out.retain(|r| r.len() > 1);
    out
}

/// The x and y ranges of the main panel: a square covering the ground-truth
/// poses, the goals and the footprint with a margin, widened to the plotting
/// area's pixel aspect ratio `w_px / h_px` so that a metre along x is as long
/// as a metre along y.
fn main_ranges(trace: &Trace, w_px: u32, h_px: u32) -> ((f64, f64), (f64, f64)) {
    let goals = trace.phases.iter().map(|p| p.goal).filter(finite);
    let poses: Vec<Pose2> = ground_truth(trace).into_iter().chain(goals).collect();
    let (x0, x1) = extent(poses.iter().map(|p| p.x)).unwrap_or((0.0, 0.0));
    let (y0, y1) = extent(poses.iter().map(|p| p.y)).unwrap_or((0.0, 0.0));
    let reach = extent(trace.wheel_mounts.iter().map(|m| m.0.hypot(m.1))).map_or(0.0, |r| r.1);
    let raw = (x1 - x0).max(y1 - y0);
    let side = (1.2 * raw + 2.0 * reach).max(MIN_SPAN);
    let (w, h) = (f64::from(w_px.max(1)), f64::from(h_px.max(1)));
    let (sx, sy) = if w >= h {
        (side * w / h, side)
    } else {
        (side, side * h / w)
    };
    (at_least((x0, x1), sx), at_least((y0, y1), sy))
}

/// Axes, labels and a grid without minor lines.
fn mesh(chart: &mut Chart<'_, '_>, x: &str, y: &str) -> Result<(), PlotError> {
    chart
        .configure_mesh()
        .x_desc(x)
        .y_desc(y)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 18))
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    Ok(())
}

fn main_builder<'a, 'b>(area: &'a Area<'b>) -> ChartBuilder<'a, 'b, SVGBackend<'b>> {
    let mut b = ChartBuilder::on(area);
    b.margin(15).x_label_area_size(50).y_label_area_size(65);
    b
}

fn draw_main(trace: &Trace, area: &Area<'_>) -> Result<(), PlotError> {
    let area = area.titled(&trace.scenario, ("sans-serif", 28))?;
    // A probe chart (it draws nothing) tells the plotting area's pixel size.
    let probe = main_builder(&area).build_cartesian_2d(0.0..1.0, 0.0..1.0)?;
    let (w_px, h_px) = probe.plotting_area().dim_in_pixel();
    let ((x0, x1), (y0, y1)) = main_ranges(trace, w_px, h_px);
    let mut chart = main_builder(&area).build_cartesian_2d(x0..x1, y0..y1)?;
    mesh(&mut chart, "x [m]", "y [m]")?;
    let inside = |(x, y): (f64, f64)| x >= x0 && x <= x1 && y >= y0 && y <= y1;
    let arrow_len = 0.05 * (x1 - x0).min(y1 - y0);

    // Odometry, dashed, broken where it leaves the panel.
    let odom = trace.samples.iter().map(|s| s.odom).filter(finite);
    let odom = odom.map(|p| (p.x, p.y));
    let odom_style = ODOM_COLOUR.stroke_width(1);
    for (i, run) in runs(odom, inside, |_, _| false).into_iter().enumerate() {
        let anno = chart.draw_series(DashedLineSeries::new(run, 6, 4, odom_style))?;
        if i == 0 {
            anno.label("odometry").legend(legend_line(odom_style));
        }
    }

    draw_phases(&mut chart, trace)?;

    // Heading arrows every `step` of travel, and bolder ones at both ends.
    let poses = ground_truth(trace);
    let dist = |w: &[Pose2]| (w[1].x - w[0].x).hypot(w[1].y - w[0].y);
    let step = ARROW_STEP.max(poses.windows(2).map(dist).sum::<f64>() / MAX_ARROWS);
    let mut travelled = 0.0;
    let mut marks = Vec::new();
    for w in poses.windows(2) {
        travelled += dist(w);
        if travelled >= step {
            travelled %= step;
            marks.push(w[1]);
        }
    }
    let thin = ARROW_COLOUR.stroke_width(2);
    chart.draw_series(marks.iter().map(|p| arrow(p, arrow_len, thin)))?;
    let ends: Vec<_> = poses
        .first()
        .into_iter()
        .chain(poses.last())
        .copied()
        .collect();
    let bold = ARROW_COLOUR.stroke_width(3);
    chart.draw_series(ends.iter().map(|p| arrow(p, 1.6 * arrow_len, bold)))?;

    draw_footprints(&mut chart, trace, &ends)?;

    // Goals, with their headings.
    let goals: Vec<Pose2> = trace.phases.iter().map(|p| p.goal).filter(finite).collect();
    let goal_style = GOAL_COLOUR.stroke_width(2);
    if !goals.is_empty() {
        chart
            .draw_series(goals.iter().map(|g| Cross::new((g.x, g.y), 7, goal_style)))?
            .label("goal")
            .legend(move |(x, y)| Cross::new((x + 10, y), 5, goal_style));
        chart.draw_series(goals.iter().map(|g| arrow(g, 1.6 * arrow_len, goal_style)))?;
    }

    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 16))
        .draw()?;
    Ok(())
}

/// Ground truth, one colour per phase, each joined to the next.
fn draw_phases(chart: &mut Chart<'_, '_>, trace: &Trace) -> Result<(), PlotError> {
    let n = trace.samples.len();
    let mut bounds: Vec<(usize, &str)> = trace
        .phases
        .iter()
        .filter(|p| p.start < n)
        .map(|p| (p.start, p.name.as_str()))
        .collect();
    bounds.sort_by_key(|b| b.0);
    if bounds.first().is_none_or(|b| b.0 > 0) {
        let first = if bounds.is_empty() {
            "ground truth"
        } else {
            "start"
        };
        bounds.insert(0, (0, first));
    }
    for (i, &(start, name)) in bounds.iter().enumerate() {
        let end = bounds.get(i + 1).map_or(n, |b| (b.0 + 1).min(n));
        let style = PHASE_COLOURS[i % PHASE_COLOURS.len()].stroke_width(2);
        let pts = trace.samples[start..end]
            .iter()
            .filter(|s| finite(&s.pose))
            .map(|s| (s.pose.x, s.pose.y));
        let line = PathElement::new(pts.collect::<Vec<_>>(), style);
        chart
            .draw_series([line])?
            .label(name)
            .legend(legend_line(style));
    }

    Ok(())
}

/// The footprint at the start and end poses.
fn draw_footprints(
    chart: &mut Chart<'_, '_>,
    trace: &Trace,
    ends: &[Pose2],
) -> Result<(), PlotError> {
    let fp = footprint(&trace.wheel_mounts);
    for (pose, colour) in ends.iter().zip([PHASE_COLOURS[0], ARROW_COLOUR]) {
        let pts: Vec<(f64, f64)> = fp.iter().map(|&m| to_world(pose, m)).collect();
        if pts.len() >= 3 {
            chart.draw_series([Polygon::new(pts.clone(), colour.mix(0.12).filled())])?;
        }
        let outline: Vec<(f64, f64)> = pts.iter().chain(pts.first()).copied().collect();
        chart.draw_series([PathElement::new(outline, colour.stroke_width(1))])?;
        chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, colour.filled())))?;
    }

    Ok(())
}

/// A light background colour per motion mode.
fn mode_colour(mode: MotionMode) -> RGBColor {
    match mode {
        MotionMode::Omni => RGBColor(198, 219, 239),
        MotionMode::Ackermann => RGBColor(253, 208, 162),
        MotionMode::Tricycle => RGBColor(199, 233, 192),
        MotionMode::Diff => RGBColor(218, 218, 235),
        MotionMode::SteeredDrag => RGBColor(252, 187, 161),
        MotionMode::DeadDrag => RGBColor(217, 217, 217),
        MotionMode::TranslateOnly => RGBColor(255, 237, 160),
        MotionMode::RotateOnly => RGBColor(204, 235, 197),
        MotionMode::Immobile => RGBColor(240, 150, 150),
    }
}

/// Runs of equal mode as (start t, end t, mode), each ending where the
/// next begins.
fn mode_spans(trace: &Trace) -> Vec<(f64, f64, MotionMode)> {
    let mut spans: Vec<(f64, f64, MotionMode)> = Vec::new();
    for s in &trace.samples {
        if let Some(last) = spans.last_mut() {
            last.1 = s.t;
            if last.2 == s.mode {
                continue;
            }
        }
        spans.push((s.t, s.t, s.mode));
    }
    spans
}

fn draw_insert(trace: &Trace, area: &Area<'_>) -> Result<(), PlotError> {
    let wheel = usize::from(trace.wheel_ids.len().max(trace.wheel_mounts.len()) > 1);
    let id = trace.wheel_ids.get(wheel).map_or("?", String::as_str);
    let heading =
        |s: &crate::trace::Sample| s.wheel_headings.get(wheel).copied().unwrap_or(f64::NAN);
    let pts: Vec<(f64, f64)> = trace.samples.iter().map(|s| (s.t, heading(s))).collect();
    let (h0, h1) = match extent(pts.iter().filter(|p| p.0.is_finite()).map(|p| p.1)) {
        Some((lo, hi)) => at_least((lo, hi), 1.2 * (hi - lo).max(MIN_HEADING_SPAN)),
        None => (-PI, PI),
    };
    let (t0, t1) = extent(trace.samples.iter().map(|s| s.t)).unwrap_or((0.0, 1.0));
    let t1 = if t1 - t0 < 1e-9 { t0 + 1.0 } else { t1 };

    let caption = format!("wheel {id} (index {wheel}) heading relative to the body");
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(65)
        .build_cartesian_2d(t0..t1, h0..h1)?;
    let spans = mode_spans(trace);
    let span = |&(a, b, m): &(f64, f64, MotionMode)| {
        Rectangle::new([(a, h0), (b, h1)], mode_colour(m).filled())
    };
    chart.draw_series(spans.iter().map(span))?;
    mesh(&mut chart, "t [s]", "heading [rad]")?;
    let change = BLACK.mix(0.6).stroke_width(1);
    let vline = |&(a, _, _): &(f64, f64, MotionMode)| PathElement::new([(a, h0), (a, h1)], change);
    chart.draw_series(spans.iter().skip(1).map(vline))?;
    let font = TextStyle::from(("sans-serif", 18)).pos(Pos::new(HPos::Left, VPos::Top));
    chart.draw_series(spans.iter().map(|&(a, _, m)| {
        EmptyElement::at((a, h1)) + Text::new(m.as_str(), (4, 4), font.clone())
    }))?;
    let line = PHASE_COLOURS[0].stroke_width(2);
    let ok = |(t, h): (f64, f64)| t.is_finite() && h.is_finite();
    for run in runs(pts, ok, |p, q| (q.1 - p.1).abs() > PI) {
        chart.draw_series(LineSeries::new(run, line))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trace::{PhaseMark, Sample};

    fn pose(x: f64, y: f64, theta: f64) -> Pose2 {
        Pose2 { x, y, theta }
    }

    /// A quarter circle of radius 2 m over 100 samples, 4 wheels, two
    /// phases (omni, then ackermann); wheel index 1 is ejected near the end.
    fn synthetic() -> Trace {
        let samples = (0..100)
            .map(|i| {
                let a = f64::from(i) / 99.0 * PI / 2.0;
                let p = pose(2.0 * a.sin(), 2.0 * (1.0 - a.cos()), a);
                let mode = if i < 50 {
                    MotionMode::Omni
                } else {
                    MotionMode::Ackermann
                };
                let h = 0.3 * (a * 4.0).sin();
                Sample {
                    t: f64::from(i) * 0.05,
                    pose: p,
                    odom: pose(p.x * 1.03, p.y * 0.98, a),
                    mode,
                    wheel_headings: vec![h, if i > 90 { f64::NAN } else { -h }, h, 0.0],
                    wheel_forces: vec![1.0; 4],
                }
            })
            .collect();
        let phase = |name: &str, start, goal| PhaseMark {
            name: name.into(),
            start,
            goal,
        };
        Trace {
            scenario: "quarter_circle_test".into(),
            wheel_ids: ["w1", "w2", "w3", "w4"].map(String::from).to_vec(),
            wheel_mounts: vec![(0.3, 0.3), (-0.3, -0.3), (0.3, -0.3), (-0.3, 0.3)],
            samples,
            phases: vec![
                phase("approach", 0, pose(1.4, 0.6, 0.8)),
                phase("final", 50, pose(2.0, 2.0, PI / 2.0)),
            ],
        }
    }

    #[test]
    fn renders_the_synthetic_trace() {
        let svg = render_svg(&synthetic()).unwrap();
        assert!(svg.contains("<svg") && !svg.contains("NaN"));
        let paths = svg.matches("<path").count() + svg.matches("<polyline").count();
        assert!(paths >= 5, "only {paths} path/polyline elements");
        let texts: Vec<&str> = svg
            .split("<text")
            .skip(1)
            .filter_map(|t| Some(t.split_once('>')?.1.split_once("</text>")?.0.trim()))
            .collect();
        for name in [
            "quarter_circle_test",
            "omni",
            "ackermann",
            "approach",
            "final",
            "odometry",
            "x [m]",
            "y [m]",
            "t [s]",
        ] {
            assert!(texts.contains(&name), "missing text {name} in {texts:?}");
        }
    }

    #[test]
    fn writes_and_reads_back() {
        let name = format!("newheel_plot_test_{}.svg", std::process::id());
        let path = std::env::temp_dir().join(name);
        write_svg(&synthetic(), &path).unwrap();
        let back = std::fs::read_to_string(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        assert_eq!(back, render_svg(&synthetic()).unwrap());
        eprintln!("rendered synthetic trace: {} bytes", back.len());

        let bad = std::env::temp_dir()
            .join("no_such_dir_newheel")
            .join("x.svg");
        let err = write_svg(&synthetic(), &bad).unwrap_err();
        assert!(matches!(err, PlotError::Io { .. }), "{err:?}");
        assert!(err.to_string().contains("no_such_dir_newheel"), "{err}");
    }

    #[test]
    fn one_wheel_no_phases_wrapping_and_drifting_odometry() {
        let mut t = synthetic();
        t.wheel_ids.truncate(1);
        t.wheel_mounts.truncate(1);
        t.phases.clear();
        for (i, s) in t.samples.iter_mut().enumerate() {
            s.wheel_headings = vec![3.0 + 0.01 * i as f64 - if i > 50 { 2.0 * PI } else { 0.0 }];
            s.odom.x += 0.5 * i as f64;
        }
        let svg = render_svg(&t).unwrap();
        assert!(svg.contains("wheel w1 (index 0)") && svg.contains("ground truth"));
        assert!(!svg.contains("NaN"));
    }

    #[test]
    fn empty_trace_is_an_error() {
        let mut t = synthetic();
        t.samples.clear();
        assert!(matches!(render_svg(&t), Err(PlotError::Empty)));
    }

    #[test]
    fn standing_still_uses_the_minimum_span() {
        let mut t = synthetic();
        let first = t.samples[0].clone();
        t.samples = vec![first; 3];
        t.phases.truncate(1);
        t.phases[0].goal = Pose2::default();
        let ((x0, x1), (y0, y1)) = main_ranges(&t, 500, 500);
        assert!(x1 - x0 >= MIN_SPAN && y1 - y0 >= MIN_SPAN);
        assert!(render_svg(&t).unwrap().contains("<svg"));
    }

    #[test]
    fn equal_aspect_and_footprint_order() {
        let ((x0, x1), (y0, y1)) = main_ranges(&synthetic(), 800, 600);
        assert!((((x1 - x0) / (y1 - y0)) - 800.0 / 600.0).abs() < 1e-9);
        let fp = footprint(&synthetic().wheel_mounts);
        assert_eq!(fp, vec![(-0.3, -0.3), (0.3, -0.3), (0.3, 0.3), (-0.3, 0.3)]);
    }
}
