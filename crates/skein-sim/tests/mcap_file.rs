//! run.mcap read back with the `mcap` crate (the format's own reader) and Foxglove's message
//! types: channels and schemas, one vehicles/tf/metrics message per recorded instant with every
//! vehicle at its recorded position, one log per event, the scene at 0, and the same bytes for
//! the same run. (scripts/test-mcap.sh reads it with the Python readers too.)
#![cfg(feature = "mcap")]

use std::collections::BTreeMap;
use std::path::Path;

use foxglove::messages::{FrameTransforms, Log, SceneUpdate};
use foxglove::Decode;
use skein_sim::folder::OwnedFolder;
use skein_sim::output::RunWriter;
use skein_sim::sink::{MemorySink, Sink};
use skein_sim::Scenario;

struct Tee<'a>(&'a mut RunWriter, &'a mut MemorySink);

impl Sink for Tee<'_> {
    fn sample(&mut self, r: &skein_sim::sink::SampleRow) {
        self.0.sample(r);
        self.1.sample(r);
    }
    fn event(&mut self, e: &skein_sim::sink::EventRecord) {
        self.0.event(e);
        self.1.event(e);
    }
    fn agent_step(&mut self, id: skein_core::AgentId, i: &skein_core::AgentInput<'_>, o: &skein_core::AgentOutput) {
        self.0.agent_step(id, i, o);
    }
    fn common_region(&mut self, t: f64, c: &skein_core::agent::CommonSnapshot) {
        self.0.common_region(t, c);
    }
}

fn record(text: &str, out: &Path) -> MemorySink {
    let sc = Scenario::from_toml_str(text, Path::new("paper.toml")).unwrap();
    let folder = OwnedFolder::create(out, "run").unwrap();
    let mut w = RunWriter::new(&folder).unwrap();
    w.record_mcap(&folder, &sc).unwrap();
    let mut mem = MemorySink::default();
    let summary = skein_sim::run(&sc, &mut Tee(&mut w, &mut mem), |_, _| {});
    w.finish(&folder, text, &sc, &summary, &[]).unwrap();
    folder.commit().unwrap();
    mem
}

#[test]
fn run_mcap_holds_every_instant_event_and_region_and_is_byte_identical_for_the_same_run() {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper.toml"))
        .unwrap()
        .replacen("duration = 30.0", "duration = 12.0", 1)
        .replacen("plot_at = [1.0, 4.0, 7.0, 10.0, 14.0]", "plot_at = [1.0, 4.0]", 1);
    let dir = std::env::temp_dir().join(format!("skein-mcap-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mem = record(&text, &dir.join("a"));
    let bytes = std::fs::read(dir.join("a/run.mcap")).unwrap();
    let mut by_topic: BTreeMap<String, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
    let mut schemas = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default();
        schemas.insert(m.channel.topic.clone(), schema);
        by_topic.entry(m.channel.topic.clone()).or_default().push((m.log_time, m.data.to_vec()));
    }
    assert_eq!(schemas["/vehicles"], "foxglove.SceneUpdate");
    assert_eq!(schemas["/tf"], "foxglove.FrameTransforms");
    assert_eq!(schemas["/events"], "foxglove.Log");
    assert_eq!(schemas["/agent_1/metrics"], "skein.Metrics");

    // One vehicles update per recorded instant, each vehicle at its recorded position.
    let mut instants: BTreeMap<u64, Vec<&skein_sim::sink::SampleRow>> = BTreeMap::new();
    for r in &mem.samples {
        instants.entry((r.t * 1e9).round() as u64).or_default().push(r);
    }
    let vehicles = &by_topic["/vehicles"];
    assert_eq!(vehicles.len(), instants.len());
    for ((t, data), (want_t, rows)) in vehicles.iter().zip(&instants) {
        assert_eq!(t, want_t);
        let u = SceneUpdate::decode(&data[..]).unwrap();
        assert_eq!(u.entities.len(), rows.len());
        for (e, r) in u.entities.iter().zip(rows) {
            let p = e.spheres[0].pose.as_ref().unwrap().position.as_ref().unwrap();
            assert_eq!((p.x, p.y, p.z), (r.state.p.x, r.state.p.y, r.state.p.z), "{} at {t}", e.id);
        }
    }
    let tf = &by_topic["/tf"];
    assert_eq!(tf.len(), instants.len());
    assert_eq!(FrameTransforms::decode(&tf[0].1[..]).unwrap().transforms.len(), 5);
    assert_eq!(by_topic["/agent_3/metrics"].len(), instants.len());
    let m: serde_json::Value = serde_json::from_slice(&by_topic["/agent_3/metrics"][100].1).unwrap();
    assert_eq!(m["speed_limit"], 2.0);

    // Every event, in order, as a log message.
    let logs = &by_topic["/events"];
    assert_eq!(logs.len(), mem.events.len());
    let first = Log::decode(&logs[0].1[..]).unwrap();
    assert!(first.message.contains("\"run_started\""), "{}", first.message);

    // The scene at 0 (the paper's 6 boxes, the world's bounds, 4 targets) and regions as meshes.
    let scene = SceneUpdate::decode(&by_topic["/scene"][0].1[..]).unwrap();
    assert_eq!(by_topic["/scene"][0].0, 0);
    assert_eq!(scene.entities.iter().filter(|e| !e.cubes.is_empty()).count(), 6);
    assert!(scene.entities.iter().any(|e| e.id == "world_bounds"));
    let region = SceneUpdate::decode(&by_topic["/region"][0].1[..]).unwrap();
    let tri = &region.entities[0].triangles[0];
    assert!(tri.points.len() >= 36 && tri.points.len() % 3 == 0, "{}", tri.points.len());
    assert!(!by_topic["/plans"].is_empty() && !by_topic["/leader_plan"].is_empty());

    // Deterministic: the same run, the same bytes.
    record(&text, &dir.join("b"));
    assert!(std::fs::read(dir.join("b/run.mcap")).unwrap() == bytes, "run.mcap differs between identical runs");
    let _ = std::fs::remove_dir_all(&dir);
}
