//! The top view (the paper's Figs. 4 and 7).

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{agent_color, agent_line, around, by_agent, flight_pieces, linear_chart, split_legend, DrawResult};
use super::{F64Chart, Labels, Legend, Swatch, LIMIT};
use crate::scenario::{Obstacle, Scenario};
use crate::sink::{EventKind, EventRecord, SampleRow, SimEvent};

/// A region snapshot among the events.
pub(super) struct Snap<'a> {
    t0: f64,
    z: f64,
    fov: f64,
    positions: &'a [[f64; 3]],
    polygon: &'a [[f64; 2]],
    obstacles: &'a [Vec<[f64; 2]>],
}

pub(super) fn snapshots(events: &[EventRecord]) -> Vec<Snap<'_>> {
    events
        .iter()
        .filter_map(|e| match &e.event {
            EventKind::Sim(SimEvent::RegionSnapshot { t0, z, fov, positions, polygon, obstacles, .. }) => {
                Some(Snap { t0: *t0, z: *z, fov: *fov, positions, polygon, obstacles })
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

fn closed(pts: &[(f64, f64)]) -> Vec<(f64, f64)> {
    pts.iter().chain(pts.first()).copied().collect()
}

/// Reserves everything outside the plotting area, so that no label is placed there.
fn fence<DB: DrawingBackend>(labels: &mut Labels, chart: &F64Chart<'_, DB>) {
    let (xr, yr) = chart.plotting_area().get_pixel_range();
    let big = 100_000;
    labels.taken.push((-big, -big, xr.start, big));
    labels.taken.push((xr.end, -big, big, big));
    labels.taken.push((-big, -big, big, yr.start));
    labels.taken.push((-big, yr.end, big, big));
}

/// Draws `text` near data point `at` where it overlaps no other label, on a white box; false if
/// there was no room.
#[allow(clippy::too_many_arguments)]
fn label<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    chart: &F64Chart<'_, DB>,
    labels: &mut Labels,
    at: (f64, f64),
    text: &str,
    size: u32,
    color: RGBColor,
    gap: i32,
) -> Result<bool, DrawingAreaErrorKind<DB::ErrorType>> {
    let font: TextStyle = ("sans-serif", size).into_font().color(&color);
    let dim = root.estimate_text_size(text, &font)?;
    let anchor = chart.backend_coord(&at);
    let Some((x, y)) = labels.place(anchor, dim, &around(dim, gap)) else { return Ok(false) };
    root.draw(&Rectangle::new(
        [(x - 2, y - 1), (x + dim.0 as i32 + 2, y + dim.1 as i32 + 1)],
        WHITE.mix(0.8).filled(),
    ))?;
    root.draw(&Text::new(text.to_string(), (x, y), font))?;
    Ok(true)
}

pub(super) fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    sc: &Scenario,
    samples: &[SampleRow],
    snaps: &[Snap<'_>],
    bounds: (f64, f64, f64, f64),
) -> DrawResult<DB> {
    let (x0, x1, y0, y1) = bounds;
    let n = sc.n();
    root.fill(&WHITE)?;
    let (plot, panel) = split_legend(root);
    let mut chart =
        linear_chart(&plot, Some(format!("{}: top view", sc.name)), 56, x0..x1, y0..y1, ("x [m]", "y [m]"))?;
    let mut legend = Legend::new();
    let mut labels = Labels::new();
    fence(&mut labels, &chart);

    if let Some(w) = &sc.world {
        let r = vec![(w.min.x, w.min.y), (w.max.x, w.min.y), (w.max.x, w.max.y), (w.min.x, w.max.y)];
        chart.draw_series(std::iter::once(PathElement::new(closed(&r), RGBColor(60, 60, 60).stroke_width(2))))?;
        legend.add(Swatch::Outline(RGBColor(60, 60, 60)), "world bounds");
    }
    // Obstacles at t = 0 (xy outlines), point clouds as dots.
    let grey = RGBColor(120, 120, 120);
    let (mut solid, mut cloud) = (false, false);
    for o in &sc.obstacles {
        match o {
            Obstacle::Box { min, max, .. } => {
                let r = vec![(min.x, min.y), (max.x, min.y), (max.x, max.y), (min.x, max.y)];
                chart.draw_series(std::iter::once(Polygon::new(r, grey.mix(0.55))))?;
                solid = true;
            }
            Obstacle::Polytope { vertices, .. } => {
                let h = hull_xy(&vertices.iter().map(|v| (v.x, v.y)).collect::<Vec<_>>());
                chart.draw_series(std::iter::once(Polygon::new(h, grey.mix(0.55))))?;
                solid = true;
            }
            Obstacle::Points { points } => {
                chart.draw_series(points.iter().map(|p| Circle::new((p.x, p.y), 2, BLACK.filled())))?;
                cloud = true;
            }
        }
    }
    if solid {
        legend.add(Swatch::Fill(grey, 0.55), "obstacle (at t = 0)");
    }
    if cloud {
        legend.add(Swatch::Disc(BLACK), "point-cloud obstacle");
    }
    // Common regions at the snapshot instants; fields of view at the first only (all of them
    // would cover the picture).
    let green = RGBColor(30, 110, 60);
    let moving = sc.obstacles.iter().any(|o| o.velocity() != skein_core::Vec3::zeros());
    let mut moved = false;
    for (k, sn) in snaps.iter().enumerate() {
        for o in sn.obstacles.iter().filter(|_| moving) {
            let pts: Vec<(f64, f64)> = o.iter().map(|v| (v[0], v[1])).collect();
            chart.draw_series(std::iter::once(PathElement::new(closed(&pts), grey.stroke_width(1))))?;
            moved = true;
        }
        if sn.polygon.len() >= 3 {
            let pts: Vec<(f64, f64)> = sn.polygon.iter().map(|v| (v[0], v[1])).collect();
            chart.draw_series(std::iter::once(Polygon::new(pts.clone(), green.mix(0.12))))?;
            chart.draw_series(std::iter::once(PathElement::new(closed(&pts), green.stroke_width(2))))?;
        }
        if k == 0 {
            if sn.polygon.len() >= 3 {
                legend.add(Swatch::Fill(green, 0.3), format!("common region C(t), z = {:.2} m", sn.z));
            }
            for (i, p) in sn.positions.iter().enumerate() {
                let c = agent_color(i as u32 + 1, n);
                let ring = circle((p[0], p[1]), sn.fov, 96);
                chart.draw_series(DashedLineSeries::new(ring, 4, 6, c.mix(0.5).stroke_width(1)))?;
            }
            if !sn.positions.is_empty() {
                legend.add(Swatch::Line(RGBColor(90, 90, 90), 1, true), format!("field of view at {:.1} s", sn.t0));
            }
        }
    }
    if moved {
        legend.add(Swatch::Outline(grey), "moving obstacle at C(t)'s t");
    }
    // Targets with their reaching radius.
    for t in &sc.targets {
        chart.draw_series(std::iter::once(Cross::new((t.x, t.y), 7, LIMIT.stroke_width(2))))?;
        chart
            .draw_series(std::iter::once(PathElement::new(circle((t.x, t.y), sc.reach_radius, 48), LIMIT.mix(0.6))))?;
        labels.reserve(chart.backend_coord(&(t.x, t.y)), 8, 8);
    }
    if !sc.targets.is_empty() {
        legend.add(Swatch::Cross(LIMIT), format!("target, reach radius {} m", sc.reach_radius));
    }

    let groups = by_agent(samples);
    // Formation snapshots evenly spaced over the part of the run in which the team moves
    // (until one second after the leader last moved), so they do not pile up at the end.
    let times: Vec<f64> = groups.get(&1).map(|v| v.iter().map(|s| s.t).collect()).unwrap_or_default();
    let moving_until = groups
        .get(&0)
        .and_then(|rows| rows.iter().rev().find(|r| r.state.v.norm() > 1e-6).map(|r| r.t + 1.0))
        .unwrap_or(f64::INFINITY);
    let last = times.iter().rposition(|&t| t <= moving_until).unwrap_or(times.len().saturating_sub(1));
    let marks = 7usize;
    let mut leader_marks = Vec::new();
    if last > 0 {
        for s in 0..marks {
            let idx = (s * last) / (marks - 1);
            let mut poly: Vec<(f64, f64)> = Vec::new();
            for id in 1..=n as u32 {
                if let Some(r) = groups.get(&id).and_then(|v| v.get(idx)) {
                    poly.push((r.state.p.x, r.state.p.y));
                }
            }
            if poly.len() >= 3 && n <= 8 {
                chart.draw_series(std::iter::once(PathElement::new(closed(&poly), BLACK.mix(0.45).stroke_width(1))))?;
            }
            for (k, &(px, py)) in poly.iter().enumerate() {
                let disc = circle((px, py), sc.vehicle_radius, 24);
                chart.draw_series(std::iter::once(Polygon::new(disc, agent_color(k as u32 + 1, n).mix(0.35))))?;
                let r_px =
                    (chart.backend_coord(&(px + sc.vehicle_radius, py)).0 - chart.backend_coord(&(px, py)).0).max(3);
                labels.reserve(chart.backend_coord(&(px, py)), r_px, r_px);
            }
            if let Some(r) = groups.get(&0).and_then(|v| v.get(idx)) {
                chart.draw_series(std::iter::once(TriangleMarker::new(
                    (r.state.p.x, r.state.p.y),
                    5,
                    BLACK.filled(),
                )))?;
                labels.reserve(chart.backend_coord(&(r.state.p.x, r.state.p.y)), 5, 5);
                leader_marks.push(((r.state.p.x, r.state.p.y), r.t));
            }
        }
    }
    if last > 0 {
        if n <= 8 {
            legend.add(Swatch::Line(RGBColor(115, 115, 115), 1, false), "formation at the time marks");
        }
        legend.add(Swatch::Disc(agent_color(1, n)), format!("vehicle (radius {} m)", sc.vehicle_radius));
        legend.add(Swatch::Triangle(BLACK), "virtual leader at t [s]");
    }
    // Trajectories.
    for (&id, rows) in &groups {
        agent_line(&mut chart, id, n, flight_pieces(rows, |r| (r.state.p.x, r.state.p.y)))?;
    }
    legend.agents(n, groups.contains_key(&0));
    // Labels last, placed where they overlap nothing else written: targets, time marks, regions.
    for (k, t) in sc.targets.iter().enumerate() {
        label(root, &chart, &mut labels, (t.x, t.y), &format!("T{}", k + 1), 17, LIMIT, 12)?;
    }
    for (at, t) in leader_marks {
        label(root, &chart, &mut labels, at, &format!("{t:.1} s"), 14, BLACK, 9)?;
    }
    for sn in snaps.iter().filter(|s| s.polygon.len() >= 3) {
        let (cx, cy) = sn.polygon.iter().fold((0.0, 0.0), |a, p| (a.0 + p[0], a.1 + p[1]));
        let m = sn.polygon.len() as f64;
        label(root, &chart, &mut labels, (cx / m, cy / m), &format!("C({:.1} s)", sn.t0), 15, green, 6)?;
    }
    legend.draw(&panel, 70)?;
    root.present()
}

/// Bounds of the top view (m) with margins, and an image size with the same aspect ratio (the
/// legend panel beside it).
pub(super) fn frame(sc: &Scenario, samples: &[SampleRow], snaps: &[Snap<'_>]) -> ((f64, f64, f64, f64), (u32, u32)) {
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
    // The world's bounds are drawn whole when they are not much larger than the flight.
    if let Some(w) = &sc.world {
        let wider = (w.max.x - w.min.x) * (w.max.y - w.min.y) <= 4.0 * ((b.1 - b.0) * (b.3 - b.2)).max(1.0);
        if wider {
            b = (b.0.min(w.min.x), b.1.max(w.max.x), b.2.min(w.min.y), b.3.max(w.max.y));
        }
    }
    let pad = 0.06 * (b.1 - b.0).max(b.3 - b.2).max(1.0) + sc.vehicle_radius;
    let (x0, x1, y0, y1) = (b.0 - pad, b.1 + pad, b.2 - pad, b.3 + pad);
    let aspect = (y1 - y0) / (x1 - x0);
    let plot_w = 1000u32;
    let h = ((plot_w as f64 - 80.0) * aspect + 110.0).clamp(420.0, 1400.0) as u32;
    ((x0, x1, y0, y1), (plot_w + super::LEGEND_W, h))
}
