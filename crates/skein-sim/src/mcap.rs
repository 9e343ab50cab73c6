//! `run.mcap` (issue 19): the run as an MCAP file in Foxglove's well-known schemas (protobuf),
//! written by the `foxglove` SDK, so that it opens in Foxglove (3-D panel, plots, log) and in
//! any MCAP reader.
//!
//! Topics (every time is simulated time, as nanoseconds from 0):
//!
//! | topic | schema | when |
//! |---|---|---|
//! | `/scene` | `foxglove.SceneUpdate` | at 0: obstacles (boxes as cubes, polytopes as triangle meshes, point clouds as small spheres), world bounds (line list), targets; moving obstacles again at every recorded instant |
//! | `/vehicles` | `foxglove.SceneUpdate` | every recorded instant: one sphere of the vehicle's radius per agent, coloured by mode (the virtual leader: a small black sphere) |
//! | `/tf` | `foxglove.FrameTransforms` | every recorded instant: `world` → `agent_<id>` (`leader` for agent 0) |
//! | `/fields_of_view` | `foxglove.SceneUpdate` | every epoch: a translucent sphere of the field-of-view radius around each follower |
//! | `/region` | `foxglove.SceneUpdate` | every epoch: the common region (Algorithm 1; 4-D regions sliced at the epoch start) as a triangle mesh |
//! | `/plans` | `foxglove.SceneUpdate` | when an agent sends its own path (switching, goal seeking): a line strip, shown until the path ends |
//! | `/leader_plan` | `foxglove.SceneUpdate` | every epoch: the cheapest leader plan proposed in it (the one a complete agreement adopts) |
//! | `/agent_<id>/metrics`, `/leader/metrics` | JSON (`skein.Metrics`, JSON schema) | every recorded instant: ‖v‖, ‖a‖, ‖j‖ and their limits, mode, formation error ‖p_i − p_0 − Δp_i‖ |
//! | `/events` | `foxglove.Log` | every event of events.jsonl, its JSON line as the message; contacts, violations, faults and stops as warnings |
//!
//! Plans come from the agents' outgoing messages, which only the in-process fleet hands to the
//! sink; a run whose agents are processes (`--transport zenoh`) has every topic but `/plans`
//! and `/leader_plan`.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;
use std::sync::Arc;

use foxglove::messages::{
    line_primitive, log, Color, CubePrimitive, Duration, FrameTransform, FrameTransforms, LinePrimitive, Log, Point3,
    Pose, Quaternion, SceneEntity, SceneUpdate, SpherePrimitive, Timestamp, TriangleListPrimitive, Vector3,
};
use foxglove::{Channel, Context, McapWriterHandle, PartialMetadata, RawChannel, Schema};
use skein_core::agent::{AgentInput, AgentOutput, CommonSnapshot, HeldRegion};
use skein_core::geometry::HPolytope;
use skein_core::message::{Candidate, Payload};
use skein_core::trajectory::Trajectory;
use skein_core::{AgentId, Mode, Vec3};

use crate::output::{push_event_line, OutputError};
use crate::scenario::{Obstacle, Scenario};
use crate::sink::{EventKind, EventRecord, SampleRow, SimEvent};

/// Largest number of points a point-cloud obstacle is drawn with (every k-th beyond).
const MAX_CLOUD_POINTS: usize = 5_000;

/// Longest event message written, bytes (events.jsonl has them whole).
const MAX_LOG_TEXT: usize = 4_096;

const METRICS_SCHEMA: &str = r#"{"title":"skein.Metrics","type":"object","properties":{"t":{"type":"number","description":"s"},"speed":{"type":"number","description":"m/s"},"accel":{"type":"number","description":"m/s^2"},"jerk":{"type":"number","description":"m/s^3"},"speed_limit":{"type":"number"},"accel_limit":{"type":"number"},"jerk_limit":{"type":"number"},"mode":{"type":"string"},"formation_error":{"type":"number","description":"m"}}}"#;

/// Simulated time (s) as nanoseconds; non-finite or negative times become 0.
fn nanos(t: f64) -> u64 {
    if t.is_finite() && t > 0.0 {
        (t * 1e9).round().min(u64::MAX as f64) as u64
    } else {
        0
    }
}

fn stamp(t: f64) -> Timestamp {
    let n = nanos(t);
    Timestamp::new((n / 1_000_000_000).min(u32::MAX as u64) as u32, (n % 1_000_000_000) as u32)
}

