//! Where does Theorem 1 hold? For a grid of ε, fly the free-space team from random initial
//! states that satisfy the theorem's assumptions and record whether the law ever asked for more
//! than j_max (jerk guard), whether ‖v‖, ‖a‖ stayed within limits, and whether the formation
//! error decayed.
//!
//! `cargo run --release -p skein-sim --example epsilon_study -- [samples] [class] [eps,eps,...]`
//! class: `theorem` (‖v_i(0) − v_0(0)‖ ≤ δ_v, ‖a_i(0) − a_0(0)‖ ≤ δ_a, positions within 0.1 m of
//! the slots) or `switching` (the switching set T_i of eq. 14: 0.05 m, 0.02 m/s, 0.02 m/s²).

use std::path::Path;

use skein_sim::study::{random_case, InitialClass};
use skein_sim::{NullSink, Scenario};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let samples: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(40);
    let class = match args.get(2).map(String::as_str) {
        Some("switching") => InitialClass::Switching,
        _ => InitialClass::Theorem,
    };
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/free-space.toml");
    let base = Scenario::from_file(&root).expect("free-space scenario");
    println!("class {class:?}, {samples} samples per epsilon");
    println!(
        "{:>8} {:>8} {:>8} {:>10} {:>10} {:>10} {:>12}",
        "epsilon", "k3", "guarded", "max_v", "max_a", "max_lin", "final_err"
    );
    let grid: Vec<f64> = match args.get(3) {
        Some(list) => list.split(',').filter_map(|e| e.trim().parse().ok()).collect(),
        None => vec![1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 0.01, 0.05, 0.1, 0.2, 0.3, 0.5, 0.7, 1.0],
    };
    for &eps in &grid {
        let sc = base.with_epsilon(eps).expect("riccati");
        let mut guarded = 0;
        let (mut mv, mut ma, mut ml, mut fe) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for seed in 0..samples {
            let case = random_case(&sc, class, seed);
            let s = skein_sim::run(&case, &mut NullSink, |_, _| {});
            if s.jerk_guard_uses > 0 {
                guarded += 1;
            }
            mv = mv.max(s.max_speed_ratio);
            ma = ma.max(s.max_accel_ratio);
            ml = ml.max(skein_sim::study::initial_jerk_demand(&case).into_iter().fold(0.0, f64::max));
            fe = fe.max(s.final_formation_error);
        }
        println!("{eps:>8} {:>8.4} {guarded:>8} {mv:>10.4} {ma:>10.4} {ml:>10.4} {fe:>12.3e}", sc.gain.k[2]);
    }
}
