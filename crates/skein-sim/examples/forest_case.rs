//! Prints one random forest case of `skein batch` as a scenario file, with a fixed team size:
//! `cargo run --release -p skein-sim --example forest_case -- 16 2026 0 > scenarios/forest16.toml`
//! (team size, batch seed, case index). This is how `scenarios/forest16.toml` was made.

use skein_sim::batch::{generate_sized, Family, Method};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let num = |i: usize, d: u64| args.get(i).and_then(|a| a.parse().ok()).unwrap_or(d);
    let (n, seed, index) = (num(0, 16) as usize, num(1, 2026), num(2, 0) as usize);
    let case = generate_sized(Family::Forest, seed, index, Method::Framework, 16, Some(n));
    print!("{}", case.toml);
}
