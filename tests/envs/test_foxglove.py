"""Logs that open well in Foxglove, read with the plain ``mcap`` reader (issue 19 item 1)."""

from __future__ import annotations

import datetime as dt
import json
from collections import defaultdict

import jsonschema
import pytest
from mcap.reader import make_reader

from alignlab.envs.cli.main import main
from alignlab.envs.records import writer as rec
from alignlab.envs.records.foxglove_layout import topics_named
from alignlab.envs.scenario.schema import load_scenario

# a car with GNSS (a moving filter: position, covariance) and a parked car with a static method (level)
RUNS = {
    "gnss": ["car-gnss-inmotion", "--set", "duration_s=8"],
    "level": ["parked-level", "--set", "duration_s=4", "--set", "manoeuvre=[{hold_s=4}]"],
}


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("fox")
    out = {}
    for name, args in RUNS.items():
        p = d / f"{name}.mcap"
        assert main(["run", *args, "--log", str(p)]) in (0, 1)
        out[name] = p
    p = d / "start.mcap"
    assert main(["run", *RUNS["level"], "--start-time", "2026-06-01T08:30:00Z", "--log", str(p)]) in (0, 1)
    out["start"] = p
    return out


def _read(path):
    """(schemas {id: (name, dict)}, channels {id: (topic, schema id)}, [(topic, log_time, message dict)])."""
    with open(path, "rb") as f:
        r = make_reader(f)
        msgs = []
        schemas, channels = {}, {}
        for schema, channel, message in r.iter_messages():
            schemas[schema.id] = (schema.name, json.loads(schema.data))
            channels[channel.id] = (channel.topic, schema.id)
            msgs.append((channel.topic, message.log_time, json.loads(message.data)))
        meta = {m.name: dict(m.metadata) for m in r.iter_metadata()}
    return schemas, channels, msgs, meta


@pytest.mark.parametrize("name", ["gnss", "level"])
def test_one_schema_and_one_channel_per_topic(logs, name):
    schemas, channels, msgs, _meta = _read(logs[name])
    per_topic = defaultdict(set)
    for topic, sid in channels.values():
        per_topic[topic].add(sid)
    assert all(len(s) == 1 for s in per_topic.values()), {t: s for t, s in per_topic.items() if len(s) > 1}
    assert len(channels) == len(per_topic)
    result = next(s for n, s in schemas.values() if n == "alignlab.Result")
    assert {"scenario", "method", "final"} <= set(result["properties"])        # typed, not an empty object
    validators = {sid: jsonschema.Draft202012Validator(s) for sid, (_n, s) in schemas.items()}
    by_topic = {t: sid for t, sid in channels.values()}
    for topic, _t, m in msgs:
        validators[by_topic[topic]].validate(m)


@pytest.mark.parametrize("name", ["gnss", "level"])
def test_log_time_starts_at_the_scenario_date(logs, name):
    _s, _c, msgs, meta = _read(logs[name])
    date = load_scenario(RUNS[name][0]).site.date
    t0 = int(dt.datetime(date.year, date.month, date.day, tzinfo=dt.UTC).timestamp()) * 10**9
    assert int(meta["alignlab"]["start_time_ns"]) == t0
    times = [t for _topic, t, _m in msgs]
    assert min(times) == t0 and max(times) <= t0 + 10 * 10**9
    for topic, t, m in msgs:   # Foxglove timestamps equal the log times; t_s stays simulated time
        if "timestamp" in m:
            assert m["timestamp"]["sec"] * 10**9 + m["timestamp"]["nsec"] == t, topic
        if "t_s" in m and topic != rec.TOPIC_EVENTS:
            assert abs(t - t0 - round(m["t_s"] * 1e9)) <= 1, topic


