//! `replay.html`: one self-contained page per run folder that animates the flight (issue 19).
//!
//! The page is ordinary source in `assets/replay/` (HTML, CSS, JavaScript, no library, no
//! network), embedded here at build time; the run's data goes into it as one JSON object.
//!
//! **Downsampling.** The page shows at most [`REPLAY_FRAMES`] instants, and at most
//! [`REPLAY_AGENT_FRAMES`] (agent, instant) pairs: every k-th recorded instant, k the smallest
//! whole number that keeps under both bounds, plus the last (the paper's 30 s at 50 Hz keep all
//! 1,501; 64 agents and the leader over 60 s at 50 Hz all 3,001; over 120 s every 2nd), and the
//! page interpolates linearly between them (not across a jump of the virtual leader).
//! Positions are written in millimetres and speeds, accelerations and jerks in thousandths, as
//! integers, so that a page stays under about 16 MB whatever the team. Events are those
//! [`listed`], at most [`REPLAY_EVENTS`].

use std::fmt::Write;

use serde::Serialize;
use skein_core::agent::AgentEvent;
use skein_core::Mode;

use crate::scenario::{Obstacle, Scenario};
use crate::sink::{EventKind, EventRecord, SampleRow, SimEvent};

/// Most instants the page holds.
pub const REPLAY_FRAMES: usize = 4_000;

/// Most (agent, instant) frames the page holds: about 60 bytes each, so a page stays under
/// 16 MB whatever the team.
pub const REPLAY_AGENT_FRAMES: usize = 250_000;

/// Most events the page lists.
pub const REPLAY_EVENTS: usize = 2_000;

/// Whether the page lists this event on its timeline: switches and goal seeking, the team at a
/// target, stops, braking, fallbacks and joins, members lost and faults, slow links, contacts,
/// violations and plan periods.
pub fn listed(e: &EventKind) -> bool {
    use AgentEvent as A;
    match e {
        EventKind::Agent(a) => matches!(
            a,
            A::SwitchStarted { .. }
                | A::SwitchCompleted { .. }
                | A::GoalSeekingStarted { .. }
                | A::EmergencyStop { .. }
                | A::BrakedForStop { .. }
                | A::LeaderBraking { .. }
                | A::Fallback { .. }
                | A::SwitchJoined { .. }
                | A::AgentLost { .. }
                | A::LinkSlow { .. }
                | A::PlanPeriod { .. }
        ),
        EventKind::Sim(s) => matches!(
            s,
            SimEvent::TeamReachedTarget { .. }
                | SimEvent::AgentFault { .. }
                | SimEvent::Collision { .. }
                | SimEvent::ObstacleContact { .. }
                | SimEvent::LimitViolation { .. }
                | SimEvent::LeaderJump { .. }
        ),
    }
}

const PAGE: &str = include_str!("../assets/replay/replay.html");
const SCRIPT: &str = include_str!("../assets/replay/replay.js");
const STYLE: &str = include_str!("../assets/replay/replay.css");

/// Longest scenario name or event text written into the page, characters.
const MAX_TEXT: usize = 120;

#[derive(Serialize)]
struct Data<'a> {
    name: String,
    radius: f64,
    fov: f64,
    limits: [f64; 3],
    leader_limits: [f64; 3],
    planner_period: f64,
    world: Option<[[f64; 3]; 2]>,
    targets: Vec<[f64; 3]>,
    reach: f64,
    obstacles: Vec<Obs>,
    /// Agent ids, the leader (0) first if recorded.
    ids: Vec<u32>,
    /// Frame times, s.
    t: Vec<f64>,
    /// Per agent (as `ids`), per frame: x, y, z in mm; ‖v‖, ‖a‖, ‖j‖ in thousandths; mode code;
    /// slot offset x, y in mm.
    tracks: Vec<Track>,
    modes: &'a [&'a str],
    snapshots: Vec<Snap>,
    events: Vec<Ev>,
}

#[derive(Serialize)]
struct Obs {
    poly: Vec<[f64; 2]>,
    z: [f64; 2],
    points: bool,
}

