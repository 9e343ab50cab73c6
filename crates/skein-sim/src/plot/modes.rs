//! Every follower's mode over time as a band, and the formations the team committed to, written
//! above the bands in up to three rows so that no two overlap (a label with no room is left
//! out; the events have every switch).

use plotters::coord::Shift;
use plotters::prelude::*;
use skein_core::agent::Mode;

use super::{by_agent, split_legend, DrawResult, Labels, Legend, Swatch};
use crate::scenario::Scenario;
use crate::sink::{EventKind, EventRecord, SampleRow};

fn mode_color(mode: Option<Mode>) -> RGBColor {
    match mode {
        Some(Mode::Consensus) => RGBColor(44, 160, 44),
        Some(Mode::Switching) => RGBColor(255, 127, 14),
        _ => RGBColor(214, 39, 40),
    }
}

/// Rows of formation labels above the bands.
const LABEL_ROWS: usize = 3;

pub(super) fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    sc: &Scenario,
    samples: &[SampleRow],
    events: &[EventRecord],
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let (plot, panel) = split_legend(root);
    let groups = by_agent(samples);
    let n = sc.n() as f64;
    let top = n + 0.6 + 0.55 * LABEL_ROWS as f64;
    let t_end = samples.iter().map(|s| s.t).filter(|t| t.is_finite()).fold(0.0, f64::max).max(1e-3);
    let mut chart = ChartBuilder::on(&plot)
        .caption(format!("{}: mode of each follower and the team's formation", sc.name), ("sans-serif", 24))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..t_end, 0.4..top)?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc("agent")
        .y_labels((sc.n() + 2).min(22))
        .y_label_formatter(&|v| {
            let k = v.round();
            if (v - k).abs() < 1e-6 && k >= 1.0 && k <= n {
                format!("{k:.0}")
            } else {
                String::new()
            }
        })
        .label_style(("sans-serif", 15))
        .light_line_style(RGBColor(238, 238, 238))
        .draw()?;
    for (&id, rows) in &groups {
        if id == 0 {
            continue;
        }
        let y = id as f64;
        // One rectangle per stretch of one mode (not per sample).
        let mut k = 0;
        while k + 1 < rows.len() {
            let m = rows[k].mode;
            let mut e = k + 1;
            while e + 1 < rows.len() && rows[e].mode == m {
                e += 1;
            }
            chart.draw_series(std::iter::once(Rectangle::new(
                [(rows[k].t, y - 0.35), (rows[e].t, y + 0.35)],
                mode_color(m).filled(),
            )))?;
            k = e;
        }
    }
    // Formations the team committed to, as agent 1 saw them.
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
    let font: TextStyle = ("sans-serif", 15).into_font().into();
    let mut labels = Labels::new();
    let (xr, _) = chart.plotting_area().get_pixel_range();
    labels.taken.push((xr.end, -100_000, 100_000, 100_000));
    let mut left_out = 0;
    for (t, name) in marks {
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(t, 0.5), (t, n + 0.5)],
            BLACK.mix(0.6).stroke_width(1),
        )))?;
        let name: String = name.chars().take(40).collect();
        let dim = root.estimate_text_size(&name, &font)?;
        let rows: Vec<(i32, i32)> = (0..LABEL_ROWS)
            .map(|r| (2, chart.backend_coord(&(t, n + 1.05 + 0.55 * r as f64)).1 - dim.1 as i32 / 2))
            .collect();
        let anchor = (chart.backend_coord(&(t, n)).0, 0);
        match labels.place(anchor, dim, &rows) {
            Some(at) => root.draw(&Text::new(name, at, font.clone()))?,
            None => left_out += 1,
        }
    }
    let mut legend = Legend::new();
    for (mode, label) in [
        (Mode::Consensus, "consensus (eq. 12)"),
        (Mode::Switching, "switching (planner to Tᵢ)"),
        (Mode::GoalSeeking, "goal seeking"),
    ] {
        legend.add(Swatch::Fill(mode_color(Some(mode)), 1.0), label);
    }
    legend.add(Swatch::Line(RGBColor(100, 100, 100), 1, false), "the team's formation from");
    legend.add(Swatch::Fill(WHITE, 0.0), "here (as agent 1 decided)");
    if left_out > 0 {
        legend.add(Swatch::Fill(WHITE, 0.0), format!("({left_out} labels left out: no room)"));
    }
    legend.draw(&panel, 70)?;
    root.present()
}
