//! Prints one random case of `skein batch` as a scenario file, with a fixed team size:
//! `cargo run --release -p skein-sim --example forest_case -- 16 2026 0 > scenarios/forest16.toml`
//! (team size, batch seed, case index, and optionally the family, `forest` by default: e.g.
//! `-- 24 2026 0 large` for a 24-agent case of the `large` family). This is how
//! `scenarios/forest16.toml` was made. The family `free` prints the scale study's free-space
//! grid instead (`-- 256 0 0 free`; the seed and index do not matter there).

use skein_sim::batch::{generate_sized, Family, Method};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let num = |i: usize, d: u64| args.get(i).and_then(|a| a.parse().ok()).unwrap_or(d);
    let (n, seed, index) = (num(0, 16) as usize, num(1, 2026), num(2, 0) as usize);
    if args.get(3).is_some_and(|f| f == "free") {
        print!("{}", skein_sim::batch::free_space_grid(n.max(1), 40.0));
        return;
    }
    let family: Family = match args.get(3).map_or(Ok(Family::Forest), |f| f.parse()) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("forest_case: {e}");
            std::process::exit(2);
        }
    };
    let case = generate_sized(family, seed, index, Method::Framework, n.max(16), Some(n));
    print!("{}", case.toml);
}