#[derive(Serialize, Default)]
struct Track {
    x: Vec<i64>,
    y: Vec<i64>,
    z: Vec<i64>,
    v: Vec<i64>,
    a: Vec<i64>,
    j: Vec<i64>,
    m: Vec<u8>,
    ox: Vec<i64>,
    oy: Vec<i64>,
    /// Whether the frame was reached by a jump (the leader parked or placed): no trail line.
    jump: Vec<u8>,
}

#[derive(Serialize)]
struct Snap {
    t: f64,
    polygon: Vec<[f64; 2]>,
}

#[derive(Serialize)]
struct Ev {
    t: f64,
    agent: u32,
    kind: String,
    text: String,
}

/// Mode codes of the page: index into this list (trajectory.csv's mode names; run.mcap's
/// metrics use them too).
pub(crate) const MODES: &[&str] = &["consensus", "switching", "goal_seeking", "leader", "leader_jump"];

/// A row's index into [`MODES`].
pub(crate) fn mode_code(r: &SampleRow) -> u8 {
    match (r.mode, r.jumped) {
        (Some(Mode::Consensus), _) => 0,
        (Some(Mode::Switching), _) => 1,
        (Some(Mode::GoalSeeking), _) => 2,
        (None, false) => 3,
        (None, true) => 4,
    }
}

/// A finite number rounded to an integer of `scale` units, clamped so that no input makes the
/// page's numbers unreadable (±1e12 units).
fn q(x: f64, scale: f64) -> i64 {
    if x.is_nan() {
        0
    } else {
        (x * scale).round().clamp(-1e12, 1e12) as i64
    }
}

fn short(s: &str) -> String {
    let mut out: String = s.chars().take(MAX_TEXT).collect();
    if s.chars().count() > MAX_TEXT {
        out.push('…');
    }
    out
}

fn finite2(p: [f64; 2]) -> bool {
    p.iter().all(|c| c.is_finite())
}

fn obstacles(sc: &Scenario) -> Vec<Obs> {
    let mut out = Vec::new();
    for o in &sc.obstacles {
        match o {
            Obstacle::Box { min, max, .. } => out.push(Obs {
                poly: vec![[min.x, min.y], [max.x, min.y], [max.x, max.y], [min.x, max.y]],
                z: [min.z, max.z],
                points: false,
            }),
            Obstacle::Polytope { vertices, .. } => {
                let pts: Vec<(f64, f64)> = vertices.iter().map(|v| (v.x, v.y)).collect();
                let (lo, hi) =
                    vertices.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| (l.min(v.z), h.max(v.z)));
                out.push(Obs {
                    poly: crate::plot::hull_xy(&pts).into_iter().map(|(x, y)| [x, y]).collect(),
                    z: [lo, hi],
                    points: false,
                });
            }
            Obstacle::Points { points } => out.push(Obs {
                poly: points.iter().map(|p| [p.x, p.y]).collect(),
                z: points.iter().fold([f64::INFINITY, f64::NEG_INFINITY], |[l, h], p| [l.min(p.z), h.max(p.z)]),
                points: true,
            }),
        }
    }
    for o in &mut out {
        o.poly.retain(|p| finite2(*p));
    }
    out
}

fn event_text(e: &EventRecord) -> Option<(String, String)> {
    if !listed(&e.event) {
        return None;
    }
    let j = serde_json::to_value(e).ok()?;
    let kind = j.get("kind")?.as_str()?.to_string();
    let text = match &e.event {
        EventKind::Agent(AgentEvent::SwitchStarted { from, to, .. }) => format!("switch {from} → {to}"),
        EventKind::Agent(AgentEvent::SwitchCompleted { formation, .. }) => format!("formed {formation}"),
        EventKind::Agent(AgentEvent::EmergencyStop { speed, .. }) => format!("emergency stop at {speed:.2} m/s"),
        EventKind::Agent(AgentEvent::BrakedForStop { other, distance, speed }) => {
            format!("braked at {speed:.2} m/s: its plan met agent {}'s stop ({distance:.2} m)", other.0)
        }
        EventKind::Agent(AgentEvent::LeaderBraking { reason, .. }) => format!("leader braking: {reason}"),
        EventKind::Agent(AgentEvent::PlanPeriod { period, age }) => format!("plans every {period} epochs ({age:.2} s)"),
        EventKind::Sim(SimEvent::AgentFault { fault }) => format!("agent fault: {fault}"),
        EventKind::Sim(SimEvent::TeamReachedTarget { index, worst_error, tolerance, live_followers }) => format!(
            "the team ({live_followers} followers) at target {}: worst {worst_error:.2} m of {tolerance} m",
            index + 1
        ),
        _ => {
            // The event's own fields, compact.
            let mut s = String::new();
            if let Some(o) = j.as_object() {
                for (k, v) in o.iter().filter(|(k, _)| !matches!(k.as_str(), "t" | "agent" | "kind")) {
                    let _ = write!(s, "{k}={v} ");
                }
            }
            s.trim_end().to_string()
        }
    };
    Some((kind, short(&text)))
}

