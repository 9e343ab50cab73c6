//! Pictures of a run: the top view (the paper's Figs. 4 and 7: obstacles, trajectories,
//! formation snapshots, and at the scenario's `regions.plot_at` instants the common
//! obstacle-free region sliced at the formation's altitude, with the fields of view at the
//! first), ‖v‖, ‖a‖ and ‖j‖ over time against their limits (Fig. 11), each follower's formation
//! error in consensus flight (log scale), a side view (the informative vertical plane, or the
//! altitude over time when the flight is planar; Fig. 10), every follower's mode and the team's
//! formation over time, and the separations over time (closest pair against 2r, the smallest
//! obstacle clearance against 0, a lower bound from the faces).
//!
//! Every picture keeps its legend in a panel beside the data, never over it; labels that would
//! overlap others are moved or left out; up to [`PALETTE`]'s eight followers have
//! their own colours (none of them red, the colour of limits and targets), larger teams a
//! colour map over their ids with the legend compacted into one range. Drawn with plotters;
//! text uses the DejaVu Sans font shipped in `assets/fonts/` (embedded in the binary), so no
//! system font is needed.

mod modes;
mod series;
mod side;
mod topview;

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::scenario::Scenario;
use crate::sink::{EventRecord, SampleRow};

pub(crate) use topview::hull_xy;

static FONT: &[u8] = include_bytes!("../../../../assets/fonts/DejaVuSans.ttf");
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

/// Followers' colours for teams of up to eight (Tableau's, without red and grey).
pub const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Limits, 2r and targets: a colour no follower has.
pub(crate) const LIMIT: RGBColor = RGBColor(214, 39, 40);

/// Viridis without its last, yellow fifth (too faint on white): anchors at 0, ¼, ½, ¾, 1.
const COLORMAP: [(f64, f64, f64); 5] =
    [(68.0, 1.0, 84.0), (59.0, 82.0, 139.0), (33.0, 145.0, 140.0), (94.0, 201.0, 98.0), (190.0, 215.0, 50.0)];

