#!/usr/bin/env python3
"""Reads a run folder's run.mcap with real readers and checks it against the folder's own files.

Readers: `mcap` (the MCAP reader of the format's authors), `mcap-protobuf-support` (decodes each
protobuf message with the descriptor stored in the file) and `foxglove-schemas-protobuf`
(Foxglove's published schema classes: every message must parse as the class its schema names).

Checks: every message decodes; the topics and their schemas; one /vehicles and one /tf message
per instant of trajectory.csv, with every vehicle's sphere at its recorded position; one metrics
message per row of each agent, with its speed, acceleration and jerk norms; one /events log per
line of events.jsonl, in order; obstacles, world bounds and targets in /scene at 0; regions as
triangle lists and plans as line strips; the file's time range equals trajectory.csv's.

Usage: check_mcap.py RUN_DIR   (exit 0: all checks passed; prints a one-line summary per topic)
"""

import collections
import csv
import json
import math
import sys
import tomllib
from pathlib import Path

from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

CLASSES = {"foxglove.SceneUpdate": SceneUpdate, "foxglove.FrameTransforms": FrameTransforms, "foxglove.Log": Log}
EXPECTED = {
    "/scene": "foxglove.SceneUpdate",
    "/vehicles": "foxglove.SceneUpdate",
    "/tf": "foxglove.FrameTransforms",
    "/fields_of_view": "foxglove.SceneUpdate",
    "/region": "foxglove.SceneUpdate",
    "/plans": "foxglove.SceneUpdate",
    "/leader_plan": "foxglove.SceneUpdate",
    "/events": "foxglove.Log",
}
REQUIRED = {"/scene", "/vehicles", "/tf", "/events"}


def fail(msg):
    print(f"check_mcap: FAILED: {msg}")
    sys.exit(1)


def nanos(t):
    return round(float(t) * 1e9)