fn duration(d: f64) -> Duration {
    let n = nanos(d);
    Duration::new((n / 1_000_000_000).min(i32::MAX as u64) as i32, (n % 1_000_000_000) as u32)
}

fn v3(p: &Vec3) -> Vector3 {
    Vector3 { x: p.x, y: p.y, z: p.z }
}

fn p3(p: &Vec3) -> Point3 {
    Point3 { x: p.x, y: p.y, z: p.z }
}

fn pose(p: &Vec3) -> Pose {
    Pose { position: Some(v3(p)), orientation: Some(Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }) }
}

fn rgba(r: f64, g: f64, b: f64, a: f64) -> Color {
    Color { r, g, b, a }
}

/// The mode's colour (the replay page's): consensus blue, switching orange, goal seeking red.
fn mode_color(mode: Option<Mode>) -> Color {
    match mode {
        Some(Mode::Consensus) => rgba(0.12, 0.47, 0.71, 0.9),
        Some(Mode::Switching) => rgba(1.0, 0.5, 0.05, 0.9),
        Some(Mode::GoalSeeking) => rgba(0.84, 0.15, 0.16, 0.9),
        None => rgba(0.0, 0.0, 0.0, 0.9),
    }
}

fn mode_name(r: &SampleRow) -> &'static str {
    crate::replay::MODES[crate::replay::mode_code(r) as usize]
}

fn frame_of(agent: u32) -> String {
    if agent == 0 {
        "leader".into()
    } else {
        format!("agent_{agent}")
    }
}

fn entity(t: f64, id: String) -> SceneEntity {
    SceneEntity { timestamp: Some(stamp(t)), frame_id: "world".into(), id, ..Default::default() }
}

fn mesh(poly: &HPolytope<3>, color: Color) -> Option<TriangleListPrimitive> {
    let tris = poly.boundary_triangles();
    if tris.is_empty() {
        return None;
    }
    let points = tris.iter().flat_map(|t| t.iter().map(|v| Point3 { x: v.x, y: v.y, z: v.z })).collect();
    Some(TriangleListPrimitive { pose: Some(pose(&Vec3::zeros())), points, color: Some(color), ..Default::default() })
}

fn line(kind: line_primitive::Type, points: Vec<Point3>, color: Color, thickness: f64) -> LinePrimitive {
    LinePrimitive {
        r#type: kind as i32,
        pose: Some(pose(&Vec3::zeros())),
        thickness,
        scale_invariant: false,
        points,
        color: Some(color),
        ..Default::default()
    }
}

/// The positions of a planned path: its start and every piece's end.
fn path_points(c: &Candidate) -> (Vec<Point3>, f64) {
    let pieces: Vec<(f64, Vec3)> = c.jerks.iter().map(|j| (c.step, *j)).collect();
    let tr = Trajectory::from_jerks(c.t0, c.start, &pieces);
    let mut pts = vec![p3(&c.start.p)];
    pts.extend(tr.segments().iter().map(|s| p3(&s.end().p)));
    (pts, tr.end_time())
}

fn is_warning(e: &EventKind) -> bool {
    use skein_core::agent::AgentEvent as A;
    match e {
        EventKind::Sim(s) => matches!(
            s,
            SimEvent::Collision { .. }
                | SimEvent::ObstacleContact { .. }
                | SimEvent::LimitViolation { .. }
                | SimEvent::AgentFault { .. }
                | SimEvent::FailsafeBraking
                | SimEvent::CommandRejected { .. }
        ),
        EventKind::Agent(a) => matches!(a, A::EmergencyStop { .. } | A::BrakedForStop { .. } | A::AgentLost { .. }),
    }
}

/// Streams a run into `run.mcap` (a [`crate::sink::Sink`]'s calls, forwarded by the run
/// writer). Write errors are kept by the SDK's writer and returned by [`McapRecorder::close`].
pub struct McapRecorder {
    ctx: Arc<Context>,
    handle: Option<McapWriterHandle<BufWriter<File>>>,
    path: PathBuf,
    scene: Channel<SceneUpdate>,
    vehicles: Channel<SceneUpdate>,
    tf: Channel<FrameTransforms>,
    fovs: Channel<SceneUpdate>,
    region: Channel<SceneUpdate>,
    plans: Channel<SceneUpdate>,
    leader_plan: Channel<SceneUpdate>,
    log: Channel<Log>,
    metrics: BTreeMap<u32, Arc<RawChannel>>,
    /// Rows of the instant being recorded.
    instant: Vec<SampleRow>,
    radius: f64,
    fov: f64,
    limits: [f64; 3],
    leader_limits: [f64; 3],
    /// Moving obstacles: (index, obstacle).
    moving: Vec<(usize, Obstacle)>,
    /// The epoch of each agent's latest drawn own path.
    drawn_paths: BTreeMap<u32, u64>,
    /// The cheapest leader plan proposed in the latest epoch (lowest cost, then origin).
    leader_best: Option<Candidate>,
    line: String,
}

