"""The truth on a process of its own (``alignlab.envs.run.pipeline``, ``alignlab run --jobs 2``): the same
bytes as the serial run for every vehicle and its force kernels, the truth's own exceptions raised here at
the chunk where the serial run raises them, and no child left behind when a stream is closed or dropped."""

from __future__ import annotations

import gc
import json
import multiprocessing as mp

import pytest

from alignlab.envs.cli.main import main
from alignlab.envs.cli.output import dumps
from alignlab.envs.run.pipeline import fork_available, forked_stream, pipelined_truth
from alignlab.envs.run.runner import Run, simulate_truth
from alignlab.models.errors import PhysicsGuardError
from tests.conftest import make_scenario

pytestmark = pytest.mark.skipif(not fork_available(), reason="needs the fork start method")

#: one scenario per vehicle, each with its force kernel: a disturbed car on a rough road with an idling
#: engine, a boat in waves, a quadrotor in gusts; GNSS so that an in-motion filter and a sensor run too
CASES = {
    "car": dict(duration_s=6.0, vehicle={"kind": "car", "engine_idle": True, "road_class": "B",
                                         "disturbances": "typical"},
                manoeuvre=[{"hold_s": 2.0}, {"accelerate": {"to_speed_mps": 5.0, "over_s": 3.0}}, {"cruise_s": 1.0}],
                gnss={"rate_hz": 5}, strategy={"method": "gnss-inmotion"}),
    "boat": dict(duration_s=4.0, vehicle={"kind": "boat", "sea_state": 3}, manoeuvre=[{"hold_s": 4.0}],
                 strategy={"method": "free-inertial"}),
    "quadrotor": dict(duration_s=4.0, vehicle={"kind": "quadrotor", "disturbances": "typical"},
                      manoeuvre=[{"hold_s": 4.0}], strategy={"method": "free-inertial"}),
}


def _children() -> list:
    return [p for p in mp.active_children() if p.name.startswith("alignlab-truth-")]


@pytest.mark.parametrize("kind", sorted(CASES))
def test_a_pipelined_run_gives_the_serial_bytes_and_timers(kind):
    sc = make_scenario(**CASES[kind])
    serial = Run(sc).run()
    run = Run(sc, truth=pipelined_truth(sc))
    assert dumps(run.run()) == dumps(serial)
    # the child's truth timers reach this process (the physics took time there, not here)
    assert run.truth.timers["physics"] > 0.0 and run.truth.timers["increments"] > 0.0
    assert not _children()


def test_the_truth_s_exception_is_raised_here_where_the_serial_stream_raises_it():
    """A real physics-guard error of the truth generator, relayed after the chunks before it, with its type,
    attributes and message (the CLI prints it and exits 1 as for a serial run)."""
    sc = make_scenario(**CASES["car"])
    src = simulate_truth(sc)
    err = PhysicsGuardError("car", 2.5, "sliding", "side speed 2.1 m/s over the 2 m/s limit")

    def failing():
        for i, chunk in enumerate(src.chunks):
            if i == 2:
                raise err
            yield chunk

    seen = []
    with pytest.raises(PhysicsGuardError) as e:
        for chunk in forked_stream(failing(), src.timers, sc.name):
            seen.append(float(chunk.t_s[-1]))
    assert seen == pytest.approx([1.0, 2.0])
    assert (e.value.kind, e.value.cause, e.value.t_s) == ("car", "sliding", 2.5) and str(e.value) == str(err)
    assert not _children()


def test_closing_or_dropping_a_stream_stops_its_child():
    sc = make_scenario(**CASES["boat"])
    stream = iter(pipelined_truth(sc).chunks)
    next(stream)
    assert len(_children()) == 1
    stream.close()
    assert not _children()
    dropped = pipelined_truth(sc)          # never read: e.g. a strategy that refuses the scenario
    assert len(_children()) == 1
    del dropped
    gc.collect()
    assert not _children()


def test_cli_jobs_2_prints_the_same_json_and_logs_the_same_bytes(tmp_path, capsys):
    path = tmp_path / "car.toml"
    path.write_text(make_scenario(**CASES["car"]).to_toml())
    assert main(["run", str(path), "--json", "--log", str(tmp_path / "serial.mcap")]) == 0
    serial = capsys.readouterr().out
    assert main(["run", str(path), "--json", "--jobs", "2", "--log", str(tmp_path / "two.mcap")]) == 0
    assert capsys.readouterr().out == serial and json.loads(serial)["final"]["t_s"] == 6.0
    assert (tmp_path / "two.mcap").read_bytes() == (tmp_path / "serial.mcap").read_bytes()
