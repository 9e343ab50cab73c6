//! The commit rule of step 5 (Sect. 3.2) at t_k + Δt1, under faults (docs/network.md): what an
//! agent does with the epoch's agreement. A pure function; the agent then carries it out.
//!
//! | flying | agreement | result |
//! |---|---|---|
//! | formation | none (no region this epoch) | [`Step5::NoAgreement`]: brake the leader, keep |
//! | formation | view incomplete, or an alarm in this epoch | [`Step5::Hold`]: no new decision |
//! | formation | complete | [`Step5::Decided`] by [`super::decide`] (or the baseline); keep with an agent heard whose slot the verdict left out: goal seeking |
//! | switching | complete and everyone in T_i | [`Step5::Complete`] |
//! | switching | otherwise | [`Step5::Continue`] |

use serde::{Deserialize, Serialize};

use crate::formation::{FormationId, FormationSelector, FormationTemplate};
use crate::message::{Proposal, Verdict};

use super::{decide, Baseline, Decision};

/// What a commit did, as written to events.jsonl (`cycle_decision.decision`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Commit {
    /// Formation kept, the agreed leader plan adopted.
    Keep,
    /// A switch of formation started.
    Switch,
    /// Goal seeking started.
    GoalSeek,
    /// The switch goes on: the agent planned its next path.
    Continue,
    /// Goal seeking goes on to the agreed stage past the bottleneck, where it ends in a formation.
    Stage,
    /// The switch is complete: formation flight resumes.
    Complete,
    /// Incomplete view (lost or late messages) or an alarm: no new decision.
    Hold,
    /// A restarted agent rejoined the team's switch.
    Rejoin,
    /// A restarted agent waits for the team's next switch.
    Wait,
    /// Joined the switch or goal seeking the others fly (agent/fallback.rs).
    Join,
    /// Decentralised fallback: goal seeking on its own after held commits (agent/fallback.rs).
    Fallback,
}

impl Commit {
    /// The name written to events.jsonl.
    pub fn as_str(&self) -> &'static str {
        match self {
            Commit::Keep => "keep",
            Commit::Switch => "switch",
            Commit::GoalSeek => "goal_seek",
            Commit::Continue => "continue",
            Commit::Stage => "stage",
            Commit::Complete => "complete",
            Commit::Hold => "hold",
            Commit::Rejoin => "rejoin",
            Commit::Wait => "wait",
            Commit::Join => "join",
            Commit::Fallback => "fallback",
        }
    }
}

impl std::fmt::Display for Commit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// What the agent knows at the commit.
#[derive(Debug, Clone, Copy)]
pub struct CommitView<'a> {
    /// The epoch's agreement, if one was made.
    pub agreed: Option<&'a Proposal>,
    /// Whether the agreement is complete: every agent counted on heard, every region complete.
    pub view_ok: bool,
    /// Whether the agreed plan does not start at this agent's copy of the leader (an alarm braked
    /// the copies after some proposals were made): no new decision on it.
    pub alarmed: bool,
    /// Whether the verdict fitted the slot of every agent the agreement heard: everyone heard
    /// is one of the members the plan's author counted on ([`Proposal::members`]; with a member
    /// down, the team flies on in formation without its slot).
    pub slots_covered: bool,
}

/// The rule's outcome (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Step5 {
    /// No agreement this epoch.
    NoAgreement,
    /// No new decision.
    Hold,
    /// The team's decision.
    Decided(Decision),
    /// Every agent is in its set T_i.
    Complete,
    /// The switch goes on.
    Continue,
}

/// The decision of the framework or of a baseline on a verdict.
pub fn baseline_decision(
    baseline: Baseline,
    templates: &[FormationTemplate],
    current: FormationId,
    v: &Verdict,
    prediction: bool,
    selector: &mut FormationSelector,
) -> Decision {
    match baseline {
        Baseline::Framework => decide(templates, current, v, prediction, selector),
        Baseline::ConsensusOnly => Decision::Keep,
        Baseline::MpcOnly => Decision::GoalSeek,
    }
}

