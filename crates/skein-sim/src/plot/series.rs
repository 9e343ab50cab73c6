//! Quantities over time: ‖v‖, ‖a‖, ‖j‖ against the limits of eq. (3) (Fig. 11), the formation
//! error in consensus flight, and the separations.

use std::collections::BTreeMap;

use plotters::coord::Shift;
use plotters::prelude::*;
use skein_core::agent::Mode;

use super::{agent_line, by_agent, flight_pieces, linear_chart, split_legend, DrawResult, Legend, Swatch, LIMIT};
use crate::scenario::Scenario;
use crate::sink::SampleRow;

fn t_end(samples: &[SampleRow]) -> f64 {
    samples.iter().map(|s| s.t).filter(|t| t.is_finite()).fold(0.0, f64::max).max(1e-3)
}

/// The intervals (s) in which some follower is switching: the virtual leader is parked at the
/// switch's reference point then (its speed is 0).
fn switching_intervals(samples: &[SampleRow]) -> Vec<(f64, f64)> {
    let mut by_t: BTreeMap<u64, bool> = BTreeMap::new();
    for r in samples.iter().filter(|r| r.agent > 0 && r.t >= 0.0) {
        *by_t.entry(r.t.to_bits()).or_default() |= r.mode == Some(Mode::Switching);
    }
    let mut out: Vec<(f64, f64)> = Vec::new();
    let mut open: Option<f64> = None;
    for (&bits, &sw) in &by_t {
        let t = f64::from_bits(bits);
        match (open, sw) {
            (None, true) => open = Some(t),
            (Some(a), false) => {
                out.push((a, t));
                open = None;
            }
            _ => {}
        }
    }
    if let (Some(a), Some((&bits, _))) = (open, by_t.iter().next_back()) {
        out.push((a, f64::from_bits(bits)));
    }
    out
}

/// Three stacked panels: ‖v‖, ‖a‖ and ‖j‖ of every follower and the virtual leader, with the
/// followers' and the leader's limits.
pub(super) fn speeds<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    sc: &Scenario,
    samples: &[SampleRow],
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let (plot, panel) = split_legend(root);
    let area =
        plot.titled(&format!("{}: speed, acceleration and jerk against the limits", sc.name), ("sans-serif", 24))?;
    let panels = area.split_evenly((3, 1));
    let groups = by_agent(samples);
    let te = t_end(samples);
    let bands = switching_intervals(samples);
    let (l, l0) = (&sc.limits, &sc.leader_limits);
    type Norm = fn(&SampleRow) -> f64;
    let rows: [(&str, Norm, f64, f64); 3] = [
        ("‖v‖ [m/s]", |r| r.state.v.norm(), l.v_max, l0.v_max),
        ("‖a‖ [m/s²]", |r| r.state.a.norm(), l.a_max, l0.a_max),
        ("‖j‖ [m/s³]", |r| r.jerk.norm(), l.j_max, l0.j_max),
    ];
    for (k, (desc, norm, lim, lim0)) in rows.into_iter().enumerate() {
        let peak = samples.iter().map(norm).filter(|v| v.is_finite()).fold(0.0, f64::max);
        let top = lim.max(lim0).max(peak) * 1.12;
        let x_desc = if k == 2 { "t [s]" } else { "" };
        let mut chart = linear_chart(&panels[k], None, 70, 0.0..te, 0.0..top, (x_desc, desc))?;
        for &(a, b) in &bands {
            chart.draw_series(std::iter::once(Rectangle::new(
                [(a, 0.0), (b, top)],
                RGBColor(255, 127, 14).mix(0.1).filled(),
            )))?;
        }
        chart.draw_series(DashedLineSeries::new(vec![(0.0, lim), (te, lim)], 10, 5, LIMIT.stroke_width(2)))?;
        if lim0 != lim {
            chart.draw_series(DashedLineSeries::new(vec![(0.0, lim0), (te, lim0)], 3, 4, LIMIT.stroke_width(2)))?;
        }
        for (&id, rows) in groups.iter().rev() {
            // Followers first in reverse, the leader last: agent 1 and the leader on top.
            if id != 0 {
                agent_line(&mut chart, id, sc.n(), flight_pieces(rows, |r| (r.t, norm(r))))?;
            }
        }
        if let Some(rows) = groups.get(&0) {
            agent_line(&mut chart, 0, sc.n(), flight_pieces(rows, |r| (r.t, norm(r))))?;
        }
    }
    let mut legend = Legend::new();
    legend.add(Swatch::Line(LIMIT, 2, false), format!("followers' limits {}, {}, {}", l.v_max, l.a_max, l.j_max));
    if (l0.v_max, l0.a_max, l0.j_max) != (l.v_max, l.a_max, l.j_max) {
        legend.add(Swatch::Line(LIMIT, 2, true), format!("leader's limits {}, {}, {}", l0.v_max, l0.a_max, l0.j_max));
    }
    if !bands.is_empty() {
        legend.add(Swatch::Fill(RGBColor(255, 127, 14), 0.25), "switching: the virtual");
        legend.add(Swatch::Fill(WHITE, 0.0), "leader waits (speed 0)");
    }
    legend.agents(sc.n(), groups.contains_key(&0));
    legend.add(Swatch::Fill(WHITE, 0.0), "(lines coincide where the");
    legend.add(Swatch::Fill(WHITE, 0.0), "team flies rigidly)");
    legend.draw(&panel, 70)?;
    root.present()
}

