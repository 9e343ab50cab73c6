//! Validation of a parsed scenario, table by table: each `[table]` is checked by its own
//! function on the context (which names the file in every error), in the order of the file, and
//! `Scenario::validate` ties the tables together (timing, the cycle and regions depend on several).

use super::checks::{num, point, StartClear, COORD_MAX};
use super::*;
use skein_core::planner::route::RouteSettings;

/// What `[vehicle]` and `[leader]` give.
struct VehicleTable {
    vehicle_radius: f64,
    limits: Limits,
    field_of_view: Option<f64>,
    sees_team: bool,
    leader_limits: Limits,
    leader_start: Vec3,
}

/// The file being validated: named in every error.
pub(super) struct Ctx<'a> {
    pub(super) path: &'a Path,
}

impl Ctx<'_> {
    /// `[vehicle]` and `[leader]`: the limits (the leader's below the followers', Sect. 4.2),
    /// the radius, the field of view and the leader's start.
    fn vehicle_table(&self, v: &RawVehicle, l: &RawLeader) -> Result<VehicleTable, ScenarioError> {
        let c = self;
        let vehicle_radius = c.positive("vehicle.radius", v.radius)?;
        let limits = Limits {
            v_max: c.positive("vehicle.v_max", v.v_max)?,
            a_max: c.positive("vehicle.a_max", v.a_max)?,
            j_max: c.positive("vehicle.j_max", v.j_max)?,
        };
        let field_of_view = v.field_of_view.map(|f| c.positive("vehicle.field_of_view", f)).transpose()?;
        let leader_limits = Limits {
            v_max: c.positive("leader.v_max", l.v_max)?,
            a_max: c.positive("leader.a_max", l.a_max)?,
            j_max: c.positive("leader.j_max", l.j_max)?,
        };
        for (name, lv, fv) in [
            ("v_max", leader_limits.v_max, limits.v_max),
            ("a_max", leader_limits.a_max, limits.a_max),
            ("j_max", leader_limits.j_max, limits.j_max),
        ] {
            if lv >= fv {
                return Err(c.err(
                    format!("leader.{name}"),
                    format!("the leader's limit must be below the followers' (Sect. 4.2): leader {lv} >= vehicle {fv}"),
                ));
            }
        }
        let leader_start = c.vec3("leader.start", l.start)?;
        let sees_team = v.sees_team.unwrap_or(true);
        Ok(VehicleTable { vehicle_radius, limits, field_of_view, sees_team, leader_limits, leader_start })
    }

    /// `[[agents]]`: ids exactly 1..=N (any order in the file; sorted here), initial states
    /// within the limits, own fields of view beyond the radius, no two closer than 2r.
    fn agents_table(
        &self,
        raw: &[RawAgent],
        limits: &Limits,
        vehicle_radius: f64,
    ) -> Result<Vec<AgentSpec>, ScenarioError> {
        let c = self;
        // Agents: ids must be exactly 1..=N (any order in the file; sorted here).
        if raw.is_empty() {
            return Err(c.err("agents", "at least one agent is required"));
        }
        let n = raw.len();
        let mut agents: Vec<Option<AgentSpec>> = vec![None; n];
        for (k, a) in raw.iter().enumerate() {
            let f = format!("agents[{k}]");
            if a.id == 0 || a.id as usize > n {
                return Err(
                    c.err(format!("{f}.id"), format!("ids must be 1..={n} (0 is the virtual leader), got {}", a.id))
                );
            }
            let slot = &mut agents[a.id as usize - 1];
            if slot.is_some() {
                return Err(c.err(format!("{f}.id"), format!("duplicate agent id {}", a.id)));
            }
            let initial = State {
                p: c.vec3(&format!("{f}.position"), a.position)?,
                v: c.vec3(&format!("{f}.velocity"), a.velocity)?,
                a: c.vec3(&format!("{f}.acceleration"), a.acceleration)?,
            };
            if initial.v.norm() > limits.v_max {
                return Err(c.err(
                    format!("{f}.velocity"),
                    format!("speed {} exceeds vehicle.v_max {}", initial.v.norm(), limits.v_max),
                ));
            }
            if initial.a.norm() > limits.a_max {
                return Err(c.err(
                    format!("{f}.acceleration"),
                    format!("norm {} exceeds vehicle.a_max {}", initial.a.norm(), limits.a_max),
                ));
            }
            let fov = a
                .field_of_view
                .map(|f| c.positive(&format!("agents[{k}].field_of_view"), f))
                .transpose()?
                .filter(|f| *f > vehicle_radius)
                .map(Ok)
                .or_else(|| {
                    a.field_of_view.map(|f| {
                        Err(c.err(
                            format!("agents[{k}].field_of_view"),
                            format!("{f} m must exceed the vehicle radius {vehicle_radius} m"),
                        ))
                    })
                })
                .transpose()?;
            *slot = Some(AgentSpec { id: AgentId(a.id), initial, field_of_view: fov });
        }
        let agents: Vec<AgentSpec> =
            agents.into_iter().map(|a| a.expect("every id 1..=n filled: n distinct ids in range")).collect();
        for i in 0..n {
            for j in (i + 1)..n {
                let d = (agents[i].initial.p - agents[j].initial.p).norm();
                if d < 2.0 * vehicle_radius {
                    return Err(c.err(
                        "agents",
                        format!(
                            "agents {} and {} start {} m apart, closer than 2 * vehicle.radius = {} m",
                            i + 1,
                            j + 1,
                            num(d),
                            num(2.0 * vehicle_radius)
                        ),
                    ));
                }
            }
        }
        Ok(agents)
    }

    /// A graph error as the field it concerns.
    fn graph_err(&self, e: GraphError) -> ScenarioError {
        match e {
            GraphError::UnknownAgent(..) | GraphError::SelfLoop(_) => self.err("graph.edges", e.to_string()),
            GraphError::NoLeaderLink => self.err("graph.leader_links", e.to_string()),
            GraphError::Disconnected(_) => self.err("graph", e.to_string()),
            GraphError::MuTooSmall { .. } => self.err("control.mu", e.to_string()),
        }
    }

    /// `[graph]`: edges or a communication radius, leader links naming agents.
    fn graph_table(&self, g: &RawGraph, agents: &[AgentSpec]) -> Result<CommGraph, ScenarioError> {
        let c = self;
        let n = agents.len();
        // Graph.
        let graph_err = |e| c.graph_err(e);
        for (k, &id) in g.leader_links.iter().enumerate() {
            if id == 0 || id as usize > n {
                return Err(c.err(format!("graph.leader_links[{k}]"), format!("must name an agent 1..={n}, got {id}")));
            }
        }
        let graph = match (&g.edges, g.comm_radius) {
            (Some(_), Some(_)) => return Err(c.err("graph", "give either edges or comm_radius, not both")),
            (None, None) => return Err(c.err("graph", "give edges = [[i, j], ...] or comm_radius (m)")),
            (Some(edges), None) => {
                let e: Vec<(u32, u32)> = edges.iter().map(|&[i, j]| (i, j)).collect();
                CommGraph::from_edges(n, &e, &g.leader_links).map_err(graph_err)?
            }
            (None, Some(r)) => {
                let r = c.positive("graph.comm_radius", r)?;
                let p: Vec<Vec3> = agents.iter().map(|a| a.initial.p).collect();
                CommGraph::from_radius(&p, r, &g.leader_links).map_err(graph_err)?
            }
        };
        Ok(graph)
    }

    /// `[[formations]]`: named, unique, one offset per agent, slots at least 2r apart.
    fn formations_table(
        &self,
        raw: &[RawFormation],
        n: usize,
        vehicle_radius: f64,
    ) -> Result<Vec<FormationTemplate>, ScenarioError> {
        let c = self;
        // Formations.
        if raw.is_empty() {
            return Err(c.err("formations", "at least one formation template is required"));
        }
        let mut formations = Vec::new();
        for (k, f) in raw.iter().enumerate() {
            let field = format!("formations[{k}]");
            c.name(&format!("{field}.name"), &f.name)?;
            if formations.iter().any(|o: &FormationTemplate| o.name == f.name) {
                return Err(c.err(format!("{field}.name"), format!("duplicate formation name {:?}", f.name)));
            }
            if f.offsets.len() != n {
                return Err(c.err(
                    format!("{field}.offsets"),
                    format!("has {} offsets but there are {n} agents", f.offsets.len()),
                ));
            }
            let offsets = c.vec3s(&format!("{field}.offsets"), &f.offsets)?;
            let t = FormationTemplate { name: f.name.clone(), priority: f.priority, offsets };
            if t.min_slot_spacing() < 2.0 * vehicle_radius {
                // Name the closest pair (slot i is agent i + 1's).
                let (i, j, d) = (0..n)
                    .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
                    .map(|(i, j)| (i, j, (t.offsets[i] - t.offsets[j]).norm()))
                    .min_by(|a, b| a.2.total_cmp(&b.2))
                    .unwrap_or((0, 0, 0.0));
                return Err(c.err(
                    format!("{field}.offsets"),
                    format!(
                        "slots {i} and {j} (agents {} and {}) are {} m apart, closer than 2 * vehicle.radius = {} m",
                        i + 1,
                        j + 1,
                        num(d),
                        num(2.0 * vehicle_radius)
                    ),
                ));
            }
            formations.push(t);
        }
        Ok(formations)
    }

    /// `[[obstacles]]`: boxes with min < max, polytopes with an interior, non-empty point sets.
    fn obstacles_table(&self, raw: &[RawObstacle]) -> Result<Vec<Obstacle>, ScenarioError> {
        let c = self;
        // Obstacles.
        let mut obstacles = Vec::new();
        for (k, o) in raw.iter().enumerate() {
            let f = format!("obstacles[{k}]");
            obstacles.push(match o {
                RawObstacle::Box { min, max, velocity } => {
                    let (lo, hi) = (c.vec3(&format!("{f}.min"), *min)?, c.vec3(&format!("{f}.max"), *max)?);
                    for ax in 0..3 {
                        if lo[ax] >= hi[ax] {
                            return Err(c.err(
                                format!("{f}.max[{ax}]"),
                                format!("must exceed min[{ax}] = {}, got {}", lo[ax], hi[ax]),
                            ));
                        }
                    }
                    Obstacle::Box { min: lo, max: hi, velocity: c.vec3(&format!("{f}.velocity"), *velocity)? }
                }
                RawObstacle::Polytope { vertices, velocity } => {
                    if vertices.len() < 4 {
                        return Err(c.err(
                            format!("{f}.vertices"),
                            format!("a 3-D polytope needs at least 4 vertices, got {}", vertices.len()),
                        ));
                    }
                    let vs = c.vec3s(&format!("{f}.vertices"), vertices)?;
                    if VPolytope::new(vs.clone()).facets().is_err() {
                        return Err(c.err(format!("{f}.vertices"), "are coplanar: the polytope has no interior"));
                    }
                    Obstacle::Polytope { vertices: vs, velocity: c.vec3(&format!("{f}.velocity"), *velocity)? }
                }
                RawObstacle::Points { points } => {
                    if points.is_empty() {
                        return Err(c.err(format!("{f}.points"), "must not be empty"));
                    }
                    let ps = c.vec3s(&format!("{f}.points"), points)?;
                    Obstacle::Points { points: ps }
                }
            });
        }
        Ok(obstacles)
    }

    /// `[world]`: bounds with min < max that hold the leader's start, the targets and the agents.
    fn world_table(
        &self,
        w: Option<&RawWorld>,
        leader_start: &Vec3,
        targets: &[Vec3],
        agents: &[AgentSpec],
    ) -> Result<Option<WorldBounds>, ScenarioError> {
        let c = self;
        let world = match w {
            None => None,
            Some(w) => {
                let (lo, hi) = (c.vec3("world.min", w.min)?, c.vec3("world.max", w.max)?);
                for ax in 0..3 {
                    if lo[ax] >= hi[ax] {
                        return Err(c.err(
                            format!("world.max[{ax}]"),
                            format!("must exceed min[{ax}] = {}, got {}", lo[ax], hi[ax]),
                        ));
                    }
                }
                let inside = |p: &Vec3| (0..3).all(|k| p[k] >= lo[k] && p[k] <= hi[k]);
                let outside = |field: String, p: &Vec3| {
                    c.err(
                        field,
                        format!(
                            "{} must lie inside the world bounds min {} .. max {}",
                            point(p),
                            point(&lo),
                            point(&hi)
                        ),
                    )
                };
                if !inside(leader_start) {
                    return Err(outside("leader.start".into(), leader_start));
                }
                for (k, tp) in targets.iter().enumerate() {
                    if !inside(tp) {
                        return Err(outside(format!("targets.points[{k}]"), tp));
                    }
                }
                for (k, a) in agents.iter().enumerate() {
                    if !inside(&a.initial.p) {
                        return Err(outside(format!("agents[{k}].position"), &a.initial.p));
                    }
                }
                Some(WorldBounds { min: lo, max: hi })
            }
        };
        Ok(world)
    }

    pub(super) fn err(&self, field: impl Into<String>, message: impl Into<String>) -> ScenarioError {
        ScenarioError::Invalid { path: self.path.to_path_buf(), field: field.into(), message: message.into() }
    }
    fn finite(&self, field: &str, v: f64) -> Result<f64, ScenarioError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(field, format!("must be a finite number, got {v}")))
        }
    }
    fn positive(&self, field: &str, v: f64) -> Result<f64, ScenarioError> {
        self.finite(field, v)?;
        if v > 0.0 {
            Ok(v)
        } else {
            Err(self.err(field, format!("must be > 0, got {v}")))
        }
    }
    fn vec3(&self, field: &str, v: [f64; 3]) -> Result<Vec3, ScenarioError> {
        for (k, c) in v.iter().enumerate() {
            if !c.is_finite() {
                return Err(self.err(format!("{field}[{k}]"), format!("must be a finite number, got {c}")));
            }
            if c.abs() > COORD_MAX {
                return Err(self
                    .err(format!("{field}[{k}]"), format!("must be within ±{} (1000 km), got {c:e}", num(COORD_MAX))));
            }
        }
        Ok(Vec3::new(v[0], v[1], v[2]))
    }
    /// A list of vectors, each checked as `{field}[k]`.
    fn vec3s(&self, field: &str, vs: &[[f64; 3]]) -> Result<Vec<Vec3>, ScenarioError> {
        vs.iter().enumerate().map(|(k, v)| self.vec3(&format!("{field}[{k}]"), *v)).collect()
    }
}

