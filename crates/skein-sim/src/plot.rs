//! Pictures of a run: the top view (the paper's Figs. 4 and 7: obstacles, trajectories,
//! formation snapshots, and at the scenario's `regions.plot_at` instants each follower's field of
//! view and the common obstacle-free region sliced at the formation's altitude), the speed norms
//! over time (Fig. 11), each follower's formation error in consensus flight (log scale), a side
//! view (x–z, with Fig. 10's trajectories), every follower's mode and the team's formation over
//! time, and the separations over time (closest pair against 2r, and the smallest obstacle
//! clearance, a lower bound from the faces). Drawn with
//! plotters; text uses the DejaVu Sans font shipped in `assets/fonts/` (embedded in the binary),
//! so no system font is needed.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;
use skein_core::agent::Mode;

use crate::scenario::{Obstacle, Scenario};
use crate::sink::{EventKind, EventRecord, SampleRow, SimEvent};

/// The region snapshots among the events: (t0, z, fov, positions, polygon, obstacle slices).
struct Snap<'a> {
    t0: f64,
    fov: f64,
    positions: &'a [[f64; 3]],
    polygon: &'a [[f64; 2]],
    obstacles: &'a [Vec<[f64; 2]>],
}

fn snapshots(events: &[EventRecord]) -> Vec<Snap<'_>> {
    events
        .iter()
        .filter_map(|e| match &e.event {
            EventKind::Sim(SimEvent::RegionSnapshot { t0, fov, positions, polygon, obstacles, .. }) => {
                Some(Snap { t0: *t0, fov: *fov, positions, polygon, obstacles })
            }
            _ => None,
        })
        .collect()
}

/// A closed circle of radius `r` (m) around `c` as `n` segments.
fn circle(c: (f64, f64), r: f64, n: usize) -> Vec<(f64, f64)> {
    (0..=n)
        .map(|q| {
            let a = q as f64 / n as f64 * std::f64::consts::TAU;
            (c.0 + r * a.cos(), c.1 + r * a.sin())
        })
        .collect()
}

/// The xy outline of a 3-D point set (convex hull by monotone chain).
pub(crate) fn hull_xy(pts: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut p: Vec<(f64, f64)> = pts.to_vec();
    p.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0);
    let mut h: Vec<(f64, f64)> = Vec::new();
    for pass in 0..2 {
        let start = h.len();
        let iter: Box<dyn Iterator<Item = &(f64, f64)>> =
            if pass == 0 { Box::new(p.iter()) } else { Box::new(p.iter().rev()) };
        for &q in iter {
            while h.len() >= start + 2 && cross(h[h.len() - 2], h[h.len() - 1], q) <= 0.0 {
                h.pop();
            }
            h.push(q);
        }
        h.pop();
    }
    h
}

static FONT: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");
static REGISTERED: OnceLock<bool> = OnceLock::new();

/// Registers the embedded font with plotters once per process (plotters keeps fonts in a
/// process-wide table); false if the embedded bytes were not a usable font.
fn register_font() -> bool {
    *REGISTERED.get_or_init(|| plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_ok())
}