/// The commit rule (module docs). `switching`: the agent is switching or goal seeking.
/// `selector` is updated only when a decision is made at a prediction epoch.
pub fn commit_rule(
    switching: bool,
    view: CommitView<'_>,
    baseline: Baseline,
    templates: &[FormationTemplate],
    current: FormationId,
    prediction: bool,
    selector: &mut FormationSelector,
) -> Step5 {
    if switching {
        return if view.view_ok && view.agreed.is_some_and(|p| p.ready) { Step5::Complete } else { Step5::Continue };
    }
    let Some(p) = view.agreed else { return Step5::NoAgreement };
    if !view.view_ok || view.alarmed {
        return Step5::Hold;
    }
    // The consensus law does not avoid the others: it flies a formation only when the verdict
    // fitted every vehicle that flies it. A down member's vehicle stands in a box the regions
    // keep out, so the others may fly on without its slot; but an agent heard whose slot the
    // verdict left out (its author counted it lost) would fly to a slot nobody checked: the team
    // goal-seeks with the planners, which keep clear of everyone.
    Step5::Decided(match baseline_decision(baseline, templates, current, &p.verdict, prediction, selector) {
        Decision::Keep if baseline == Baseline::Framework && !view.slots_covered => Decision::GoalSeek,
        d => d,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dynamics::{State, Vec3};
    use crate::graph::{AgentId, AgentSet};
    use crate::message::Candidate;

    fn templates() -> Vec<FormationTemplate> {
        vec![FormationTemplate::grid("square", 2, 4, 0.8), FormationTemplate::line("line", 1, 4, 0.4)]
    }

    fn agreed(along: u32, ready: bool) -> Proposal {
        let c = Vec3::new(1.0, 0.0, 1.0);
        Proposal {
            candidate: Candidate {
                epoch: 1,
                next: 2,
                pace: 1,
                cost: 1.0,
                origin: AgentId(1),
                t0: 0.0,
                start: State::at_rest(Vec3::zeros()),
                step: 0.1,
                jerks: vec![Vec3::zeros()],
            },
            verdict: Verdict { along, at: vec![Some(c), Some(c)] },
            ready,
            heard: AgentSet::only(AgentId(1)),
            complete: true,
            members: AgentSet::only(AgentId(1)),
            route: Vec::new(),
            stage: None,
            passages: Vec::new(),
            jams: Vec::new(),
            switch: None,
            planned: AgentSet::default(),
        }
    }

    fn rule(switching: bool, view: CommitView<'_>, baseline: Baseline) -> Step5 {
        let mut sel = FormationSelector::new(2);
        commit_rule(switching, view, baseline, &templates(), FormationId(0), false, &mut sel)
    }

    fn view(p: Option<&Proposal>, ok: bool, alarmed: bool, whole: bool) -> CommitView<'_> {
        CommitView { agreed: p, view_ok: ok, alarmed, slots_covered: whole }
    }

    #[test]
    fn formation_flight_rows() {
        let p = agreed(0b01, false);
        assert_eq!(rule(false, view(None, true, false, true), Baseline::Framework), Step5::NoAgreement);
        assert_eq!(rule(false, view(Some(&p), false, false, true), Baseline::Framework), Step5::Hold);
        assert_eq!(rule(false, view(Some(&p), true, true, true), Baseline::Framework), Step5::Hold, "alarm");
        assert_eq!(rule(false, view(Some(&p), true, false, true), Baseline::Framework), Step5::Decided(Decision::Keep));
        assert_eq!(
            rule(false, view(Some(&p), true, false, false), Baseline::Framework),
            Step5::Decided(Decision::GoalSeek),
            "someone heard outside the fitted slots: no consensus flight"
        );
        assert_eq!(
            rule(false, view(Some(&p), true, false, false), Baseline::ConsensusOnly),
            Step5::Decided(Decision::Keep),
            "the baseline never switches"
        );
        assert_eq!(
            rule(false, view(Some(&p), true, false, true), Baseline::MpcOnly),
            Step5::Decided(Decision::GoalSeek)
        );
    }

    #[test]
    fn switching_rows() {
        let ready = agreed(0, true);
        let not_ready = agreed(0, false);
        assert_eq!(rule(true, view(Some(&ready), true, false, true), Baseline::Framework), Step5::Complete);
        assert_eq!(rule(true, view(Some(&ready), false, false, true), Baseline::Framework), Step5::Continue);
        assert_eq!(rule(true, view(Some(&not_ready), true, false, true), Baseline::Framework), Step5::Continue);
        assert_eq!(rule(true, view(None, true, false, true), Baseline::Framework), Step5::Continue);
    }

    #[test]
    fn commits_keep_their_json_names() {
        let all = [
            Commit::Keep,
            Commit::Switch,
            Commit::GoalSeek,
            Commit::Continue,
            Commit::Complete,
            Commit::Hold,
            Commit::Rejoin,
            Commit::Wait,
            Commit::Join,
            Commit::Fallback,
        ];
        for c in all {
            assert_eq!(serde_json::to_string(&c).unwrap(), format!("\"{c}\""));
        }
    }
}