impl McapRecorder {
    /// Opens `run.mcap` in the folder (`file` from [`crate::folder::OwnedFolder::create_file`])
    /// and writes the scene of `sc` at time 0.
    pub fn new(file: BufWriter<File>, path: PathBuf, sc: &Scenario) -> Result<Self, OutputError> {
        let ctx = Context::new();
        let handle = foxglove::McapWriter::new()
            .context(&ctx)
            .create(file)
            .map_err(|e| OutputError::Io { path: path.clone(), source: std::io::Error::other(e.to_string()) })?;
        let lim = |l: &skein_core::Limits| [l.v_max, l.a_max, l.j_max];
        let mut r = Self {
            scene: ctx.channel_builder("/scene").build(),
            vehicles: ctx.channel_builder("/vehicles").build(),
            tf: ctx.channel_builder("/tf").build(),
            fovs: ctx.channel_builder("/fields_of_view").build(),
            region: ctx.channel_builder("/region").build(),
            plans: ctx.channel_builder("/plans").build(),
            leader_plan: ctx.channel_builder("/leader_plan").build(),
            log: ctx.channel_builder("/events").build(),
            ctx,
            handle: Some(handle),
            path,
            metrics: BTreeMap::new(),
            instant: Vec::new(),
            radius: sc.vehicle_radius,
            fov: sc.field_of_view.unwrap_or(0.0),
            limits: lim(&sc.limits),
            leader_limits: lim(&sc.leader_limits),
            moving: Vec::new(),
            drawn_paths: BTreeMap::new(),
            leader_best: None,
            line: String::new(),
        };
        r.write_scene(sc);
        Ok(r)
    }

    fn obstacle_entity(t: f64, k: usize, o: &Obstacle, shift: Vec3) -> SceneEntity {
        let grey = rgba(0.55, 0.55, 0.55, 0.8);
        let mut e = entity(t, format!("obstacle_{k}"));
        match o {
            Obstacle::Box { min, max, .. } => e.cubes.push(CubePrimitive {
                pose: Some(pose(&((min + max) / 2.0 + shift))),
                size: Some(v3(&(max - min))),
                color: Some(grey),
            }),
            Obstacle::Polytope { vertices, .. } => {
                let moved: Vec<_> = vertices.iter().map(|v| v + shift).collect();
                if let Some(m) = skein_core::geometry::VPolytope::new(moved).facets().ok().and_then(|h| mesh(&h, grey))
                {
                    e.triangles.push(m);
                }
            }
            Obstacle::Points { points } => {
                let every = points.len().div_ceil(MAX_CLOUD_POINTS).max(1);
                e.spheres.extend(points.iter().step_by(every).map(|p| SpherePrimitive {
                    pose: Some(pose(p)),
                    size: Some(Vector3 { x: 0.03, y: 0.03, z: 0.03 }),
                    color: Some(grey),
                }));
            }
        }
        e
    }

    fn write_scene(&mut self, sc: &Scenario) {
        let mut entities = Vec::new();
        for (k, o) in sc.obstacles.iter().enumerate() {
            if o.velocity() != Vec3::zeros() {
                self.moving.push((k, o.clone()));
            }
            entities.push(Self::obstacle_entity(0.0, k, o, Vec3::zeros()));
        }
        if let Some(w) = sc.world {
            let (lo, hi) = (w.min, w.max);
            let c = |i: usize| Point3 {
                x: if i & 1 == 0 { lo.x } else { hi.x },
                y: if i & 2 == 0 { lo.y } else { hi.y },
                z: if i & 4 == 0 { lo.z } else { hi.z },
            };
            let mut pts = Vec::new();
            for i in 0..8usize {
                for bit in [1, 2, 4] {
                    if i & bit == 0 {
                        pts.push(c(i));
                        pts.push(c(i | bit));
                    }
                }
            }
            let mut e = entity(0.0, "world_bounds".into());
            e.lines.push(line(line_primitive::Type::LineList, pts, rgba(0.3, 0.3, 0.3, 1.0), 0.01));
            entities.push(e);
        }
        for (k, p) in sc.targets.iter().enumerate() {
            let mut e = entity(0.0, format!("target_{}", k + 1));
            let d = 2.0 * sc.team_tolerance.max(0.05);
            e.spheres.push(SpherePrimitive {
                pose: Some(pose(p)),
                size: Some(Vector3 { x: d, y: d, z: d }),
                color: Some(rgba(0.84, 0.15, 0.16, 0.25)),
            });
            entities.push(e);
        }
        self.scene.log_with_time(&SceneUpdate { deletions: Vec::new(), entities }, 0u64);
    }