impl Scenario {
    pub(super) fn validate(raw: RawScenario, c: &Ctx<'_>) -> Result<Self, ScenarioError> {
        c.name("name", &raw.name)?;
        if raw.description.len() > 1 << 16 {
            return Err(c.err("description", format!("is {} bytes long; at most 65536", raw.description.len())));
        }
        // Vehicle and leader limits.
        let VehicleTable { vehicle_radius, limits, field_of_view, sees_team, leader_limits, leader_start } =
            c.vehicle_table(&raw.vehicle, &raw.leader)?;

        // Agents.
        let agents = c.agents_table(&raw.agents, &limits, vehicle_radius)?;
        let n = agents.len();

        // Graph.
        let graph = c.graph_table(&raw.graph, &agents)?;
        let graph_err = |e| c.graph_err(e);

        // Formations.
        let formations = c.formations_table(&raw.formations, n, vehicle_radius)?;

        // Targets.
        let t = &raw.targets;
        if t.points.is_empty() {
            return Err(c.err("targets.points", "at least one target is required"));
        }
        let targets = c.vec3s("targets.points", &t.points)?;
        let reach_radius = c.positive("targets.reach_radius", t.reach_radius)?;
        let team_tolerance =
            c.positive("targets.team_tolerance", t.team_tolerance.unwrap_or(crate::arrival::DEFAULT_TEAM_TOLERANCE))?;

        // Control.
        let ctl = &raw.control;
        let epsilon = c.positive("control.epsilon", ctl.epsilon)?;
        let mu = c.positive("control.mu", ctl.mu)?;
        graph.check_mu(mu).map_err(graph_err)?;
        let formation = match formations.iter().position(|f| f.name == ctl.formation) {
            Some(k) => FormationId(k as u32),
            None => {
                let names: Vec<&str> = formations.iter().map(|f| f.name.as_str()).collect();
                return Err(c.err(
                    "control.formation",
                    format!("unknown formation {:?}; templates are {names:?}", ctl.formation),
                ));
            }
        };
        let sign = match ctl.boundary_layer {
            None => SignMode::Exact,
            Some(w) => SignMode::BoundaryLayer { width: c.positive("control.boundary_layer", w)? },
        };
        let gain = ConsensusGain::triple_integrator(epsilon)
            .map_err(|e: RiccatiError| c.err("control.epsilon", e.to_string()))?;

        // Timing.
        let tm = &raw.timing;
        let timing = Timing {
            control_rate: c.positive("timing.control_rate", tm.control_rate)?,
            planner_rate: c.positive("timing.planner_rate", tm.planner_rate)?,
            prediction_rate: c.positive("timing.prediction_rate", tm.prediction_rate)?,
            dt1: c.positive("timing.dt1", tm.dt1)?,
            dt2: c.positive("timing.dt2", tm.dt2)?,
            dt3: c.positive("timing.dt3", tm.dt3)?,
            link_delay: tm.link_delay,
        };
        if !(timing.link_delay.is_finite() && (0.0..=60.0).contains(&timing.link_delay)) {
            return Err(c.err("timing.link_delay", format!("must be in [0, 60] s, got {}", timing.link_delay)));
        }
        if timing.dt3 <= timing.dt2 {
            return Err(c.err(
                "timing.dt3",
                format!(
                    "the horizon must exceed the motion part (Remark 1): dt3 = {} <= dt2 = {}",
                    timing.dt3, timing.dt2
                ),
            ));
        }
        let cycle = 1.0 / timing.planner_rate;
        if ((timing.dt1 + timing.dt2) - cycle).abs() > 1e-9 * cycle {
            return Err(c.err(
                "timing.dt2",
                format!("one cycle is dt1 + dt2 = {} s but 1 / planner_rate = {cycle} s", timing.dt1 + timing.dt2),
            ));
        }
        if timing.prediction_rate > timing.planner_rate {
            return Err(c.err(
                "timing.prediction_rate",
                format!(
                    "formations are predicted at most once per cycle: {} Hz > planner_rate {} Hz",
                    timing.prediction_rate, timing.planner_rate
                ),
            ));
        }
        let stale_after = match ctl.stale_after {
            Some(s) => c.positive("control.stale_after", s)?,
            // Ten control periods (50 ms at 200 Hz): eq. (12) extrapolates a report by its age
            // with the jerk it carries, which holds for a few periods, not for the 100 ms of a slow
            // link — on a dense graph (16 agents, up to 8 neighbours) the law then oscillates and
            // diverges. Left out, a late neighbour leaves the agent tracking the leader alone.
            None => (10.0 / timing.control_rate).min(2.0 * cycle),
        };

        // Simulation.
        let s = &raw.simulation;
        let dt = c.positive("simulation.dt", s.dt)?;
        let duration = c.positive("simulation.duration", s.duration)?;
        let control_period = 1.0 / timing.control_rate;
        let ratio = control_period / dt;
        if ratio < 1.0 - 1e-9 || (ratio - ratio.round()).abs() > 1e-6 {
            return Err(c.err(
                "simulation.dt",
                format!("must divide the control period 1/control_rate = {control_period} s, got {dt}"),
            ));
        }
        let planner_ratio = cycle / control_period;
        if (planner_ratio - planner_ratio.round()).abs() > 1e-6 {
            return Err(c.err(
                "timing.planner_rate",
                format!("the cycle {cycle} s must be a whole number of control periods ({control_period} s)"),
            ));
        }
        let record_rate = match s.record_rate {
            Some(r) => c.positive("simulation.record_rate", r)?,
            None => timing.control_rate.min(50.0),
        };
        let rec_ratio = timing.control_rate / record_rate;
        if record_rate > timing.control_rate || (rec_ratio - rec_ratio.round()).abs() > 1e-6 {
            return Err(c.err(
                "simulation.record_rate",
                format!("must divide control_rate {} Hz, got {record_rate}", timing.control_rate),
            ));
        }
        if duration / control_period > 1e8 {
            return Err(c.err("simulation.duration", format!("{duration} s is more than 1e8 control periods")));
        }

        // Obstacles, and what must start clear of them.
        let obstacles = c.obstacles_table(&raw.obstacles)?;
        c.start_clear(&StartClear {
            obstacles: &obstacles,
            agents: &agents,
            targets: &targets,
            formation: &formations[formation.0 as usize],
            formation_index: formation.0 as usize,
            leader_start,
            radius: vehicle_radius,
        })?;

        // World bounds and regions.
        let world = c.world_table(raw.world.as_ref(), &leader_start, &targets, &agents)?;
        let regions = match &raw.regions {
            None => None,
            Some(r) => {
                let Some(w) = world else {
                    return Err(c.err("regions", "needs a [world] table with the bounds min, max"));
                };
                let Some(fov) = field_of_view else {
                    return Err(c.err("regions", "needs vehicle.field_of_view (the sensing radius, m)"));
                };
                let diag = (w.max - w.min).norm();
                if fov > 100.0 * diag {
                    return Err(c.err(
                        "vehicle.field_of_view",
                        format!("{fov} m is more than 100x the world's diagonal ({diag:.3} m)"),
                    ));
                }
                if fov <= vehicle_radius {
                    return Err(c.err(
                        "vehicle.field_of_view",
                        format!("{fov} m must exceed the vehicle radius {vehicle_radius} m"),
                    ));
                }
                let space = match r.space.as_deref() {
                    None | Some("space") => RegionSpace::Space,
                    Some("position_time") => RegionSpace::PositionTime { tau: timing.dt3 },
                    Some(other) => {
                        return Err(
                            c.err("regions.space", format!("must be \"space\" or \"position_time\", got \"{other}\""))
                        )
                    }
                };
                // Default rounds: the largest hop distance within any connected part.
                let diameter =
                    (0..n).flat_map(|i| graph.hops_from(AgentId::from_index(i))).flatten().max().unwrap_or(0) as u32;
                let rounds = match r.rounds {
                    Some(k) if k > 1000 => {
                        return Err(c.err("regions.rounds", format!("at most 1000, got {k}")));
                    }
                    Some(k) => k,
                    None => diameter,
                };
                let plot_at = r.plot_at.clone().unwrap_or_else(|| vec![0.0, duration / 2.0]);
                for (k, t) in plot_at.iter().enumerate() {
                    if !t.is_finite() || *t < 0.0 || *t > duration {
                        return Err(
                            c.err(format!("regions.plot_at[{k}]"), format!("must be in [0, {duration}] s, got {t}"))
                        );
                    }
                }
                Some(RegionsConfig { space, rounds, seed_ahead: r.seed_ahead.unwrap_or(true), plot_at })
            }
        };
        let mut regions = regions;
        let defaults = PlannerDefaults::default();
        let planning_clearance = match raw.planner.as_ref().and_then(|p| p.clearance) {
            Some(v) if !(v.is_finite() && (0.0..=1.0).contains(&v)) => {
                return Err(c.err("planner.clearance", format!("must be in [0, 1] m, got {v}")))
            }
            v => v.unwrap_or(defaults.clearance),
        };
        let cycle = match &raw.planner {
            None => None,
            Some(pl) => match pl.leader.as_deref() {
                None | Some("mpc") => {
                    let Some(rc) = regions.as_mut() else {
                        return Err(
                            c.err("planner", "the MPC cycle needs a [regions] table (it plans inside the regions)")
                        );
                    };
                    let period = 1.0 / timing.planner_rate;
                    let h = 1.0 / timing.control_rate;
                    let per_epoch = period / h;
                    if (per_epoch - per_epoch.round()).abs() > 1e-6 {
                        return Err(c.err(
                            "timing.planner_rate",
                            format!("the control rate ({} Hz) must be a multiple of it", timing.control_rate),
                        ));
                    }
                    let commit = (timing.dt1 / h).round() as u32;
                    let diameter =
                        (0..n).flat_map(|i| graph.hops_from(AgentId::from_index(i))).flatten().max().unwrap_or(0)
                            as u32;
                    let q = timing.round_steps();
                    let hops = rc.rounds + diameter;
                    if commit < hops * q || commit as f64 >= per_epoch {
                        let most = timing.largest_link_delay(commit, hops).filter(|_| (commit as f64) < per_epoch);
                        let hint = match most {
                            Some(d) if timing.link_delay > 0.0 => {
                                format!("; this dt1 holds a link delay of at most {d} s (timing.link_delay)")
                            }
                            _ => String::new(),
                        };
                        return Err(c.err(
                            "timing.dt1",
                            format!(
                                "the communication part must hold {} rounds of Algorithm 1 and {diameter} of agreement \
                                 ({} control steps of {h} s, {q} per round at timing.link_delay = {} s) within one \
                                 cycle of {period} s, got {} s{hint}",
                                rc.rounds,
                                hops * q,
                                timing.link_delay,
                                timing.dt1
                            ),
                        ));
                    }
                    let steps = pl.steps.unwrap_or(defaults.steps);
                    // The leader's plans start Δt1 into the epoch and span Δt3; switching plans
                    // span `steps` half-cycles from the commit instant.
                    if let RegionSpace::PositionTime { tau } = &mut rc.space {
                        *tau = timing.dt1 + timing.dt3.max(steps as f64 * period / 2.0);
                    }
                    if !(2..=200).contains(&steps) {
                        return Err(c.err("planner.steps", format!("must be in 2..=200, got {steps}")));
                    }
                    let margin = match pl.margin {
                        Some(m) if !(m.is_finite() && m >= 0.0) => {
                            return Err(c.err("planner.margin", format!("must be >= 0 m, got {m}")))
                        }
                        m => m.unwrap_or(defaults.margin),
                    };
                    let fit_margin = match pl.fit_margin {
                        Some(m) if !(m.is_finite() && m >= 0.0) => {
                            return Err(c.err("planner.fit_margin", format!("must be >= 0 m, got {m}")))
                        }
                        m => m.unwrap_or(defaults.fit_margin),
                    };
                    let ts = pl.target_set.unwrap_or(defaults.target_set);
                    for (k, v) in ts.iter().enumerate() {
                        c.positive(&format!("planner.target_set[{k}]"), *v)?;
                    }
                    let window =
                        c.positive("planner.deadlock_window", pl.deadlock_window.unwrap_or(defaults.deadlock_window))?;
                    let leader_mpc = MpcSettings { steps, horizon: timing.dt3, ..MpcSettings::default() };
                    let mut switch = SwitchSettings::default();
                    // Pieces of half a cycle: every re-plan starts on the previous plan's grid
                    // (the corridors' recursive feasibility needs it), every piece is a whole
                    // number of control periods (so the plant flies the plan exactly), and
                    // neighbours in a line moving along it stay apart over a piece.
                    let half = per_epoch.round() / 2.0;
                    if (half - half.round()).abs() > 1e-9 {
                        return Err(c.err(
                            "timing.control_rate",
                            format!(
                                "the switching planner's pieces are half a cycle: the control rate must be \
                                 an even multiple of the planner rate, got {} and {} Hz",
                                timing.control_rate, timing.planner_rate
                            ),
                        ));
                    }
                    switch.mpc.steps = steps;
                    switch.mpc.horizon = steps as f64 * period / 2.0;
                    Some(CycleParams {
                        leader_mpc,
                        switch,
                        target_set: TargetSet { radius: ts[0], speed: ts[1], accel: ts[2] },
                        radius: vehicle_radius,
                        margin,
                        fit_margin,
                        commit_steps: commit,
                        control_period: h,
                        prediction_every: (timing.planner_rate / timing.prediction_rate).round().max(1.0) as u64,
                        hysteresis: pl.hysteresis.unwrap_or(defaults.hysteresis).max(1),
                        assign_slots: pl.assign_slots.unwrap_or(defaults.assign_slots),
                        deadlock: DeadlockMonitor::new(window, window, 1.0),
                        route: pl.route.unwrap_or(defaults.route).then(|| RouteSettings {
                            // Routes keep off the walls by the planning margin and 5 cm more
                            // than the regions do, so that the way to the guide point lies
                            // inside the agent's own region.
                            inflate: vehicle_radius + planning_clearance + margin + 0.05,
                            // Room for two vehicles side by side: goal-seeking agents meet.
                            preferred_half_width: vehicle_radius + margin,
                            ..RouteSettings::default()
                        }),
                        reform_after_bottleneck: pl.reform_after_bottleneck.unwrap_or(defaults.reform_after_bottleneck),
                        passage_order: pl.passage_order.unwrap_or(defaults.passage_order),
                        give_way: pl.give_way.unwrap_or(defaults.give_way),
                        baseline: match pl.baseline.as_deref() {
                            None | Some("framework") => Baseline::Framework,
                            Some("consensus") => Baseline::ConsensusOnly,
                            Some("mpc") => Baseline::MpcOnly,
                            Some(other) => {
                                return Err(c.err(
                                    "planner.baseline",
                                    format!("must be \"framework\", \"consensus\" or \"mpc\", got \"{other}\""),
                                ))
                            }
                        },
                    })
                }
                Some("straight") => None,
                Some(other) => {
                    return Err(c.err("planner.leader", format!("must be \"mpc\" or \"straight\", got \"{other}\"")))
                }
            },
        };
        let faults = raw.faults.unwrap_or_default();
        faults.validate(agents.len()).map_err(|(field, message)| c.err(field, message))?;

        Ok(Self {
            name: raw.name,
            description: raw.description,
            vehicle_radius,
            field_of_view,
            sees_team,
            limits,
            leader_limits,
            leader_start,
            agents,
            graph,
            formations,
            formation,
            targets,
            reach_radius,
            team_tolerance,
            epsilon,
            mu,
            sign,
            stale_after,
            gain,
            timing,
            dt,
            duration,
            seed: s.seed,
            record_rate,
            obstacles,
            world,
            regions,
            cycle,
            faults,
            planning_clearance: if cycle.is_some() { planning_clearance } else { 0.0 },
        })
    }
}