def test_start_time_option(logs):
    _s, _c, msgs, meta = _read(logs["start"])
    t0 = int(dt.datetime(2026, 6, 1, 8, 30, tzinfo=dt.UTC).timestamp()) * 10**9
    assert int(meta["alignlab"]["start_time_ns"]) == t0 and min(t for _a, t, _b in msgs) == t0
    assert main(["run", *RUNS["level"], "--start-time", "yesterday", "--log", str(logs["start"]) + ".x"]) == 2


@pytest.mark.parametrize("name", ["gnss", "level"])
def test_every_frame_has_a_transform_path_to_the_world(logs, name):
    _s, _c, msgs, _meta = _read(logs[name])
    parent = {}
    frames_used = set()
    for _topic, _t, m in msgs:
        if "child_frame_id" in m:
            assert parent.get(m["child_frame_id"], m["parent_frame_id"]) == m["parent_frame_id"]   # a tree
            parent[m["child_frame_id"]] = m["parent_frame_id"]
        elif "frame_id" in m:
            frames_used.add(m["frame_id"])
    expected = {"nwu", "base_link", "base_link_estimate", "imu", "gnss"} | frames_used
    for f in expected:
        seen, node = set(), f
        while node != rec.ROOT_FRAME:
            assert node in parent and node not in seen, f"no path from {f!r} to the world (stuck at {node!r})"
            seen.add(node)
            node = parent[node]
    if name == "gnss":
        assert "gnss" in frames_used                                   # the GNSS fixes' frame


def test_covariances_where_estimated(logs):
    _s, _c, msgs, _meta = _read(logs["gnss"])
    sensor = [m for t, _x, m in msgs if t == "/sensors/gnss"]
    assert sensor and all(m["position_covariance"][0] > 0 and m["position_covariance_type"] == 2 for m in sensor)
    state = [m for t, _x, m in msgs if t == rec.TOPIC_ESTIMATE_STATE]
    fixes = [m for t, _x, m in msgs if t == rec.TOPIC_ESTIMATE_FIX]
    sig = [s["position_sigma_m"] for s in state if s["lat_rad"] is not None]
    assert fixes and len(fixes) == len(sig)
    for f, s in zip(fixes, sig, strict=True):
        if s is not None:
            assert f["position_covariance_type"] == 2
            assert f["position_covariance"][0] == pytest.approx(s * s) and f["position_covariance"][8] > 0
    assert any(s is not None for s in sig)
    att = [m for t, _x, m in msgs if t == rec.TOPIC_ATTITUDE]
    assert att[-1]["heading_3sigma_deg"] == pytest.approx(3 * att[-1]["heading_sigma_deg"])


def test_a_static_strategy_publishes_an_estimate_pose(logs):
    _s, _c, msgs, _meta = _read(logs["level"])
    poses = [m for t, _x, m in msgs if t == rec.TOPIC_ESTIMATE_POSE]
    att = [m for t, _x, m in msgs if t == rec.TOPIC_ATTITUDE]
    assert poses and len(poses) == len(att)
    truth = [m for t, _x, m in msgs if t == rec.TOPIC_TRUTH_POSE]
    assert poses[-1]["pose"]["position"] == pytest.approx(truth[-1]["pose"]["position"], abs=1e-9)


@pytest.mark.parametrize("name", ["gnss", "level"])
def test_foxglove_layout_names_only_topics_of_the_log(logs, name, tmp_path, capsys):
    out = tmp_path / "layout.json"
    assert main(["review", str(logs[name]), "--foxglove-layout", str(out)]) == 0
    layout = json.loads(out.read_text())
    _s, channels, _m, _meta = _read(logs[name])
    topics = {t for t, _sid in channels.values()}
    named = topics_named(layout)
    assert named and named <= topics, named - topics
    panels = set(layout["configById"])
    assert {"3D!alignlab", "Plot!heading", "Plot!sigma"} <= panels
    assert ("Map!alignlab" in panels) == (name == "gnss" or "/truth/fix" in topics)
    innovation_panels = {p for p in panels if p.startswith("Plot!innovation_")}     # one per aid of the log
    assert len(innovation_panels) == len({t for t in topics if t.startswith(rec.TOPIC_INNOVATIONS + "/")})
    assert ("Plot!innovation_gnss_position" in panels) == (name == "gnss")
    # every panel of the mosaic is configured
    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])
    assert sorted(leaves(layout["layout"])) == sorted(panels)


