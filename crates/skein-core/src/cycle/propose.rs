//! An agent's own proposal of a cycle (Sect. 3.2, steps 3–4): the leader MPC from x₀(t_k + Δt1)
//! inside the common region C, the formation verdict of the plan, and the formation-fit policy
//! that chooses which template's footprint the plan is made in. A pure function of the agent's
//! data; the solver caches are a workspace (they change no solution beyond rounding).

use crate::agent::{footprint, CommonSnapshot, HeldRegion};
use crate::dynamics::{Limits, State, Vec3};
use crate::formation::{FormationId, FormationTemplate};
use crate::graph::{AgentId, AgentSet};
use crate::message::{Candidate, Proposal, Verdict};
use crate::planner::leader::{braking, plan_leader_cached, LeaderProblem, MpcCache, PlanStatus};
use crate::trajectory::Trajectory;

use super::{path_message, verdict, CycleParams};

/// What an agent proposes from: the epoch, the agreed instant, its region and its leader copy.
#[derive(Debug, Clone, Copy)]
pub struct ProposeInput<'a> {
    /// The epoch.
    pub epoch: u64,
    /// The commit instant t_k + Δt1, where the plan starts, s.
    pub t_commit: f64,
    /// The proposing agent.
    pub me: AgentId,
    /// The common region of the epoch.
    pub region: &'a CommonSnapshot,
    /// The leader copy's state at `t_commit`.
    pub x0: State,
    /// The leader's current target, m.
    pub target: Vec3,
    /// The leader's limits (eq. 15).
    pub limits: Limits,
    /// The templates.
    pub formations: &'a [FormationTemplate],
    /// The formation flown.
    pub current: FormationId,
    /// The cycle's settings.
    pub params: &'a CycleParams,
    /// Whether the region covers every agent counted on.
    pub complete: bool,
    /// The templates that fit the passages on the leader's route ahead (bit per template;
    /// all set without a route): a template whose bit is clear does not keep up, so the team
    /// changes to one that fits before it reaches a passage it cannot see yet.
    pub ahead: u32,
}

/// The proposal, and why the leader brakes if no plan was found.
#[derive(Debug, Clone, PartialEq)]
pub struct Proposed {
    /// The proposal to flood.
    pub proposal: Proposal,
    /// `Some(reason)`: no MPC plan at all; the candidate is the leader's braking trajectory.
    pub braking: Option<String>,
}

/// The proposal of an agent with no leader plan to offer (switching, goal seeking, or a
/// restarted agent whose leader copy is not the team's): an empty candidate that never beats a
/// real one, with the agent's `ready` flag (inside its set T_i) and the reference point `c` (m).
pub fn abstain(
    epoch: u64,
    t_commit: f64,
    me: AgentId,
    c: Vec3,
    ready: bool,
    templates: usize,
    complete: bool,
) -> Proposal {
    Proposal {
        candidate: Candidate {
            epoch,
            next: epoch + 1,
            pace: 1,
            cost: 0.0,
            origin: me,
            t0: t_commit,
            start: State::at_rest(c),
            step: 1.0,
            jerks: Vec::new(),
        },
        verdict: Verdict { along: 0, at: vec![None; templates] },
        ready,
        heard: AgentSet::only(me),
        complete,
        members: AgentSet::only(me),
        route: Vec::new(),
        stage: None,
        passages: Vec::new(),
        jams: Vec::new(),
        switch: None,
        planned: AgentSet::default(),
    }
}