pub(super) fn formation_error<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    sc: &Scenario,
    samples: &[SampleRow],
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let (plot, panel) = split_legend(root);
    let groups = by_agent(samples);
    let te = t_end(samples);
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
                let e = (r.state.p - l.state.p - r.offset).norm();
                // Non-finite or huge values are clamped so that the log axis stays drawable.
                let e = if e.is_finite() { e.clamp(FLOOR, 1e6) } else { 1e6 };
                top = top.max(e);
                runs.last_mut().expect("one run").push((r.t, e));
            } else if !runs.last().expect("one run").is_empty() {
                runs.push(Vec::new());
            }
        }
        series.push((id, runs));
    }
    let mut chart = ChartBuilder::on(&plot)
        .caption(format!("{}: formation error ‖pᵢ − p₀ − Δpᵢ‖ in consensus flight", sc.name), ("sans-serif", 24))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(72)
        .build_cartesian_2d(0.0..te, (FLOOR..top * 2.0).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc("error [m]")
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .label_style(("sans-serif", 15))
        .light_line_style(RGBColor(238, 238, 238))
        .draw()?;
    let w = if sc.n() > super::PALETTE.len() { 1 } else { 2 };
    for (id, runs) in series {
        for pts in runs.into_iter().filter(|r| !r.is_empty()) {
            chart.draw_series(LineSeries::new(pts, super::agent_color(id, sc.n()).stroke_width(w)))?;
        }
    }
    let mut legend = Legend::new();
    legend.agents(sc.n(), false);
    legend.add(Swatch::Fill(WHITE, 0.0), "gaps: switching or goal");
    legend.add(Swatch::Fill(WHITE, 0.0), "seeking (no formation)");
    legend.draw(&panel, 70)?;
    root.present()
}

/// The closest pair of followers against 2r, and the smallest obstacle clearance against 0, in
/// two panels (recorded samples; the run's summary has the exact continuous-time minima).
pub(super) fn separation<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    sc: &Scenario,
    samples: &[SampleRow],
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let (plot, panel) = split_legend(root);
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
    let te = t_end(samples);
    let area =
        plot.titled(&format!("{}: separation from each other and from obstacles", sc.name), ("sans-serif", 24))?;
    let panels = if clear.is_empty() { vec![area] } else { area.split_evenly((2, 1)) };
    let two_r = 2.0 * sc.vehicle_radius;
    let blue = RGBColor(31, 119, 180);
    let grey = RGBColor(90, 90, 90);
    let top = pair.iter().map(|p| p.1).fold(two_r, f64::max).min(8.0) * 1.1;
    let mut chart = linear_chart(
        &panels[0],
        None,
        64,
        0.0..te,
        0.0..top,
        (if clear.is_empty() { "t [s]" } else { "" }, "closest pair [m]"),
    )?;
    chart.draw_series(DashedLineSeries::new(vec![(0.0, two_r), (te, two_r)], 10, 5, LIMIT.stroke_width(2)))?;
    chart.draw_series(LineSeries::new(pair, blue.stroke_width(2)))?;
    let mut legend = Legend::new();
    legend.add(Swatch::Line(blue, 2, false), "closest pair of followers");
    legend.add(Swatch::Line(LIMIT, 2, true), format!("2r = {two_r} m: vehicles touch"));
    if !clear.is_empty() {
        let ctop = clear.iter().map(|p| p.1).fold(0.2, f64::max).min(8.0) * 1.1;
        let cbot = clear.iter().map(|p| p.1).fold(0.0f64, f64::min).max(-8.0) - 0.05 * ctop;
        let mut chart = linear_chart(&panels[1], None, 64, 0.0..te, cbot..ctop, ("t [s]", "obstacle clearance [m]"))?;
        chart.draw_series(DashedLineSeries::new(vec![(0.0, 0.0), (te, 0.0)], 10, 5, LIMIT.stroke_width(2)))?;
        chart.draw_series(LineSeries::new(clear, grey.stroke_width(2)))?;
        legend.add(Swatch::Line(grey, 2, false), "smallest clearance to an");
        legend.add(Swatch::Fill(WHITE, 0.0), "obstacle (lower bound)");
        legend.add(Swatch::Line(LIMIT, 2, true), "0: contact with an obstacle");
    }
    legend.draw(&panel, 70)?;
    root.present()
}