def test_innovations_on_a_topic_per_aid(logs, capsys):
    """The filter's innovations and their predicted sigma, one topic per aid (plain mcap reader)."""
    schemas, channels, msgs, _meta = _read(logs["gnss"])
    topics = {t for t, _sid in channels.values() if t.startswith(rec.TOPIC_INNOVATIONS + "/")}
    assert f"{rec.TOPIC_INNOVATIONS}/gnss_position" in topics
    assert all(schemas[sid][0] == "alignlab.Innovation" for t, sid in channels.values() if t in topics)
    gnss = load_scenario(RUNS["gnss"][0]).aiding["gnss"]
    by_topic = defaultdict(list)
    for topic, t, m in msgs:
        if topic in topics:
            by_topic[topic].append((t, m))
    for topic, rows in by_topic.items():
        kind = rows[0][1]["kind"]
        assert topic.endswith("/" + kind.replace("-", "_")) and all(m["kind"] == kind for _t, m in rows)
        assert [t for t, _m in rows] == sorted(t for t, _m in rows)                   # in time order
        for _t, m in rows:
            assert len(m["z"]) == len(m["sigma"]) == rec.INNOVATION_DIMS.get(kind, 1)
            assert m["sigma3"] == pytest.approx([3 * s for s in m["sigma"]])
            assert m["normalized"] == pytest.approx([z / s for z, s in zip(m["z"], m["sigma"], strict=True)])
            assert m["nis"] is None or m["nis"] >= 0
    # S = H P H^T + R: the predicted sigma of a position fix is at least the receiver's own sigma
    pos = [m for _t, m in by_topic[f"{rec.TOPIC_INNOVATIONS}/gnss_position"]]
    h = float(gnss.horizontal_sigma_m)
    assert all(m["sigma"][0] >= h * (1 - 1e-9) and m["sigma"][1] >= h * (1 - 1e-9) for m in pos)
    assert pos[-1]["sigma"][0] < 3 * h                                              # and P has converged
    nis = [m["nis"] for m in pos]
    assert 0.5 < sum(nis) / len(nis) < 6.0                                           # about its 3 dof
    _s, _c, level_msgs, _m = _read(logs["level"])                                    # a static method: no filter
    assert not any(t.startswith(rec.TOPIC_INNOVATIONS) for t, _x, _y in level_msgs)
    # review shows them
    assert main(["review", str(logs["gnss"]), "--json"]) == 0
    inn = json.loads(capsys.readouterr().out)["logs"][0]["innovations"]
    assert inn["gnss-position"]["count"] == len(pos) and inn["gnss-position"]["dof"] == 3
    assert main(["review", str(logs["gnss"])]) == 0
    assert "gnss-position" in capsys.readouterr().out.split("innovations", 1)[1]


def test_review_plots_the_innovations(logs, tmp_path, capsys):
    out = tmp_path / "inn.png"
    assert main(["review", str(logs["gnss"]), "--innovations", str(out), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["innovations_plot"] == str(out) and out.stat().st_size > 10_000
    from alignlab.envs.records.review import plot_innovations

    drawn = plot_innovations(logs["gnss"], tmp_path / "again.png")
    kinds = set(res["logs"][0]["innovations"])
    assert len(drawn["axes"]) == len(kinds) and any("gnss-position" in a["title"] for a in drawn["axes"])
    assert all({"z[0]", "±3σ[0]"} <= set(a["lines"]) for a in drawn["axes"])
    assert main(["review", str(logs["level"]), "--innovations", str(tmp_path / "no.png")]) == 2   # no filter
    assert "no filter innovations" in capsys.readouterr().err