/// A plotting failure (file system or drawing backend), as text.
#[derive(Debug, thiserror::Error)]
#[error("plot {file}: {message}")]
pub struct PlotError {
    /// The file being drawn.
    pub file: String,
    /// What went wrong.
    pub message: String,
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

fn agent_color(id: u32) -> RGBColor {
    PALETTE[(id.saturating_sub(1) as usize) % PALETTE.len()]
}

/// Samples grouped by agent id (0 = leader), in time order.
fn by_agent(samples: &[SampleRow]) -> BTreeMap<u32, Vec<&SampleRow>> {
    let mut m: BTreeMap<u32, Vec<&SampleRow>> = BTreeMap::new();
    for s in samples {
        m.entry(s.agent).or_default().push(s);
    }
    m
}

type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

type Chart<'a, DB, X, Y> = ChartContext<'a, DB, Cartesian2d<X, Y>>;

/// The rows of one agent as pieces of flight: a new piece starts at every row the virtual
/// leader reached by a jump (it is parked or placed, not flown), so no line is drawn through
/// walls between where it was and where it was put.
fn flight_pieces<T>(rows: &[&SampleRow], f: impl Fn(&SampleRow) -> T) -> Vec<Vec<T>> {
    let mut pieces: Vec<Vec<T>> = vec![Vec::new()];
    for r in rows {
        if r.jumped && pieces.last().is_some_and(|p| !p.is_empty()) {
            pieces.push(Vec::new());
        }
        if let Some(p) = pieces.last_mut() {
            p.push(f(r));
        }
    }
    pieces
}

/// Draws one run line in pieces (see [`flight_pieces`]): the virtual leader (id 0) dashed
/// black, follower `id` in its colour, with one legend entry.
fn agent_line<'a, DB, X, Y>(
    chart: &mut Chart<'a, DB, X, Y>,
    id: u32,
    pieces: Vec<Vec<(X::ValueType, Y::ValueType)>>,
) -> DrawResult<DB>
where
    DB: DrawingBackend + 'a,
    X: Ranged,
    Y: Ranged,
    X::ValueType: Clone + 'static,
    Y::ValueType: Clone + 'static,
{
    for (k, pts) in pieces.into_iter().enumerate() {
        if id == 0 {
            let drawn = chart.draw_series(DashedLineSeries::new(pts, 6, 4, BLACK.stroke_width(2)))?;
            if k == 0 {
                drawn
                    .label("virtual leader")
                    .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
            }
        } else {
            let c = agent_color(id);
            let drawn = chart.draw_series(LineSeries::new(pts, c.stroke_width(2)))?;
            if k == 0 {
                drawn
                    .label(format!("agent {id}"))
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
            }
        }
    }
    Ok(())
}

/// A titled chart with linear f64 axes, its mesh and axis descriptions drawn, as on every
/// picture with plain axes.
fn linear_chart<'a, DB: DrawingBackend + 'a>(
    root: &'a DrawingArea<DB, Shift>,
    caption: String,
    y_label_area: u32,
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
    (x_desc, y_desc): (&str, &str),
) -> Result<
    Chart<'a, DB, plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    DrawingAreaErrorKind<DB::ErrorType>,
> {
    let mut chart = ChartBuilder::on(root)
        .caption(caption, ("sans-serif", 26))
        .margin(16)
        .x_label_area_size(44)
        .y_label_area_size(y_label_area)
        .build_cartesian_2d(x, y)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(("sans-serif", 16))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    Ok(chart)
}

/// The legend box, upper right, as on every picture.
fn legend<'a, DB, X, Y>(chart: &mut Chart<'a, DB, X, Y>) -> DrawResult<DB>
where
    DB: DrawingBackend + 'a,
    X: Ranged,
    Y: Ranged,
{
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font(("sans-serif", 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.5))
        .draw()
}