/// The page for a run: `samples` (every recorded row, in order) and `events` (in order).
pub fn page(sc: &Scenario, samples: &[SampleRow], events: &[EventRecord]) -> String {
    // Instants and their rows.
    let mut instants: Vec<(f64, usize, usize)> = Vec::new();
    let mut k = 0;
    while k < samples.len() {
        let t = samples[k].t;
        let start = k;
        while k < samples.len() && samples[k].t == t {
            k += 1;
        }
        instants.push((t, start, k));
    }
    let mut ids: Vec<u32> = samples.iter().map(|r| r.agent).collect();
    ids.sort_unstable();
    ids.dedup();
    let frames = REPLAY_FRAMES.min(REPLAY_AGENT_FRAMES / ids.len().max(1)).max(2);
    let stride = instants.len().div_ceil(frames).max(1);
    let index = |id: u32| ids.binary_search(&id).ok();
    let mut tracks: Vec<Track> = ids.iter().map(|_| Track::default()).collect();
    let mut t = Vec::new();
    for (n, &(ti, a, b)) in instants.iter().enumerate() {
        // Every stride-th instant, and the last one.
        if n % stride != 0 && n + 1 != instants.len() {
            continue;
        }
        t.push(ti);
        let mut seen = vec![false; ids.len()];
        for r in &samples[a..b] {
            let Some(i) = index(r.agent) else { continue };
            if seen[i] {
                continue;
            }
            seen[i] = true;
            let tr = &mut tracks[i];
            let s = &r.state;
            tr.x.push(q(s.p.x, 1e3));
            tr.y.push(q(s.p.y, 1e3));
            tr.z.push(q(s.p.z, 1e3));
            tr.v.push(q(s.v.norm(), 1e3));
            tr.a.push(q(s.a.norm(), 1e3));
            tr.j.push(q(r.jerk.norm(), 1e3));
            tr.m.push(mode_code(r));
            tr.ox.push(q(r.offset.x, 1e3));
            tr.oy.push(q(r.offset.y, 1e3));
            tr.jump.push(u8::from(r.jumped));
        }
        // An agent missing at an instant repeats its last frame (every track has every frame).
        for (i, was) in seen.iter().enumerate() {
            if !was {
                let tr = &mut tracks[i];
                macro_rules! rep {
                    ($($f:ident),*) => {$( let v = tr.$f.last().copied().unwrap_or_default(); tr.$f.push(v); )*};
                }
                rep!(x, y, z, v, a, j, m, ox, oy, jump);
            }
        }
    }
    let snapshots = events
        .iter()
        .filter_map(|e| match &e.event {
            EventKind::Sim(SimEvent::RegionSnapshot { t0, polygon, .. }) => {
                Some(Snap { t: *t0, polygon: polygon.iter().copied().filter(|p| finite2(*p)).collect() })
            }
            _ => None,
        })
        .collect();
    let evs = events
        .iter()
        .filter_map(|e| event_text(e).map(|(kind, text)| Ev { t: e.t, agent: e.agent, kind, text }))
        .take(REPLAY_EVENTS)
        .collect();
    let lim = |l: &skein_core::Limits| [l.v_max, l.a_max, l.j_max];
    let data = Data {
        name: short(&sc.name),
        radius: sc.vehicle_radius,
        fov: sc.field_of_view.unwrap_or(0.0),
        limits: lim(&sc.limits),
        leader_limits: lim(&sc.leader_limits),
        planner_period: 1.0 / sc.timing.planner_rate,
        world: sc.world.map(|w| [[w.min.x, w.min.y, w.min.z], [w.max.x, w.max.y, w.max.z]]),
        targets: sc.targets.iter().map(|p| [p.x, p.y, p.z]).collect(),
        reach: sc.team_tolerance,
        obstacles: obstacles(sc),
        ids,
        t,
        tracks,
        modes: MODES,
        snapshots,
        events: evs,
    };
    // Non-finite numbers become null in JSON; `</` cannot end the script element early.
    let json = serde_json::to_string(&data).unwrap_or_else(|_| "null".into()).replace("</", "<\\/");
    PAGE.replacen("/*SKEIN_STYLE*/", STYLE, 1).replacen("/*SKEIN_DATA*/null", &json, 1).replacen(
        "/*SKEIN_SCRIPT*/",
        SCRIPT,
        1,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use skein_core::{State, Vec3};

    fn row(t: f64, agent: u32, x: f64) -> SampleRow {
        SampleRow {
            t,
            agent,
            mode: (agent > 0).then_some(Mode::Consensus),
            jumped: false,
            offset: Vec3::zeros(),
            state: State::at_rest(Vec3::new(x, 0.0, 1.0)),
            jerk: Vec3::zeros(),
        }
    }

    fn paper() -> Scenario {
        let text = include_str!("../../../scenarios/paper.toml");
        Scenario::from_toml_str(text, std::path::Path::new("paper.toml")).expect("paper")
    }

    fn data(page: &str) -> serde_json::Value {
        let start = page.find("id=\"skein-data\"").expect("data element");
        let open = page[start..].find('>').unwrap() + start + 1;
        let close = page[open..].find("</script>").unwrap() + open;
        serde_json::from_str(&page[open..close]).expect("valid JSON")
    }

    #[test]
    fn the_page_holds_every_instant_up_to_the_bound_and_names_no_remote_resource() {
        let sc = paper();
        let samples: Vec<SampleRow> =
            (0..10).flat_map(|k| [row(k as f64 * 0.02, 0, 0.0), row(k as f64 * 0.02, 1, 0.1 * k as f64)]).collect();
        let p = page(&sc, &samples, &[]);
        let d = data(&p);
        assert_eq!(d["t"].as_array().unwrap().len(), 10);
        assert_eq!(d["ids"], serde_json::json!([0, 1]));
        assert_eq!(d["tracks"][1]["x"][9], 900, "mm");
        assert!(!p.contains("http://") && !p.contains("https://") && !p.contains("/*SKEIN_"), "self-contained");
    }

    #[test]
    fn many_instants_are_thinned_to_the_bound_and_keep_the_last() {
        let sc = paper();
        let n = 3 * REPLAY_FRAMES + 7;
        let samples: Vec<SampleRow> = (0..n).map(|k| row(k as f64 * 0.01, 1, k as f64)).collect();
        let d = data(&page(&sc, &samples, &[]));
        let t = d["t"].as_array().unwrap();
        assert!(t.len() <= REPLAY_FRAMES + 1, "{}", t.len());
        assert_eq!(t.last().unwrap().as_f64().unwrap(), (n - 1) as f64 * 0.01);
    }

    #[test]
    fn regression_huge_or_non_finite_numbers_and_a_script_end_in_a_name_do_not_break_the_page() {
        let mut sc = paper();
        sc.name = format!("</script><script>alert(1)</script>{}", "x".repeat(10_000_000));
        let samples = vec![row(0.0, 1, 1e308), row(0.0, 2, f64::NAN)];
        let p = page(&sc, &samples, &[]);
        let d = data(&p);
        assert!(d["name"].as_str().unwrap().chars().count() <= MAX_TEXT + 1);
        assert_eq!(d["tracks"][0]["x"][0], 1_000_000_000_000i64);
        assert_eq!(d["tracks"][1]["x"][0], 0);
        assert!(p.len() < 200_000, "{}", p.len());
    }
}