fn colormap(x: f64) -> RGBColor {
    let x = x.clamp(0.0, 1.0) * (COLORMAP.len() - 1) as f64;
    let k = (x.floor() as usize).min(COLORMAP.len() - 2);
    let f = x - k as f64;
    let (a, b) = (COLORMAP[k], COLORMAP[k + 1]);
    let mix = |p: f64, q: f64| (p + (q - p) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// The colour of follower `id` in a team of `n`: its own up to eight, else the colour map.
pub(crate) fn agent_color(id: u32, n: usize) -> RGBColor {
    if n <= PALETTE.len() {
        PALETTE[(id.saturating_sub(1) as usize) % PALETTE.len()]
    } else {
        colormap(id.saturating_sub(1) as f64 / (n.max(2) - 1) as f64)
    }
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

type F64Chart<'a, DB> = Chart<'a, DB, plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>;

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
/// black, follower `id` in its colour.
fn agent_line<'a, DB: DrawingBackend + 'a>(
    chart: &mut F64Chart<'a, DB>,
    id: u32,
    n: usize,
    pieces: Vec<Vec<(f64, f64)>>,
) -> DrawResult<DB> {
    for pts in pieces {
        if id == 0 {
            chart.draw_series(DashedLineSeries::new(pts, 6, 4, BLACK.stroke_width(2)))?;
        } else {
            let w = if n > PALETTE.len() { 1 } else { 2 };
            chart.draw_series(LineSeries::new(pts, agent_color(id, n).stroke_width(w)))?;
        }
    }
    Ok(())
}

/// How a legend entry is drawn.
#[derive(Clone, Copy)]
enum Swatch {
    /// A line: colour, width, dashed.
    Line(RGBColor, u32, bool),
    /// A filled box: colour, opacity.
    Fill(RGBColor, f64),
    /// A box outline.
    Outline(RGBColor),
    /// A cross marker.
    Cross(RGBColor),
    /// A filled triangle marker.
    Triangle(RGBColor),
    /// A disc (vehicle).
    Disc(RGBColor),
    /// Every follower's colour as a strip from 1 to n.
    Ramp(usize),
}

/// A legend drawn in its own panel beside the chart (never over the data).
struct Legend {
    entries: Vec<(Swatch, String)>,
}

/// Width of the legend panel, px.
const LEGEND_W: u32 = 260;

impl Legend {
    fn new() -> Self {
        Self { entries: Vec::new() }
    }

    fn add(&mut self, s: Swatch, label: impl Into<String>) {
        self.entries.push((s, label.into()));
    }

    /// The followers: one entry each up to eight, else one colour strip; and the virtual
    /// leader if `leader`.
    fn agents(&mut self, n: usize, leader: bool) {
        if leader {
            self.add(Swatch::Line(BLACK, 2, true), "virtual leader");
        }
        if n <= PALETTE.len() {
            for id in 1..=n as u32 {
                self.add(Swatch::Line(agent_color(id, n), 2, false), format!("agent {id}"));
            }
        } else if n > 0 {
            self.add(Swatch::Ramp(n), format!("agents 1–{n} (colour by id)"));
        }
    }

    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>, top: i32) -> DrawResult<DB> {
        let font = ("sans-serif", 15).into_font();
        let mut y = top;
        for (s, label) in &self.entries {
            let (x0, x1) = (8, 36);
            match *s {
                Swatch::Line(c, w, dashed) => {
                    if dashed {
                        for k in 0..3 {
                            let a = x0 + k * 10;
                            area.draw(&PathElement::new(vec![(a, y), (a + 6, y)], c.stroke_width(w)))?;
                        }
                    } else {
                        area.draw(&PathElement::new(vec![(x0, y), (x1, y)], c.stroke_width(w)))?;
                    }
                }
                Swatch::Fill(c, a) => area.draw(&Rectangle::new([(x0, y - 6), (x1, y + 6)], c.mix(a).filled()))?,
                Swatch::Outline(c) => area.draw(&Rectangle::new([(x0, y - 6), (x1, y + 6)], c.stroke_width(2)))?,
                Swatch::Cross(c) => area.draw(&Cross::new((x0 + 14, y), 6, c.stroke_width(2)))?,
                Swatch::Triangle(c) => area.draw(&TriangleMarker::new((x0 + 14, y), 5, c.filled()))?,
                Swatch::Disc(c) => area.draw(&Circle::new((x0 + 14, y), 6, c.mix(0.5).filled()))?,
                Swatch::Ramp(n) => {
                    for k in 0..=(x1 - x0) {
                        let c = agent_color(1 + (k as usize * (n - 1) / (x1 - x0) as usize) as u32, n);
                        area.draw(&PathElement::new(vec![(x0 + k, y - 6), (x0 + k, y + 6)], c.stroke_width(1)))?;
                    }
                }
            }
            area.draw(&Text::new(label.clone(), (x1 + 8, y - 8), font.clone()))?;
            y += 22;
        }
        Ok(())
    }
}

/// Places labels so that none overlaps another or a reserved box (pixel rectangles of the
/// drawing area): each label tries a few offsets around its anchor and is left out if every
/// one collides.
struct Labels {
    taken: Vec<(i32, i32, i32, i32)>,
}

impl Labels {
    fn new() -> Self {
        Self { taken: Vec::new() }
    }

    /// Reserves the box of half-size (w, h) around pixel `c`.
    fn reserve(&mut self, c: (i32, i32), w: i32, h: i32) {
        self.taken.push((c.0 - w, c.1 - h, c.0 + w, c.1 + h));
    }

    /// The top-left pixel at which a `size` label near `anchor` fits, trying the offsets in
    /// order; the box is then reserved. `None`: nowhere free.
    fn place(&mut self, anchor: (i32, i32), size: (u32, u32), offsets: &[(i32, i32)]) -> Option<(i32, i32)> {
        let (w, h) = (size.0 as i32, size.1 as i32);
        for &(dx, dy) in offsets {
            let (x, y) = (anchor.0 + dx, anchor.1 + dy);
            let b = (x - 2, y - 2, x + w + 2, y + h + 2);
            if !self.taken.iter().any(|t| b.0 < t.2 && t.0 < b.2 && b.1 < t.3 && t.1 < b.3) {
                self.taken.push(b);
                return Some((x, y));
            }
        }
        None
    }
}

/// Offsets (px, to the label's top-left) around an anchor: below, above, right, left and the
/// diagonals, at one, two and three times `gap`.
fn around(size: (u32, u32), gap: i32) -> Vec<(i32, i32)> {
    let (w, h) = (size.0 as i32, size.1 as i32);
    let mut out = Vec::with_capacity(24);
    for k in 1..=3 {
        let g = gap * k;
        out.extend([
            (-w / 2, g),
            (-w / 2, -g - h),
            (g, -h / 2),
            (-g - w, -h / 2),
            (g, g),
            (-g - w, g),
            (g, -g - h),
            (-g - w, -g - h),
        ]);
    }
    out
}

/// A chart with linear f64 axes on `area`, its mesh and axis descriptions drawn.
fn linear_chart<'a, DB: DrawingBackend + 'a>(
    area: &'a DrawingArea<DB, Shift>,
    caption: Option<String>,
    y_label_area: u32,
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
    (x_desc, y_desc): (&str, &str),
) -> Result<F64Chart<'a, DB>, DrawingAreaErrorKind<DB::ErrorType>> {
    let mut b = ChartBuilder::on(area);
    if let Some(c) = caption {
        b.caption(c, ("sans-serif", 24));
    }
    let mut chart = b.margin(12).x_label_area_size(40).y_label_area_size(y_label_area).build_cartesian_2d(x, y)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(("sans-serif", 15))
        .light_line_style(RGBColor(238, 238, 238))
        .draw()?;
    Ok(chart)
}

/// A picture's data area and its legend panel, right of it.
fn split_legend<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>) -> (DrawingArea<DB, Shift>, DrawingArea<DB, Shift>) {
    let w = root.dim_in_pixel().0;
    root.split_horizontally(w.saturating_sub(LEGEND_W))
}