fn draw_topview<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    sc: &Scenario,
    samples: &[SampleRow],
    snaps: &[Snap<'_>],
    bounds: (f64, f64, f64, f64),
) -> DrawResult<DB> {
    let (x0, x1, y0, y1) = bounds;
    root.fill(&WHITE)?;
    let mut chart = linear_chart(root, format!("{}: top view", sc.name), 56, x0..x1, y0..y1, ("x [m]", "y [m]"))?;

    // Obstacles at t = 0 (xy outlines), point clouds as dots.
    let grey = RGBColor(120, 120, 120);
    for o in &sc.obstacles {
        match o {
            Obstacle::Box { min, max, .. } => {
                let r = vec![(min.x, min.y), (max.x, min.y), (max.x, max.y), (min.x, max.y)];
                chart.draw_series(std::iter::once(Polygon::new(r, grey.mix(0.55))))?;
            }
            Obstacle::Polytope { vertices, .. } => {
                let h = hull_xy(&vertices.iter().map(|v| (v.x, v.y)).collect::<Vec<_>>());
                chart.draw_series(std::iter::once(Polygon::new(h, grey.mix(0.55))))?;
            }
            Obstacle::Points { points } => {
                chart.draw_series(points.iter().map(|p| Circle::new((p.x, p.y), 2, BLACK.filled())))?;
            }
        }
    }
    // Common regions and fields of view at the snapshot instants.
    let green = RGBColor(46, 139, 87);
    for (k, sn) in snaps.iter().enumerate() {
        // Moving obstacles where they were at t0.
        for o in sn.obstacles {
            let pts: Vec<(f64, f64)> = o.iter().map(|v| (v[0], v[1])).collect();
            chart.draw_series(std::iter::once(PathElement::new(
                pts.iter().chain(pts.first()).copied().collect::<Vec<_>>(),
                grey.stroke_width(1),
            )))?;
        }
        if sn.polygon.len() >= 3 {
            let pts: Vec<(f64, f64)> = sn.polygon.iter().map(|v| (v[0], v[1])).collect();
            chart.draw_series(std::iter::once(Polygon::new(pts.clone(), green.mix(0.18))))?;
            let s = chart.draw_series(std::iter::once(PathElement::new(
                pts.iter().chain(pts.first()).copied().collect::<Vec<_>>(),
                green.stroke_width(2),
            )))?;
            if k == 0 {
                s.label("common region (slice at formation altitude)")
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], green.stroke_width(2)));
            }
            let (cx, cy) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
            chart.draw_series(std::iter::once(Text::new(
                format!("C({:.1} s)", sn.t0),
                (cx / pts.len() as f64, cy / pts.len() as f64),
                ("sans-serif", 14).into_font().color(&green),
            )))?;
        }
        for (i, p) in sn.positions.iter().enumerate() {
            let c = agent_color(i as u32 + 1);
            let ring = circle((p[0], p[1]), sn.fov, 72);
            chart.draw_series(DashedLineSeries::new(ring, 3, 5, c.mix(0.35).stroke_width(1)))?;
        }
    }
    // Targets with their reaching radius.
    for (k, t) in sc.targets.iter().enumerate() {
        chart.draw_series(std::iter::once(Cross::new((t.x, t.y), 7, RED.stroke_width(2))))?;
        chart.draw_series(std::iter::once(PathElement::new(circle((t.x, t.y), sc.reach_radius, 48), RED.mix(0.5))))?;
        chart.draw_series(std::iter::once(Text::new(
            format!("T{}", k + 1),
            (t.x + sc.reach_radius, t.y + sc.reach_radius),
            ("sans-serif", 16).into_font().color(&RED),
        )))?;
    }

    let groups = by_agent(samples);
    // Formation snapshots at several instants: slots joined in order, vehicles as discs.
    // Snapshots evenly spaced over the part of the run in which the team moves (until one
    // second after the leader last moved), so they do not pile up at the final target.
    let times: Vec<f64> = groups.get(&1).map(|v| v.iter().map(|s| s.t).collect()).unwrap_or_default();
    let moving_until = groups
        .get(&0)
        .and_then(|rows| rows.iter().rev().find(|r| r.state.v.norm() > 1e-6).map(|r| r.t + 1.0))
        .unwrap_or(f64::INFINITY);
    let last = times.iter().rposition(|&t| t <= moving_until).unwrap_or(times.len().saturating_sub(1));
    let snapshots = 7usize;
    if last > 0 {
        for s in 0..snapshots {
            let idx = (s * last) / (snapshots - 1);
            let mut poly: Vec<(f64, f64)> = Vec::new();
            for id in 1..=sc.n() as u32 {
                if let Some(r) = groups.get(&id).and_then(|v| v.get(idx)) {
                    poly.push((r.state.p.x, r.state.p.y));
                }
            }
            if poly.len() >= 3 {
                poly.push(poly[0]);
            }
            chart.draw_series(std::iter::once(PathElement::new(poly.clone(), BLACK.mix(0.45).stroke_width(1))))?;
            for (k, &(px, py)) in poly.iter().enumerate().take(sc.n()) {
                let c = agent_color(k as u32 + 1);
                let disc = circle((px, py), sc.vehicle_radius, 24);
                chart.draw_series(std::iter::once(Polygon::new(disc, c.mix(0.35))))?;
            }
            if let Some(r) = groups.get(&0).and_then(|v| v.get(idx)) {
                chart.draw_series(std::iter::once(TriangleMarker::new(
                    (r.state.p.x, r.state.p.y),
                    5,
                    BLACK.filled(),
                )))?;
                chart.draw_series(std::iter::once(Text::new(
                    format!("{:.1} s", r.t),
                    (r.state.p.x, r.state.p.y - 0.12),
                    ("sans-serif", 13).into_font(),
                )))?;
            }
        }
    }
    // Trajectories.
    for (&id, rows) in &groups {
        agent_line(&mut chart, id, flight_pieces(rows, |r| (r.state.p.x, r.state.p.y)))?;
    }
    legend(&mut chart)?;
    root.present()
}

