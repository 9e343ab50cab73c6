//! Bounded-time fuzzing (proptest, fixed seed so CI is reproducible) of everything a user
//! hands us: the region-scene parser, the region builder on random (also degenerate) scenes, and
//! the scenario parser on mutated TOML. Nothing may panic; every accepted scene must give
//! obstacle-free regions that keep their seed.

use std::path::Path;

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};
use skein_core::region::iris::IrisOptions;
use skein_sim::region_scene::{parse_scene, AnyScene, Scene};
use skein_sim::Scenario;

fn runner(cases: u32) -> TestRunner {
    TestRunner::new_with_rng(
        Config { cases, failure_persistence: None, ..Config::default() },
        TestRng::from_seed(RngAlgorithm::ChaCha, &[7; 32]),
    )
}

fn repo(p: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(p)
}

/// Byte-level mutations of a valid file: replace, delete or insert one of a few interesting
/// characters at random places.
fn mutations() -> impl Strategy<Value = Vec<(usize, u8, u8)>> {
    proptest::collection::vec((any::<usize>(), 0u8..3, prop::sample::select(b"-0.e9[]{},\":nN1 ".to_vec())), 1..6)
}

fn mutate(text: &str, muts: &[(usize, u8, u8)]) -> String {
    let mut b = text.as_bytes().to_vec();
    for &(pos, op, ch) in muts {
        let i = pos % (b.len() + 1);
        match op {
            0 if i < b.len() => b[i] = ch,
            1 if i < b.len() => {
                b.remove(i);
            }
            _ => b.insert(i, ch),
        }
    }
    String::from_utf8_lossy(&b).into_owned()
}

/// Grows every seed's region; returns how many were grown (errors such as a seed in an
/// obstacle are fine, panics are not).
fn check_scene<const D: usize>(s: &Scene<D>) -> usize {
    let opts = IrisOptions { max_iterations: 20, ..IrisOptions::default() };
    let mut grown = 0;
    for k in 0..s.seeds.len() {
        if let Ok(r) = s.grow(k, &opts) {
            let rep = s.report(k, &r);
            assert!(rep.seed_inside, "seed {k} lost");
            assert!(rep.max_overlap <= 1e-9, "overlap {}", rep.max_overlap);
            grown += 1;
        }
    }
    grown
}

#[test]
fn region_scene_parser_survives_mutations() {
    let text = std::fs::read_to_string(repo("scenarios/regions/box6_3d.json")).unwrap();
    let path = Path::new("fuzz.json");
    runner(400)
        .run(&mutations(), |m| {
            let t = mutate(&text, &m);
            match parse_scene(&t, path) {
                Ok(AnyScene::D3(s)) => _ = check_scene(&s),
                Ok(AnyScene::D4(s)) => _ = check_scene(&s),
                Err(e) => assert!(!e.to_string().is_empty()),
            }
            Ok(())
        })
        .unwrap();
}

/// Random scenes with boxes that may be inverted, flat, huge, overlapping the seeds or the
/// domain boundary, in 3-D and 4-D.
#[test]
fn region_builder_on_random_degenerate_scenes() {
    let coord = prop_oneof![8 => -3.0f64..3.0, 1 => Just(0.0), 1 => Just(1e6)];
    let ext = prop_oneof![12 => 0.05f64..2.0, 1 => -1.0f64..0.05];
    let boxes = proptest::collection::vec(
        (proptest::collection::vec(coord.clone(), 4), proptest::collection::vec(ext, 4)),
        0..8,
    );
    let grown = std::cell::Cell::new(0usize);
    let seeds = proptest::collection::vec(proptest::collection::vec(-3.5f64..3.5, 4), 1..4);
    runner(300)
        .run(&(3usize..5, boxes, seeds), |(dim, boxes, seeds)| {
            let d = dim;
            let obstacles: Vec<String> = boxes
                .iter()
                .map(|(lo, ext)| {
                    let hi: Vec<f64> = lo.iter().zip(ext).map(|(l, e)| l + e).collect();
                    format!("{{\"min\": {:?}, \"max\": {:?}}}", &lo[..d], &hi[..d])
                })
                .collect();
            let seeds: Vec<String> = seeds.iter().map(|s| format!("{:?}", &s[..d])).collect();
            let text = format!(
                "{{\"format\": \"convex-region-boxes/v1\", \"name\": \"fuzz\", \"dim\": {d}, \
                 \"domain\": {{\"min\": {:?}, \"max\": {:?}}}, \"obstacles\": [{}], \"seed_points\": [{}]}}",
                vec![-3.0; d],
                vec![3.0; d],
                obstacles.join(","),
                seeds.join(",")
            );
            match parse_scene(&text, Path::new("fuzz.json")) {
                Ok(AnyScene::D3(s)) => grown.set(grown.get() + check_scene(&s)),
                Ok(AnyScene::D4(s)) => grown.set(grown.get() + check_scene(&s)),
                Err(e) => assert!(!e.to_string().is_empty()),
            }
            Ok(())
        })
        .unwrap();
    // The fuzzer must reach the builder, not only the parser's error paths.
    assert!(grown.get() >= 100, "only {} regions grown", grown.get());
}

#[test]
fn scenario_parser_survives_mutations() {
    let text = std::fs::read_to_string(repo("scenarios/regions.toml")).unwrap();
    runner(300)
        .run(&mutations(), |m| {
            let t = mutate(&text, &m);
            if let Err(e) = Scenario::from_toml_str(&t, Path::new("fuzz.toml")) {
                let line = e.to_string();
                assert!(!line.is_empty() && !line.contains('\n'), "one line: {line}");
            }
            Ok(())
        })
        .unwrap();
}