def main(run):
    run = Path(run)
    rows = list(csv.DictReader(open(run / "trajectory.csv")))
    events = [line.rstrip("\n") for line in open(run / "events.jsonl") if line.strip()]
    scenario = tomllib.load(open(run / "scenario.toml", "rb"))
    instants = sorted({nanos(r["t"]) for r in rows})
    by_instant = collections.defaultdict(dict)
    per_agent = collections.defaultdict(list)
    for r in rows:
        by_instant[nanos(r["t"])][int(r["agent"])] = r
        per_agent[int(r["agent"])].append(r)

    topics = {}
    messages = collections.defaultdict(list)
    with open(run / "run.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for ch in summary.channels.values():
            topics[ch.topic] = (summary.schemas[ch.schema_id].name, ch.message_encoding)
        factory = DecoderFactory()
        decoders = {}
        for schema, channel, message in reader.iter_messages():
            if channel.message_encoding == "protobuf":
                # Decoded with the descriptor the file carries...
                if schema.id not in decoders:
                    decoders[schema.id] = factory.decoder_for("protobuf", schema)
                decoded = decoders[schema.id](message.data)
                # ... and by the published class: both must read the same message.
                cls = CLASSES[schema.name]
                again = cls.FromString(message.data)
                if again.SerializeToString() != decoded.SerializeToString():
                    fail(f"{channel.topic}: the published {schema.name} reads the message differently")
                messages[channel.topic].append((message.log_time, again))
            elif channel.message_encoding == "json":
                messages[channel.topic].append((message.log_time, json.loads(message.data)))
            else:
                fail(f"{channel.topic}: unexpected encoding {channel.message_encoding}")

    # A topic is in the file once it has a message (a run without switching has no plans).
    for topic, schema in EXPECTED.items():
        if topic in REQUIRED and topic not in topics:
            fail(f"{topic}: missing")
        if topic in topics and topics[topic][0] != schema:
            fail(f"{topic}: schema {topics[topic]} (expected {schema})")

    # Time range: the recording spans trajectory.csv's.
    times = [t for msgs in messages.values() for t, _ in msgs]
    if min(times) != 0 or max(times) != instants[-1]:
        fail(f"time range {min(times)}..{max(times)} ns, trajectory.csv 0..{instants[-1]} ns")

    # Vehicles: one update per instant, every recorded vehicle at its recorded position.
    veh = messages["/vehicles"]
    if [t for t, _ in veh] != instants:
        fail(f"/vehicles: {len(veh)} messages for {len(instants)} instants")
    r = scenario["vehicle"]["radius"] if "vehicle" in scenario and "radius" in scenario["vehicle"] else None
    for t, m in veh:
        want = by_instant[t]
        if len(m.entities) != len(want):
            fail(f"/vehicles at {t} ns: {len(m.entities)} vehicles, {len(want)} rows")
        for e in m.entities:
            agent = 0 if e.id == "leader" else int(e.id.removeprefix("agent_"))
            row = want[agent]
            p = e.spheres[0].pose.position
            if max(abs(p.x - float(row["px"])), abs(p.y - float(row["py"])), abs(p.z - float(row["pz"]))) > 1e-9:
                fail(f"/vehicles at {t} ns: {e.id} at {p}, trajectory.csv {row['px']},{row['py']},{row['pz']}")
            if agent > 0 and r is not None and abs(e.spheres[0].size.x - 2 * r) > 1e-12:
                fail(f"/vehicles: {e.id}'s sphere is {e.spheres[0].size.x} m wide, 2r = {2 * r}")
    tf = messages["/tf"]
    if len(tf) != len(instants) or any(len(m.transforms) != len(by_instant[t]) for t, m in tf):
        fail("/tf: not one transform per recorded vehicle and instant")

    # Metrics: one per row of each agent, with the row's norms.
    for agent, rs in per_agent.items():
        topic = "/leader/metrics" if agent == 0 else f"/agent_{agent}/metrics"
        ms = messages.get(topic, [])
        if len(ms) != len(rs):
            fail(f"{topic}: {len(ms)} messages for {len(rs)} rows")
        for (t, m), row in zip(ms, rs):
            for key, cols in (("speed", "vx vy vz"), ("accel", "ax ay az"), ("jerk", "jx jy jz")):
                want = math.sqrt(sum(float(row[c]) ** 2 for c in cols.split()))
                if abs(m[key] - want) > 1e-9 * (1 + want):
                    fail(f"{topic} at {t} ns: {key} {m[key]}, trajectory.csv {want}")
            if m["mode"] != row["mode"] or t != nanos(row["t"]):
                fail(f"{topic} at {t} ns: mode {m['mode']}, trajectory.csv {row['mode']} at {row['t']}")

    # Events: every line of events.jsonl, in order, as a log message.
    logs = messages["/events"]
    if len(logs) != len(events):
        fail(f"/events: {len(logs)} log messages, events.jsonl {len(events)} lines")
    for (t, m), line in zip(logs, events):
        e = json.loads(line)
        if (not m.message.endswith("…") and json.loads(m.message) != e) or t != nanos(e["t"]):
            fail(f"/events: {m.message[:80]} is not {line[:80]}")
    warnings = sum(1 for _, m in logs if m.level == Log.WARNING)

    # Scene at 0: every obstacle, the world bounds and every target.
    scene0 = [m for t, m in messages["/scene"] if t == 0]
    ids = {e.id for m in scene0 for e in m.entities}
    n_obs = len(scenario.get("obstacles", []))
    want = {f"obstacle_{k}" for k in range(n_obs)} | {f"target_{k + 1}" for k in range(len(scenario["targets"]))}
    if "world" in scenario:
        want.add("world_bounds")
    if not want <= ids:
        fail(f"/scene at 0: missing {sorted(want - ids)[:5]}")
    for e in (e for m in scene0 for e in m.entities if e.id.startswith("obstacle_")):
        if not (e.cubes or e.spheres or (e.triangles and len(e.triangles[0].points) >= 12)):
            fail(f"/scene at 0: {e.id} has no cube, triangle mesh or points")

    regions = messages["/region"]
    tris = [len(e.triangles[0].points) for _, m in regions for e in m.entities if e.triangles]
    if ("regions" in scenario and not tris) or any(n % 3 for n in tris):
        fail(f"/region: {len(regions)} messages, triangle point counts {tris[:5]}")
    plans = [e for _, m in messages["/plans"] + messages["/leader_plan"] for e in m.entities]
    if any(len(e.lines[0].points) < 2 for e in plans):
        fail("/plans: a line strip with fewer than two points")

    for topic in sorted(messages):
        print(f"  {topic}: {len(messages[topic])} messages")
    print(
        f"check_mcap: OK: {run / 'run.mcap'}: {sum(len(m) for m in messages.values())} messages decoded on "
        f"{len(messages)} topics; {len(instants)} instants, {len(rows)} rows and {len(events)} events "
        f"({warnings} warnings) match trajectory.csv and events.jsonl; {len(regions)} regions, "
        f"{len(plans)} plans"
    )


if __name__ == "__main__":
    if len(sys.argv) != 2:
        print(__doc__)
        sys.exit(2)
    main(sys.argv[1])