fn draw_speeds<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    sc: &Scenario,
    samples: &[SampleRow],
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let groups = by_agent(samples);
    let t_end = samples.iter().map(|s| s.t).fold(0.0, f64::max).max(1e-3);
    let v_top = sc.limits.v_max * 1.15;
    let mut chart =
        linear_chart(root, format!("{}: speed ‖v‖", sc.name), 56, 0.0..t_end, 0.0..v_top, ("t [s]", "‖v‖ [m/s]"))?;
    for (lim, name, color) in [
        (sc.limits.v_max, "v_max (followers)", RED),
        (sc.leader_limits.v_max, "v0_max (leader)", RGBColor(230, 140, 0)),
    ] {
        chart
            .draw_series(DashedLineSeries::new(vec![(0.0, lim), (t_end, lim)], 8, 5, color.stroke_width(2)))?
            .label(name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
    }
    for (&id, rows) in &groups {
        agent_line(&mut chart, id, flight_pieces(rows, |r| (r.t, r.state.v.norm())))?;
    }
    legend(&mut chart)?;
    root.present()
}

fn draw_formation_error<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    sc: &Scenario,
    samples: &[SampleRow],
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let groups = by_agent(samples);
    let t_end = samples.iter().map(|s| s.t).fold(0.0, f64::max).max(1e-3);
    let leader = groups.get(&0).cloned().unwrap_or_default();
    // Floor for the log axis: errors below it are drawn on it.
    const FLOOR: f64 = 1e-7;
    // Per follower: its stretches of consensus flight as (t, error) lines.
    type Stretches = Vec<Vec<(f64, f64)>>;
    let mut series: Vec<(u32, Stretches)> = Vec::new();
    let mut top = 1e-3f64;
    for (&id, rows) in &groups {
        if id == 0 {
            continue;
        }
        // Only consensus flight has a formation error; breaks in the line mark the switches.
        let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
        for (r, l) in rows.iter().zip(&leader) {
            if r.mode == Some(Mode::Consensus) {
                // The offset the agent recorded flying: after a switch with re-assigned slots
                // (or goal seeking) it is not the template's index-th slot.
                let e = (r.state.p - l.state.p - r.offset).norm().max(FLOOR);
                top = top.max(e);
                runs.last_mut().expect("one run").push((r.t, e));
            } else if !runs.last().expect("one run").is_empty() {
                runs.push(Vec::new());
            }
        }
        series.push((id, runs));
    }
    let mut chart = ChartBuilder::on(root)
        .caption(format!("{}: formation error ‖p_i − p₀ − Δp_i‖ in consensus flight", sc.name), ("sans-serif", 26))
        .margin(16)
        .x_label_area_size(44)
        .y_label_area_size(72)
        .build_cartesian_2d(0.0..t_end, (FLOOR..top * 2.0).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc("error [m]")
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .label_style(("sans-serif", 16))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    for (id, runs) in series {
        agent_line(&mut chart, id, runs.into_iter().filter(|r| !r.is_empty()).collect())?;
    }
    legend(&mut chart)?;
    root.present()
}