/// The agent's proposal in formation flight (module docs). `caches` holds one solver per
/// template and one for the leader alone; it is resized when the template count changes.
pub fn propose(input: &ProposeInput<'_>, caches: &mut Vec<MpcCache>) -> Proposed {
    let ProposeInput {
        epoch,
        t_commit,
        me,
        region: snap,
        x0,
        target,
        limits,
        formations,
        current: cur,
        params: p,
        complete,
        ahead,
    } = *input;
    let prediction = epoch.is_multiple_of(p.prediction_every.max(1));
    let m = formations.len();
    if caches.len() != m + 1 {
        *caches = (0..=m).map(|_| MpcCache::default()).collect();
    }
    // One leader MPC inside a region (the common one, or a formation's footprint in it).
    let solve = |region: &HeldRegion, cache: &mut MpcCache| {
        let problem =
            LeaderProblem { t0: t_commit, start: x0, target, limits, region: region.for_plan(t_commit - snap.t0) };
        let plan = plan_leader_cached(&problem, &p.leader_mpc, cache);
        match (&plan.status, plan.trajectory) {
            (PlanStatus::Solved, Some(tr)) => Ok((tr, plan.cost)),
            (status, _) => Err(format!("{status:?}")),
        }
    };
    // The leader alone (step 3 of the paper: its own volume only) — the progress a formation is
    // measured against.
    let reference = solve(&snap.region, &mut caches[m]);
    let d0 = (x0.p - target).norm();
    let d_ref = reference.as_ref().map_or(d0, |(tr, _)| (tr.final_state().p - target).norm());
    // A formation keeps up when its footprint plan makes at least half the leader's progress
    // towards the target (less 5 cm), so a corridor it cannot enter shows — or a quarter of what
    // the leader could do in free space: a large formation is held back by the edge of what its
    // rear agents see, which the leader alone is not, and that is no reason to give it up.
    let free_progress = 0.25 * limits.v_max * p.leader_mpc.horizon;
    let keeps_up = |tr: &Trajectory| {
        let gained = d0 - (tr.final_state().p - target).norm();
        gained >= 0.5 * (d0 - d_ref) - 0.05 || gained >= free_progress.min(0.5 * d0)
    };
    let by_priority = {
        let mut o: Vec<FormationId> = (0..m as u32).map(FormationId).collect();
        o.sort_by(|a, b| formations[b.0 as usize].priority.cmp(&formations[a.0 as usize].priority).then(a.cmp(b)));
        o
    };
    let mut order = vec![cur];
    let cur_pri = formations[cur.0 as usize].priority;
    if prediction {
        order.extend(by_priority.iter().copied().filter(|f| formations[f.0 as usize].priority > cur_pri));
    }
    let mut along = 0u32;
    let mut at = vec![None; m];
    let mut chosen: Option<(Trajectory, f64)> = None;
    let mut k = 0;
    while k < order.len() {
        let f = order[k];
        k += 1;
        let fp = footprint(&snap.region, &formations[f.0 as usize].offsets, p.fit_margin);
        // Another template that does not fit where the leader is may fit where the leader alone
        // would be at the end of the horizon: the paper's own test, c(t0 + Δt3).
        let end = reference.as_ref().ok().map(|(tr, _)| tr.final_state().p);
        if f != cur && !fp.contains(&x0.p, 0.0) {
            if let Some(e) = end.filter(|e| ahead & (1 << f.0) != 0 && fp.contains(e, 0.0)) {
                at[f.0 as usize] = Some(e);
                along |= 1 << f.0;
            }
        } else if fp.contains(&x0.p, 0.0) {
            at[f.0 as usize] = Some(x0.p);
            if let Ok((tr, cost)) = solve(&fp, &mut caches[f.0 as usize]) {
                if keeps_up(&tr) && ahead & (1 << f.0) != 0 {
                    along |= 1 << f.0;
                    if f == cur {
                        chosen = Some((tr, cost));
                    }
                }
            }
        }
        if along & (1 << cur.0) == 0 && along != 0 {
            break;
        }
        // The current formation does not keep up: look for the best one that does.
        if k == order.len() && along == 0 {
            let more: Vec<FormationId> = by_priority.iter().copied().filter(|g| !order.contains(g)).collect();
            order.extend(more);
        }
    }
    let mut braking_reason = None;
    let (traj, cost) = match (chosen, reference) {
        (Some(c), _) => c,
        (None, Ok(r)) => r,
        (None, Err(reason)) => {
            // No plan at all: the leader brakes. The formation is kept if it fits along the
            // braking path (checked in continuous time on the Bézier control points).
            braking_reason = Some(reason);
            let tr = braking(t_commit, &x0, &limits, &p.leader_mpc).0;
            let v = verdict(&tr, &snap.region.view(snap.t0), formations, p.fit_margin);
            along |= v.along & (1 << cur.0);
            (tr, f64::INFINITY)
        }
    };
    let mut candidate = path_message(epoch, me, &traj).unwrap_or(Candidate {
        epoch,
        next: epoch + 1,
        pace: 1,
        cost,
        origin: me,
        t0: t_commit,
        start: x0,
        step: 1.0,
        jerks: Vec::new(),
    });
    candidate.cost = cost;
    let proposal = Proposal {
        candidate,
        verdict: Verdict { along, at },
        ready: false,
        heard: AgentSet::only(me),
        complete,
        members: AgentSet::only(me),
        route: Vec::new(),
        stage: None,
        passages: Vec::new(),
        jams: Vec::new(),
        switch: None,
        planned: AgentSet::default(),
    };
    Proposed { proposal, braking: braking_reason }
}