    /// A recorded sample (rows of one instant arrive together, in order).
    pub fn sample(&mut self, row: &SampleRow) {
        if self.instant.first().is_some_and(|r| r.t != row.t) {
            self.flush_instant();
        }
        self.instant.push(*row);
    }

    fn flush_instant(&mut self) {
        let Some(t) = self.instant.first().map(|r| r.t) else { return };
        let time = nanos(t);
        let leader = self.instant.iter().find(|r| r.agent == 0).map(|r| r.state.p);
        let mut vehicles = Vec::with_capacity(self.instant.len());
        let mut transforms = Vec::with_capacity(self.instant.len());
        let rows = std::mem::take(&mut self.instant);
        for r in &rows {
            let d = if r.agent == 0 { self.radius.min(0.05) * 2.0 } else { 2.0 * self.radius };
            let mut e = entity(t, frame_of(r.agent));
            e.spheres.push(SpherePrimitive {
                pose: Some(pose(&r.state.p)),
                size: Some(Vector3 { x: d, y: d, z: d }),
                color: Some(mode_color(r.mode)),
            });
            vehicles.push(e);
            transforms.push(FrameTransform {
                timestamp: Some(stamp(t)),
                parent_frame_id: "world".into(),
                child_frame_id: frame_of(r.agent),
                translation: Some(v3(&r.state.p)),
                rotation: Some(Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }),
            });
            let lim = if r.agent == 0 { self.leader_limits } else { self.limits };
            let error = match (r.agent, leader) {
                (0, _) | (_, None) => 0.0,
                (_, Some(p0)) => (r.state.p - p0 - r.offset).norm(),
            };
            let json = serde_json::json!({
                "t": t, "speed": r.state.v.norm(), "accel": r.state.a.norm(), "jerk": r.jerk.norm(),
                "speed_limit": lim[0], "accel_limit": lim[1], "jerk_limit": lim[2],
                "mode": mode_name(r), "formation_error": error,
            });
            let ch = self.metrics.entry(r.agent).or_insert_with(|| {
                let topic =
                    if r.agent == 0 { "/leader/metrics".to_string() } else { format!("/agent_{}/metrics", r.agent) };
                self.ctx
                    .channel_builder(topic)
                    .message_encoding("json")
                    .schema(Schema::new("skein.Metrics", "jsonschema", METRICS_SCHEMA.as_bytes().to_vec()))
                    .build_raw()
                    .expect("a new topic in the recorder's own context")
            });
            if let Ok(bytes) = serde_json::to_vec(&json) {
                ch.log_with_meta(&bytes, PartialMetadata { log_time: Some(time) });
            }
        }
        self.vehicles.log_with_time(&SceneUpdate { deletions: Vec::new(), entities: vehicles }, time);
        self.tf.log_with_time(&FrameTransforms { transforms }, time);
        if !self.moving.is_empty() {
            let entities = self.moving.iter().map(|(k, o)| Self::obstacle_entity(t, *k, o, o.velocity() * t)).collect();
            self.scene.log_with_time(&SceneUpdate { deletions: Vec::new(), entities }, time);
        }
        self.instant = rows;
        self.instant.clear();
    }

    /// An event, as a log message.
    pub fn event(&mut self, e: &EventRecord) {
        self.line.clear();
        push_event_line(&mut self.line, e);
        let mut text = self.line.trim_end().to_string();
        if text.len() > MAX_LOG_TEXT {
            let mut cut = MAX_LOG_TEXT;
            while !text.is_char_boundary(cut) {
                cut -= 1;
            }
            text.truncate(cut);
            text.push('…');
        }
        let level = if is_warning(&e.event) { log::Level::Warning } else { log::Level::Info };
        let name = if e.agent == 0 { "world".to_string() } else { format!("agent_{}", e.agent) };
        let msg =
            Log { timestamp: Some(stamp(e.t)), level: level as i32, message: text, name, file: String::new(), line: 0 };
        self.log.log_with_time(&msg, nanos(e.t));
    }

    /// An agent's step: its own sent path, and the leader plans it proposed.
    pub fn agent_step(&mut self, id: AgentId, input: &AgentInput<'_>, output: &AgentOutput) {
        let t = input.t;
        for m in &output.outbox {
            match &m.payload {
                Payload::Paths(cands) => {
                    for c in cands.iter().filter(|c| c.origin == id && !c.jerks.is_empty()) {
                        if self.drawn_paths.get(&id.0).is_some_and(|&e| e >= c.epoch) {
                            continue;
                        }
                        self.drawn_paths.insert(id.0, c.epoch);
                        let (pts, end) = path_points(c);
                        let mut e = entity(t, format!("plan_{}", id.0));
                        e.lifetime = Some(duration(end - t));
                        e.lines.push(line(line_primitive::Type::LineStrip, pts, rgba(0.84, 0.15, 0.16, 0.8), 0.02));
                        self.plans.log_with_time(&SceneUpdate { deletions: Vec::new(), entities: vec![e] }, nanos(t));
                    }
                }
                Payload::Proposal(p) if !p.candidate.jerks.is_empty() => {
                    let c = &p.candidate;
                    let newer = self.leader_best.as_ref().is_some_and(|b| c.epoch > b.epoch);
                    if newer {
                        self.flush_leader_plan(t);
                    }
                    let better = self
                        .leader_best
                        .as_ref()
                        .is_none_or(|b| c.epoch == b.epoch && (c.cost, c.origin.0) < (b.cost, b.origin.0));
                    if better {
                        self.leader_best = Some(c.clone());
                    }
                }
                _ => {}
            }
        }
    }

    fn flush_leader_plan(&mut self, t: f64) {
        let Some(c) = self.leader_best.take() else { return };
        let (pts, end) = path_points(&c);
        let mut e = entity(t, "leader_plan".into());
        e.lifetime = Some(duration(end - t));
        e.lines.push(line(line_primitive::Type::LineStrip, pts, rgba(0.0, 0.0, 0.0, 0.9), 0.02));
        self.leader_plan.log_with_time(&SceneUpdate { deletions: Vec::new(), entities: vec![e] }, nanos(t));
    }

    /// A new common region: its mesh, and the followers' fields of view at this instant.
    pub fn common_region(&mut self, t: f64, c: &CommonSnapshot) {
        let region = match &c.region {
            HeldRegion::D3(p) => p.clone(),
            // The slice at the epoch's start (t = 0 in the region's time).
            HeldRegion::D4(p) => HPolytope::<3>::new(
                p.a.iter().map(|a| skein_core::geometry::Point::<3>::new(a[0], a[1], a[2])).collect(),
                p.b.clone(),
            ),
        };
        let mut e = entity(t, "common_region".into());
        if let Some(m) = mesh(&region, rgba(0.17, 0.63, 0.17, 0.25)) {
            e.triangles.push(m);
        }
        self.region.log_with_time(&SceneUpdate { deletions: Vec::new(), entities: vec![e] }, nanos(t));
        if self.fov > 0.0 {
            let d = 2.0 * self.fov;
            let entities = self
                .instant
                .iter()
                .filter(|r| r.agent > 0)
                .map(|r| {
                    let mut e = entity(t, format!("fov_{}", r.agent));
                    e.spheres.push(SpherePrimitive {
                        pose: Some(pose(&r.state.p)),
                        size: Some(Vector3 { x: d, y: d, z: d }),
                        color: Some(rgba(0.12, 0.47, 0.71, 0.06)),
                    });
                    e
                })
                .collect();
            self.fovs.log_with_time(&SceneUpdate { deletions: Vec::new(), entities }, nanos(t));
        }
    }

    /// Writes what is pending and closes the file.
    pub fn close(mut self) -> Result<(), OutputError> {
        self.flush_instant();
        let t = self.leader_best.as_ref().map_or(0.0, |c| c.t0);
        self.flush_leader_plan(t);
        let path = self.path.clone();
        let handle = self.handle.take().expect("closed once");
        let w = handle
            .close()
            .map_err(|e| OutputError::Io { path: path.clone(), source: std::io::Error::other(e.to_string()) })?;
        w.into_inner()
            .map_err(|e| OutputError::Io { path: path.clone(), source: e.into_error() })?
            .sync_all()
            .map_err(|source| OutputError::Io { path, source })
    }
}