/// Side view (x–z): trajectories and the obstacles' x–z extents (Fig. 10 seen from the side).
fn draw_side<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    sc: &Scenario,
    samples: &[SampleRow],
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let groups = by_agent(samples);
    let (mut x0, mut x1, mut z0, mut z1) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64, f64::NEG_INFINITY);
    for r in samples {
        x0 = x0.min(r.state.p.x);
        x1 = x1.max(r.state.p.x);
        z0 = z0.min(r.state.p.z);
        z1 = z1.max(r.state.p.z);
    }
    if let Some(w) = &sc.world {
        x0 = x0.min(w.min.x);
        x1 = x1.max(w.max.x);
        z0 = z0.min(w.min.z);
        z1 = z1.max(w.max.z);
    }
    let (x0, x1, z0, z1) = (x0 - 0.3, x1 + 0.3, z0 - 0.1, z1.max(z0 + 1.0) + 0.3);
    let mut chart =
        linear_chart(root, format!("{}: side view (x–z)", sc.name), 56, x0..x1, z0..z1, ("x [m]", "z [m]"))?;
    let (polys, _) = sc.sensing_obstacles();
    for o in &polys {
        let v = &o.shape.hull.vertices;
        let (a, b) = (
            v.iter().map(|p| p.x).fold(f64::INFINITY, f64::min),
            v.iter().map(|p| p.x).fold(f64::NEG_INFINITY, f64::max),
        );
        let (c, d) = (
            v.iter().map(|p| p.z).fold(f64::INFINITY, f64::min),
            v.iter().map(|p| p.z).fold(f64::NEG_INFINITY, f64::max),
        );
        chart.draw_series(std::iter::once(Rectangle::new(
            [(a, c), (b, d)],
            RGBColor(150, 150, 150).mix(0.35).filled(),
        )))?;
    }
    for (&id, rows) in &groups {
        agent_line(&mut chart, id, flight_pieces(rows, |r| (r.state.p.x, r.state.p.z)))?;
    }
    legend(&mut chart)?;
    root.present()
}

fn mode_color(mode: Option<Mode>) -> RGBColor {
    match mode {
        Some(Mode::Consensus) => RGBColor(44, 160, 44),
        Some(Mode::Switching) => RGBColor(255, 127, 14),
        _ => RGBColor(214, 39, 40),
    }
}

/// Every follower's mode over time as a band, and the team's formations (from the timeline).
fn draw_modes<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    sc: &Scenario,
    samples: &[SampleRow],
    events: &[EventRecord],
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let groups = by_agent(samples);
    let n = sc.n() as f64;
    let t_end = samples.iter().map(|s| s.t).fold(0.0, f64::max).max(1e-3);
    let mut chart = ChartBuilder::on(root)
        .caption(format!("{}: mode of each follower and the team's formation", sc.name), ("sans-serif", 26))
        .margin(16)
        .x_label_area_size(44)
        .y_label_area_size(72)
        .build_cartesian_2d(0.0..t_end, 0.4..n + 1.6)?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc("agent")
        .y_labels(sc.n() + 2)
        .y_label_formatter(&|v| {
            let k = v.round();
            if (v - k).abs() < 1e-6 && k >= 1.0 && k <= n {
                format!("{k:.0}")
            } else {
                String::new()
            }
        })
        .label_style(("sans-serif", 16))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    for (&id, rows) in &groups {
        if id == 0 {
            continue;
        }
        let y = id as f64;
        for w in rows.windows(2) {
            chart.draw_series(std::iter::once(Rectangle::new(
                [(w[0].t, y - 0.35), (w[1].t, y + 0.35)],
                mode_color(w[0].mode).filled(),
            )))?;
        }
    }
    for (mode, label) in [
        (Mode::Consensus, "consensus (eq. 12)"),
        (Mode::Switching, "switching (planner to T_i)"),
        (Mode::GoalSeeking, "goal seeking"),
    ] {
        let c = mode_color(Some(mode));
        chart
            .draw_series(std::iter::once(Rectangle::new([(0.0, -1.0), (0.0, -1.0)], c.filled())))?
            .label(label)
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 20, y + 5)], c.filled()));
    }
    // Formations the team committed to, written above the bands.
    let mut marks: Vec<(f64, String)> = vec![(0.0, sc.formations[sc.formation.0 as usize].name.clone())];
    for e in events {
        if e.agent != 1 {
            continue;
        }
        match &e.event {
            EventKind::Agent(skein_core::AgentEvent::SwitchStarted { to, .. }) => marks.push((e.t, format!("→ {to}"))),
            EventKind::Agent(skein_core::AgentEvent::GoalSeekingStarted { .. }) => marks.push((e.t, "→ goals".into())),
            _ => {}
        }
    }
    for (t, name) in marks {
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(t, 0.5), (t, n + 0.5)],
            BLACK.mix(0.6).stroke_width(1),
        )))?;
        chart.draw_series(std::iter::once(Text::new(name, (t, n + 1.3), ("sans-serif", 16).into_font())))?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .label_font(("sans-serif", 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.5))
        .draw()?;
    root.present()
}

