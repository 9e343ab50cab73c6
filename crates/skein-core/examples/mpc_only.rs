//! The leader MPC and the switching planner alone, without agents or the simulator: plan the
//! virtual leader through a box region towards a target, then two vehicles swapping places with
//! linear safe corridors, and check the limits in continuous time.
//!
//! `cargo run --release -p skein-core --example mpc_only`

use skein_core::geometry::HPolytope;
use skein_core::planner::leader::{plan_leader, LeaderProblem, MpcSettings, RegionRef};
use skein_core::planner::switching::{plan_switch, SwitchProblem, SwitchSettings};
use skein_core::trajectory::Trajectory;
use skein_core::{AgentId, Limits, State, Vec3};

fn main() {
    let region = HPolytope::<3>::from_box(&Vec3::new(0.0, 0.0, 0.5), &Vec3::new(6.0, 2.0, 1.5));
    let leader_limits = Limits { v_max: 1.0, a_max: 2.0, j_max: 4.0 };
    let problem = LeaderProblem {
        t0: 0.0,
        start: State::at_rest(Vec3::new(0.5, 1.0, 1.0)),
        target: Vec3::new(5.5, 1.0, 1.0),
        limits: leader_limits,
        region: RegionRef::Space(&region),
    };
    let t = std::time::Instant::now();
    let plan = plan_leader(&problem, &MpcSettings::default());
    let took = t.elapsed();
    let tr = plan.trajectory.as_ref().expect("a leader plan");
    let check = plan.check.expect("checked");
    println!(
        "leader: {:?} in {:.2} ms, cost {:.3}, end x = {:.3} m after {:.1} s; speed {:.3}, accel {:.3}, jerk {:.3} of the limits",
        plan.status,
        took.as_secs_f64() * 1e3,
        plan.cost,
        tr.final_state().p.x,
        tr.end_time() - tr.start_time(),
        check.speed_ratio,
        check.accel_ratio,
        check.jerk_ratio
    );

    // Two vehicles 1 m apart head for each other's place: each plans against the other's
    // previous plan and stays on its side of the plane between the two (Park & Kim's linear
    // safe corridors), so in one plan each stops at the plane, r + margin/2 from it.
    let limits = Limits { v_max: 2.0, a_max: 3.0, j_max: 5.0 };
    let a = State::at_rest(Vec3::new(2.0, 0.8, 1.0));
    let b = State::at_rest(Vec3::new(3.0, 1.2, 1.0));
    let (prev_a, prev_b) = (Trajectory::hold(0.0, a), Trajectory::hold(0.0, b));
    let mut settings = SwitchSettings::default();
    settings.mpc.horizon = 4.0;
    for (me, start, slot, mine, other) in [(1, a, b.p, &prev_a, (2, &prev_b)), (2, b, a.p, &prev_b, (1, &prev_a))] {
        let neighbours = [(AgentId(other.0), other.1)];
        let problem = SwitchProblem {
            me: AgentId(me),
            t0: 0.0,
            start,
            slot,
            limits,
            region: RegionRef::Space(&region),
            previous: mine,
            neighbours: &neighbours,
            radius: 0.1,
            margin: 0.02,
        };
        let (plan, separation) = plan_switch(&problem, &settings);
        let end = plan.trajectory.as_ref().map(|t| t.final_state().p);
        println!(
            "agent {me}: {:?}, ends at {:?} (its side of the plane; previous plans {separation:.3} m apart, agent {})",
            plan.status,
            end.map(|p| [p.x, p.y, p.z]),
            other.0
        );
    }
}
