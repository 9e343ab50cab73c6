//! The side view (Fig. 10): the vertical plane in which the flight spreads most (x–z or y–z)
//! with the obstacles' projections, or, when the flight is planar (every vehicle within
//! [`PLANAR`] of one altitude), the altitude over time, which then says more than a line.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{agent_line, by_agent, flight_pieces, linear_chart, split_legend, DrawResult, Legend, Swatch};
use crate::scenario::Scenario;
use crate::sink::SampleRow;

/// A flight whose altitudes span less than this is planar, m.
pub const PLANAR: f64 = 0.05;

fn range(v: impl Iterator<Item = f64>) -> (f64, f64) {
    v.filter(|x| x.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)))
}

pub(super) fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    sc: &Scenario,
    samples: &[SampleRow],
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let (plot, panel) = split_legend(root);
    let groups = by_agent(samples);
    let n = sc.n();
    let mut legend = Legend::new();
    let (z0, z1) = range(samples.iter().map(|r| r.state.p.z));
    let (z0, z1) = if z0.is_finite() { (z0, z1) } else { (0.0, 1.0) };
    let planar = z1 - z0 < PLANAR;
    if planar {
        let te = samples.iter().map(|s| s.t).filter(|t| t.is_finite()).fold(0.0, f64::max).max(1e-3);
        let mid = (z0 + z1) / 2.0;
        let (lo, hi) = match &sc.world {
            Some(w) => (w.min.z.max(mid - 1.5), w.max.z.min(mid + 1.5)),
            None => (mid - 1.0, mid + 1.0),
        };
        let (lo, hi) = (lo.min(z0) - 0.1, hi.max(z1) + 0.1);
        let caption = format!("{}: altitude over time (planar flight, z within {:.0} mm)", sc.name, (z1 - z0) * 1e3);
        let mut chart = linear_chart(&plot, Some(caption), 56, 0.0..te, lo..hi, ("t [s]", "z [m]"))?;
        if let Some(w) = &sc.world {
            for z in [w.min.z, w.max.z] {
                chart.draw_series(std::iter::once(PathElement::new(
                    vec![(0.0, z), (te, z)],
                    RGBColor(60, 60, 60).stroke_width(2),
                )))?;
            }
            legend.add(Swatch::Line(RGBColor(60, 60, 60), 2, false), "world bounds");
        }
        for (&id, rows) in &groups {
            agent_line(&mut chart, id, n, flight_pieces(rows, |r| (r.t, r.state.p.z)))?;
        }
    } else {
        // The plane in which the paths spread most.
        let (x0, x1) = range(samples.iter().map(|r| r.state.p.x));
        let (y0, y1) = range(samples.iter().map(|r| r.state.p.y));
        let use_y = y1 - y0 > x1 - x0;
        let h = |p: &skein_core::Vec3| if use_y { p.y } else { p.x };
        let (mut a0, mut a1) = if use_y { (y0, y1) } else { (x0, x1) };
        let (mut b0, mut b1) = (z0.min(0.0), z1);
        if let Some(w) = &sc.world {
            a0 = a0.min(if use_y { w.min.y } else { w.min.x });
            a1 = a1.max(if use_y { w.max.y } else { w.max.x });
            b0 = b0.min(w.min.z);
            b1 = b1.max(w.max.z);
        }
        let (a0, a1, b0, b1) = (a0 - 0.3, a1 + 0.3, b0 - 0.1, b1.max(b0 + 1.0) + 0.3);
        let axis = if use_y { "y" } else { "x" };
        let caption = format!("{}: side view ({axis}–z)", sc.name);
        let mut chart = linear_chart(&plot, Some(caption), 56, a0..a1, b0..b1, (&format!("{axis} [m]"), "z [m]"))?;
        let (polys, _) = sc.sensing_obstacles();
        let grey = RGBColor(150, 150, 150);
        for o in &polys {
            let v = &o.shape.hull.vertices;
            let (a, b) = range(v.iter().map(&h));
            let (c, d) = range(v.iter().map(|p| p.z));
            chart.draw_series(std::iter::once(Rectangle::new([(a, c), (b, d)], grey.mix(0.18).filled())))?;
            chart.draw_series(std::iter::once(Rectangle::new([(a, c), (b, d)], grey.stroke_width(1))))?;
        }
        if !polys.is_empty() {
            legend.add(Swatch::Fill(grey, 0.35), "obstacle, projected: a path");
            legend.add(Swatch::Fill(WHITE, 0.0), "over it may pass beside it");
        }
        if let Some(w) = &sc.world {
            let (wa, wb) = if use_y { (w.min.y, w.max.y) } else { (w.min.x, w.max.x) };
            let r = vec![(wa, w.min.z), (wb, w.min.z), (wb, w.max.z), (wa, w.max.z), (wa, w.min.z)];
            chart.draw_series(std::iter::once(PathElement::new(r, RGBColor(60, 60, 60).stroke_width(2))))?;
            legend.add(Swatch::Outline(RGBColor(60, 60, 60)), "world bounds");
        }
        for (&id, rows) in &groups {
            agent_line(&mut chart, id, n, flight_pieces(rows, |r| (h(&r.state.p), r.state.p.z)))?;
        }
    }
    legend.agents(n, groups.contains_key(&0));
    legend.draw(&panel, 70)?;
    root.present()
}