/// Closest pair of followers and smallest obstacle clearance over time (recorded samples; the
/// run's summary has the exact continuous-time minima).
fn draw_separation<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    sc: &Scenario,
    samples: &[SampleRow],
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let mut by_t: BTreeMap<u64, Vec<&SampleRow>> = BTreeMap::new();
    for r in samples.iter().filter(|r| r.agent > 0) {
        by_t.entry(r.t.to_bits()).or_default().push(r);
    }
    let (polys, points) = sc.sensing_obstacles();
    let mut pair = Vec::new();
    let mut clear = Vec::new();
    for rows in by_t.values() {
        let t = rows[0].t;
        let mut d = f64::INFINITY;
        for (i, a) in rows.iter().enumerate() {
            for b in &rows[i + 1..] {
                d = d.min((a.state.p - b.state.p).norm());
            }
        }
        if d.is_finite() {
            pair.push((t, d));
        }
        let mut c = f64::INFINITY;
        for r in rows {
            for o in &polys {
                if let Some(f) = &o.shape.faces {
                    let p = r.state.p - o.velocity * t;
                    let sd =
                        f.a.iter().zip(&f.b).map(|(a, b)| (a.dot(&p) - b) / a.norm()).fold(f64::NEG_INFINITY, f64::max);
                    c = c.min(sd - sc.vehicle_radius);
                }
            }
            for q in &points {
                c = c.min((r.state.p - q).norm() - sc.vehicle_radius);
            }
        }
        if c.is_finite() {
            clear.push((t, c));
        }
    }
    let t_end = samples.iter().map(|s| s.t).fold(0.0, f64::max).max(1e-3);
    let top = pair.iter().chain(&clear).map(|p| p.1).fold(2.0 * sc.vehicle_radius, f64::max).min(4.0) * 1.1;
    let bottom = clear.iter().map(|p| p.1).fold(0.0f64, f64::min).min(0.0);
    let mut chart = linear_chart(
        root,
        format!("{}: closest pair and obstacle clearance", sc.name),
        56,
        0.0..t_end,
        bottom..top,
        ("t [s]", "distance [m]"),
    )?;
    let two_r = 2.0 * sc.vehicle_radius;
    chart
        .draw_series(DashedLineSeries::new(vec![(0.0, two_r), (t_end, two_r)], 8, 5, RED.stroke_width(2)))?
        .label("2r (vehicles touch)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2)));
    chart.draw_series(DashedLineSeries::new(vec![(0.0, 0.0), (t_end, 0.0)], 8, 5, BLACK.stroke_width(1)))?;
    let blue = RGBColor(31, 119, 180);
    chart
        .draw_series(LineSeries::new(pair, blue.stroke_width(2)))?
        .label("closest pair of followers")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], blue.stroke_width(2)));
    if !clear.is_empty() {
        let g = RGBColor(100, 100, 100);
        chart
            .draw_series(LineSeries::new(clear, g.stroke_width(2)))?
            .label("obstacle clearance (lower bound)")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], g.stroke_width(2)));
    }
    legend(&mut chart)?;
    root.present()
}