fn err(file: &Path, e: impl std::fmt::Display) -> PlotError {
    PlotError { file: file.display().to_string(), message: e.to_string() }
}

/// Draws one picture as PNG and SVG: `both!(dir, "name", (w, h), |area| draw(area, …))`.
macro_rules! both {
    ($dir:expr, $name:expr, $size:expr, |$a:ident| $draw:expr) => {{
        let f = $dir.join(concat!($name, ".png"));
        {
            let $a = BitMapBackend::new(&f, $size).into_drawing_area();
            let $a = &$a;
            $draw.map_err(|e| err(&f, e))?;
        }
        let f = $dir.join(concat!($name, ".svg"));
        let $a = SVGBackend::new(&f, $size).into_drawing_area();
        let $a = &$a;
        $draw.map_err(|e| err(&f, e))?;
    }};
}

/// Writes the pictures (topview, speeds, formation_error, side, modes, separation), each as
/// PNG and SVG, into `dir`; the region snapshots among `events` go into the top view.
pub fn write_plots(dir: &Path, sc: &Scenario, samples: &[SampleRow], events: &[EventRecord]) -> Result<(), PlotError> {
    if !register_font() {
        return Err(PlotError {
            file: "assets/fonts/DejaVuSans.ttf".into(),
            message: "embedded font could not be loaded".into(),
        });
    }
    let snaps = topview::snapshots(events);
    let (bounds, size) = topview::frame(sc, samples, &snaps);
    both!(dir, "topview", size, |a| topview::draw(a, sc, samples, &snaps, bounds));
    both!(dir, "speeds", (1100, 820), |a| series::speeds(a, sc, samples));
    both!(dir, "formation_error", (1100, 600), |a| series::formation_error(a, sc, samples));
    both!(dir, "side", (1100, 500), |a| side::draw(a, sc, samples));
    let h = (230 + 36 * sc.n().min(40)) as u32;
    both!(dir, "modes", (1100, h), |a| modes::draw(a, sc, samples, events));
    both!(dir, "separation", (1100, 700), |a| series::separation(a, sc, samples));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_follower_has_the_limit_colour_and_large_teams_get_distinct_colours() {
        for n in [4, 8, 24, 64] {
            let colours: Vec<RGBColor> = (1..=n as u32).map(|id| agent_color(id, n)).collect();
            assert!(colours.iter().all(|c| *c != LIMIT), "n = {n}");
            let mut distinct = colours.clone();
            distinct.sort_by_key(|c| (c.0, c.1, c.2));
            distinct.dedup();
            assert!(distinct.len() >= n.min(64) * 9 / 10, "n = {n}: {} distinct", distinct.len());
        }
    }

    #[test]
    fn a_label_that_would_overlap_another_moves_or_is_left_out() {
        let mut l = Labels::new();
        let size = (40, 12);
        let first = l.place((100, 100), size, &around(size, 4)).unwrap();
        let second = l.place((100, 100), size, &around(size, 4)).unwrap();
        assert_ne!(first, second);
        // Boxed in on every side: left out.
        let mut full = Labels::new();
        full.reserve((100, 100), 200, 200);
        assert_eq!(full.place((100, 100), size, &around(size, 4)), None);
    }
}