/// Bounds of the top view (m) with margins, and an image size with the same aspect ratio.
fn topview_frame(sc: &Scenario, samples: &[SampleRow], snaps: &[Snap<'_>]) -> ((f64, f64, f64, f64), (u32, u32)) {
    let mut b = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    let mut obstacle_pts: Vec<(f64, f64)> = Vec::new();
    for o in &sc.obstacles {
        match o {
            Obstacle::Box { min, max, .. } => obstacle_pts.extend([(min.x, min.y), (max.x, max.y)]),
            Obstacle::Polytope { vertices, .. } => obstacle_pts.extend(vertices.iter().map(|v| (v.x, v.y))),
            Obstacle::Points { points } => obstacle_pts.extend(points.iter().map(|v| (v.x, v.y))),
        }
    }
    // Obstacles count only as far as the world's bounds reach.
    if let Some(w) = &sc.world {
        for p in &mut obstacle_pts {
            *p = (p.0.clamp(w.min.x, w.max.x), p.1.clamp(w.min.y, w.max.y));
        }
    }
    let region_pts = snaps.iter().flat_map(|s| s.polygon.iter().map(|v| (v[0], v[1])));
    let pts = samples
        .iter()
        .map(|s| (s.state.p.x, s.state.p.y))
        .chain(sc.targets.iter().map(|t| (t.x, t.y)))
        .chain(obstacle_pts)
        .chain(region_pts);
    for (x, y) in pts {
        b = (b.0.min(x), b.1.max(x), b.2.min(y), b.3.max(y));
    }
    if !b.0.is_finite() {
        b = (-1.0, 1.0, -1.0, 1.0);
    }
    let pad = 0.08 * (b.1 - b.0).max(b.3 - b.2).max(1.0) + sc.vehicle_radius;
    let (x0, x1, y0, y1) = (b.0 - pad, b.1 + pad, b.2 - pad, b.3 + pad);
    let aspect = (y1 - y0) / (x1 - x0);
    let w = 1100u32;
    let h = ((w as f64 - 72.0) * aspect + 100.0).clamp(400.0, 1400.0) as u32;
    ((x0, x1, y0, y1), (w, h))
}

fn err(file: &Path, e: impl std::fmt::Display) -> PlotError {
    PlotError { file: file.display().to_string(), message: e.to_string() }
}

/// Writes topview, speeds and formation_error pictures, each as PNG and SVG, into `dir`; the
/// region snapshots among `events` go into the top view.
pub fn write_plots(dir: &Path, sc: &Scenario, samples: &[SampleRow], events: &[EventRecord]) -> Result<(), PlotError> {
    if !register_font() {
        return Err(PlotError {
            file: "assets/fonts/DejaVuSans.ttf".into(),
            message: "embedded font could not be loaded".into(),
        });
    }
    let snaps = snapshots(events);
    let (bounds, size) = topview_frame(sc, samples, &snaps);
    let f = dir.join("topview.png");
    draw_topview(&BitMapBackend::new(&f, size).into_drawing_area(), sc, samples, &snaps, bounds)
        .map_err(|e| err(&f, e))?;
    let f = dir.join("topview.svg");
    draw_topview(&SVGBackend::new(&f, size).into_drawing_area(), sc, samples, &snaps, bounds)
        .map_err(|e| err(&f, e))?;
    let f = dir.join("speeds.png");
    draw_speeds(&BitMapBackend::new(&f, (1100, 600)).into_drawing_area(), sc, samples).map_err(|e| err(&f, e))?;
    let f = dir.join("speeds.svg");
    draw_speeds(&SVGBackend::new(&f, (1100, 600)).into_drawing_area(), sc, samples).map_err(|e| err(&f, e))?;
    let f = dir.join("formation_error.png");
    draw_formation_error(&BitMapBackend::new(&f, (1100, 600)).into_drawing_area(), sc, samples)
        .map_err(|e| err(&f, e))?;
    let f = dir.join("formation_error.svg");
    draw_formation_error(&SVGBackend::new(&f, (1100, 600)).into_drawing_area(), sc, samples).map_err(|e| err(&f, e))?;
    let f = dir.join("side.png");
    draw_side(&BitMapBackend::new(&f, (1100, 500)).into_drawing_area(), sc, samples).map_err(|e| err(&f, e))?;
    let f = dir.join("side.svg");
    draw_side(&SVGBackend::new(&f, (1100, 500)).into_drawing_area(), sc, samples).map_err(|e| err(&f, e))?;
    let f = dir.join("modes.png");
    draw_modes(&BitMapBackend::new(&f, (1100, 420)).into_drawing_area(), sc, samples, events)
        .map_err(|e| err(&f, e))?;
    let f = dir.join("modes.svg");
    draw_modes(&SVGBackend::new(&f, (1100, 420)).into_drawing_area(), sc, samples, events).map_err(|e| err(&f, e))?;
    let f = dir.join("separation.png");
    draw_separation(&BitMapBackend::new(&f, (1100, 600)).into_drawing_area(), sc, samples).map_err(|e| err(&f, e))?;
    let f = dir.join("separation.svg");
    draw_separation(&SVGBackend::new(&f, (1100, 600)).into_drawing_area(), sc, samples).map_err(|e| err(&f, e))?;
    Ok(())
}
