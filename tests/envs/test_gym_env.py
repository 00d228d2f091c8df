"""The gymnasium environments: conventions, determinism, no truth in the observation, bad input.

Short budgets (5-20 s of simulated time) keep the suite fast; every environment is
checked with gymnasium's own ``check_env`` with warnings turned into errors.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from alignlab.envs.gym import task as T
from alignlab.envs.gym.env import ENV_CLASSES, ENV_IDS, CarAlignEnv, RecordEpisodes, RenderingUnavailable
from alignlab.envs.records.reader import read_log
from alignlab.models.errors import ConfigError

A = {name: i for i, name in enumerate(T.ACTIONS)}
#: a car episode with motion: still, accelerate, turn, brake
MOVES = [A["hold"]] * 3 + [A["accelerate"]] * 5 + [A["turn_right"]] * 3 + [A["cruise"]] * 2 + [A["brake"]] * 5 \
    + [A["hold"]] * 2


def _rollout(env, seed: int, actions: list[int]):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rewards, infos = [], []
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append(obs)
        rewards.append(r)
        infos.append(info)
        if term or trunc:
            break
    return out, rewards, infos


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["car", "boat", "quadrotor"])
def test_check_env_passes_without_warnings(kind):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = ENV_CLASSES[kind](budget_s=6.0)
        check_env(env, skip_render_check=True)
        env.close()


def test_check_env_continuous_actions():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = CarAlignEnv(budget_s=6.0, action_mode="continuous")
        check_env(env, skip_render_check=True)
        assert env.action_space.shape == (3,)          # accel, turn, rotate


@pytest.mark.slow
def test_same_seed_same_episode_and_another_seed_differs():
    a, b = CarAlignEnv(budget_s=20.0), CarAlignEnv(budget_s=20.0)
    oa, ra, ia = _rollout(a, 7, MOVES)
    ob, rb, ib = _rollout(b, 7, MOVES)
    assert len(oa) == len(ob) == 21
    for x, y in zip(oa, ob, strict=True):
        np.testing.assert_array_equal(x, y)
    assert ra == rb
    assert [i["heading_error_deg"] for i in ia] == [i["heading_error_deg"] for i in ib]
    oc, rc, _ = _rollout(a, 8, MOVES)          # another seed: other sensor noise
    assert not all(np.array_equal(x, y) for x, y in zip(oa, oc, strict=True))
    # the episode moved: the INS saw a GNSS speed of several m/s and a heading (track, then the filter)
    names = list(T.OBS_NAMES)
    assert max(o[names.index("gnss_speed_mps")] for o in oa) > 3.0
    assert oa[-1][names.index("heading_known")] == 1.0


def test_observations_are_fresh_copies():
    env = CarAlignEnv(budget_s=5.0)
    o0, _ = env.reset(seed=1)
    o1, *_ = env.step(A["accelerate"])
    o2, *_ = env.step(A["accelerate"])
    assert not np.shares_memory(o1, o2) and not np.shares_memory(o0, o1)
    for o in (o0, o1, o2):
        assert o.flags.owndata
        assert not np.shares_memory(o, env.vehicle.data.qpos) and not np.shares_memory(o, env.vehicle.data.qvel)
        assert o.dtype == np.float32 and env.observation_space.contains(o)
    kept = o2.copy()
    o2[:] = 123.0                               # the caller scribbling on an observation ...
    o3, *_ = env.step(A["cruise"])
    assert not np.any(o3 == 123.0)              # ... does not reach the environment
    assert not np.array_equal(kept, o2)


def test_reward_is_the_sum_of_its_terms():
    env = CarAlignEnv(budget_s=15.0)
    _, rewards, infos = _rollout(env, 3, MOVES)
    assert infos[-1]["episode_summary"]["final"]["t_s"] == pytest.approx(15.0)
    for r, info in zip(rewards, infos, strict=True):
        assert set(info["reward_terms"]) == {"heading", "time", "distance", "effort"}
        assert r == pytest.approx(sum(info["reward_terms"].values()), abs=1e-12)
    assert all(i["reward_terms"]["heading"] == 0.0 for i in infos[:-1])
    # the final heading term is the documented formula of the final (truth) heading error
    he = infos[-1]["heading_error_deg"]
    e = 180.0 if he is None else abs(he)
    assert infos[-1]["reward_terms"]["heading"] == pytest.approx(-math_log10(1 + e / env.heading_ref_deg))
    # distance: the car drove; the term is -0.5 per km of the distance in info
    d = sum(-i["reward_terms"]["distance"] for i in infos) / 0.5 * 1000.0
    assert d == pytest.approx(infos[-1]["distance_m"], rel=1e-9) and d > 20.0
    # effort: 5 accelerations of 1 m/s, 3 turns of 10 deg, then 2 brakes of 1 m/s before the budget ends
    eff = sum(-i["reward_terms"]["effort"] for i in infos) / 0.1
    assert eff == pytest.approx(5 * 0.1 + 3 * 10 / 180 + 2 * 0.1, rel=1e-9)


def math_log10(x: float) -> float:
    import math

    return math.log10(x)


def _perturb_truth_after_sensors(env) -> list:
    """Make every truth chunk of ``env``'s run wrong once the IMU and aiding sensors have read it
    (before the strategy runs and the score is taken): what only the truth holds is then changed."""
    run = env.run
    seen: list = []
    chunks = run.truth.chunks

    def tap():
        for c in chunks:
            seen.append(c)
            yield c

    run.truth.chunks = tap()            # the run reads its truth from here from its first step on
    process = run.strategy.process

    def perturbed(imu, aids):
        c = seen[-1]
        c.C_nb[:] = c.C_nb @ np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # 90 deg yaw
        c.v_n[:] += 5.0
        c.pos_w[:] += 100.0
        c.lat_rad[:] += 1e-3
        c.lon_rad[:] += 1e-3
        c.h_m[:] += 50.0
        return process(imu, aids)

    run.strategy.process = perturbed
    return seen


def test_no_observation_field_is_derived_from_the_truth():
    a, b = CarAlignEnv(budget_s=20.0), CarAlignEnv(budget_s=20.0)
    oa, _ = a.reset(seed=11)
    ob, _ = b.reset(seed=11)
    seen = _perturb_truth_after_sensors(b)
    np.testing.assert_array_equal(oa, ob)
    errs_a, errs_b = [], []
    for act in MOVES:
        oa, ra, *_, ia = a.step(act)
        ob, rb, *_, ib = b.step(act)
        np.testing.assert_array_equal(oa, ob)
        errs_a.append(ia["heading_error_deg"])
        errs_b.append(ib["heading_error_deg"])
    assert len(seen) == 20
    # the perturbation took: the truth-based scores (info) moved by the 90 deg, the observations did not
    done = [(x, y) for x, y in zip(errs_a, errs_b, strict=True) if x is not None]
    assert done and all(abs(abs(x - y) - 90.0) < 1.0 for x, y in done)


def test_car_physics_rate_default_and_the_1khz_option():
    from alignlab.envs.gym.env import CAR_ENV_PHYSICS_HZ
    from alignlab.envs.scenario.schema import load_scenario

    assert CAR_ENV_PHYSICS_HZ == 500.0 and CarAlignEnv().scenario.physics_hz == 500.0
    assert CarAlignEnv(overrides=["simulation.physics_hz=1000"]).scenario.physics_hz == 1000.0
    # a scenario given by the user keeps its own rate
    own = load_scenario("car-gnss-inmotion").physics_hz
    assert CarAlignEnv(scenario="car-gnss-inmotion").scenario.physics_hz == own


def _truth_of_episode(hz: float, seed: int) -> dict:
    """The truth at the 100 Hz IMU instants of a MOVES episode with physics at ``hz``."""
    from alignlab.models.rotations import dcm_to_euler

    env = CarAlignEnv(budget_s=20.0, overrides=[f"simulation.physics_hz={hz:g}"])
    env.reset(seed=seed)
    seen: list = []
    chunks = env.run.truth.chunks
    env.run.truth.chunks = (seen.append(c) or c for c in chunks)
    for a in MOVES:
        *_, info = env.step(a)
    r = int(round(hz / env.scenario.imu.rate_hz))
    C = np.concatenate([c.C_nb for c in seen])[r - 1::r]
    return {"t": np.concatenate([c.t_s for c in seen])[r - 1::r],
            "pos": np.concatenate([c.pos_w for c in seen])[r - 1::r],
            "v": np.concatenate([c.v_n for c in seen])[r - 1::r],
            "euler_deg": np.degrees(np.array(dcm_to_euler(C)).T), "distance_m": info["distance_m"]}


def test_500hz_car_physics_keeps_the_truth():
    """The environment's 500 Hz car physics and the 1 kHz of ``alignlab run``, each against 2 kHz
    (same plan and seed, at the 100 Hz IMU instants of a 20 s episode with a 5 m/s drive, a turn
    and a stop): both within 1 cm, 1.5 cm/s and 0.05 deg of it (seen: 500 Hz 4.4 mm, 2.5 mm/s,
    0.018 deg; 1 kHz 1.5 mm, 8.4 mm/s, 0.030 deg, its brakes locking at another control tick)."""
    ref = _truth_of_episode(2000.0, 7)
    assert ref["distance_m"] > 40.0 and np.ptp(ref["euler_deg"][:, 2]) > 5.0   # it drove and turned
    for hz in (500.0, 1000.0):
        a = _truth_of_episode(hz, 7)
        np.testing.assert_allclose(a["t"], ref["t"], rtol=0, atol=1e-9)
        assert abs(a["distance_m"] - ref["distance_m"]) < 5e-3, hz
        assert np.abs(a["pos"] - ref["pos"]).max() < 0.01, hz
        assert np.abs(a["v"] - ref["v"]).max() < 0.015, hz
        de = (a["euler_deg"] - ref["euler_deg"] + 180.0) % 360.0 - 180.0
        assert np.abs(de).max() < 0.05, hz


def test_observe_takes_no_truth():
    import inspect

    params = set(inspect.signature(T.observe).parameters)
    assert params == {"est", "imu", "aids", "present", "t_s", "budget_s", "cmd"}


def test_vector_envs_sync_and_async():
    fns = [lambda i=i: CarAlignEnv(budget_s=4.0) for i in range(2)]
    for cls in (gym.vector.SyncVectorEnv, gym.vector.AsyncVectorEnv):
        venv = cls(fns)
        obs, _ = venv.reset(seed=[5, 6])
        assert obs.shape == (2, len(T.OBS_NAMES))
        seen_end = False
        for _ in range(5):
            obs, r, term, trunc, info = venv.step(np.array([A["accelerate"], A["hold"]]))
            assert obs.shape == (2, len(T.OBS_NAMES)) and r.shape == (2,)
            seen_end |= bool(term.all())
        assert seen_end          # both ended at the 4 s budget (and were reset automatically)
        venv.close()
    # the vector env's first episode equals a single env's with the same seed
    single = CarAlignEnv(budget_s=4.0)
    o, _ = single.reset(seed=5)
    venv = gym.vector.SyncVectorEnv(fns)
    vo, _ = venv.reset(seed=[5, 6])
    np.testing.assert_array_equal(vo[0], o)
    venv.close()


def test_recording_wrapper_writes_one_mcap_per_episode(tmp_path):
    env = RecordEpisodes(CarAlignEnv(budget_s=4.0), tmp_path, name_prefix="car")
    for ep in range(2):
        env.reset(seed=ep)
        term = False
        while not term:
            _, _, term, _, info = env.step(A["accelerate"])
    env.close()
    files = sorted(tmp_path.glob("*.mcap"))
    assert [f.name for f in files] == ["car-episode-0000.mcap", "car-episode-0001.mcap"]
    for f in files:
        log = read_log(f)
        assert log.metadata["alignlab.status"]["status"] == "finished"
        res = json.loads(log.metadata["alignlab.result"]["json"])
        assert res["episode"]["plan"] == ["accelerate to 1 m/s over 1 s", "accelerate to 2 m/s over 1 s",
                                          "accelerate to 3 m/s over 1 s", "accelerate to 4 m/s over 1 s"]
        topics = log.topics()
        assert topics["/events"]["count"] == 4 and any(t.startswith("/truth") for t in topics)


_RENDER = """
import sys
from alignlab.envs.gym.env import CarAlignEnv, RenderingUnavailable
try:
    env = CarAlignEnv(budget_s=2.0, render_mode="rgb_array", render_width=64, render_height=48)
except RenderingUnavailable as e:
    try:                         # a second attempt: the same clear error, never an abort (SIGABRT)
        CarAlignEnv(budget_s=2.0, render_mode="rgb_array")
    except RenderingUnavailable as e2:
        print("AGAIN", "remembered" in str(e2))
    print("UNAVAILABLE", e); sys.exit(3)
env.reset(seed=0)
img0 = env.render()
env.step(2); env.step(2)
img = env.render()
print("OK", img.shape, img.dtype, int(img.std() > 1), int(img0 is not img))
# the camera frames the vehicle: it covers a good part of the middle of the picture
mid = img[12:36, 16:48].astype(float)
print("FRAMED", int(mid.std() > 5))
from gymnasium.utils.env_checker import check_env
check_env(CarAlignEnv(budget_s=3.0, render_mode="rgb_array", render_width=64, render_height=48))
print("CHECKED")
"""


def _render_in(gl: str):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["MUJOCO_GL"] = gl
    return subprocess.run([sys.executable, "-c", textwrap.dedent(_RENDER)], capture_output=True, text=True,
                          env=env, timeout=300)


@pytest.mark.slow
def test_render_rgb_array_with_egl():
    p = _render_in("egl")
    if p.returncode == 3:
        pytest.skip(f"no EGL on this machine: {p.stdout.strip()[:200]}")
    assert p.returncode == 0, p.stderr[-2000:]
    assert "OK (48, 64, 3) uint8 1 1" in p.stdout
    assert "FRAMED 1" in p.stdout and "CHECKED" in p.stdout     # gymnasium's check_env with rendering


@pytest.mark.slow
def test_render_without_a_gl_backend_is_a_clear_error():
    # MUJOCO_GL=glfw without a display: no OpenGL context can be made; the environment says what to do
    p = _render_in("glfw")
    assert p.returncode == 3, p.stdout + p.stderr[-2000:]
    assert "UNAVAILABLE render_mode='rgb_array' needs MuJoCo offscreen rendering" in p.stdout
    assert "MUJOCO_GL=glfw" in p.stdout and "Set MUJOCO_GL=egl" in p.stdout and "MUJOCO_GL=osmesa" in p.stdout
    assert "AGAIN True" in p.stdout              # the second construction raised the remembered error


def test_render_mode_none_returns_none():
    env = CarAlignEnv(budget_s=2.0)
    env.reset(seed=0)
    assert env.render() is None
    assert issubclass(RenderingUnavailable, RuntimeError)


# --------------------------------------------------------------------------- bad input


def test_unknown_option_is_named():
    with pytest.raises(ConfigError, match="unknown option 'budget'.*allowed: scenario"):
        CarAlignEnv(budget=10)


def test_action_outside_the_space_is_named():
    env = CarAlignEnv(budget_s=3.0)
    env.reset(seed=0)
    with pytest.raises(gym.error.InvalidAction, match=r"action 7 is outside the action space Discrete\(7\)"):
        env.step(7)
    cont = CarAlignEnv(budget_s=3.0, action_mode="continuous")
    cont.reset(seed=0)
    with pytest.raises(gym.error.InvalidAction, match="outside the action space Box"):
        cont.step(np.array([2.0, 0.0], dtype=np.float32))


def test_scenario_of_another_vehicle_is_refused(write_scenario):
    from tests.conftest import scenario_dict

    boat = scenario_dict(vehicle={"kind": "boat", "heading_deg": 0.0}, manoeuvre=[{"hold_s": 10.0}])
    with pytest.raises(ConfigError, match=r"vehicle.kind = 'boat', but alignlab/CarAlign-v0 needs a 'car'"):
        CarAlignEnv(scenario=write_scenario(boat))
    with pytest.raises(ConfigError, match="vehicle.kind = 'car', but alignlab/BoatAlign-v0"):
        ENV_CLASSES["boat"](scenario="car-gnss-inmotion")


@pytest.mark.parametrize("kw,match", [
    ({"decision_period_s": 0.0}, "decision_period_s must be a number in"),
    ({"decision_period_s": 0.003}, "decision_period_s = 0.003 must hold whole physics steps"),
    ({"budget_s": 10.5}, "budget_s = 10.5 must be a whole number of decision periods"),
    ({"action_mode": "joystick"}, "action_mode must be one of discrete, continuous"),
    ({"reward_weights": {"speed": 1.0}}, r"reward_weights.speed: unknown term; allowed: heading, time"),
    ({"reward_weights": {"time": -1.0}}, r"reward_weights.time must be a number >= 0"),
    ({"overrides": ["imu.rate_hz=-5"]}, "imu.rate_hz"),
    ({"render_mode": "human"}, "render_mode must be None or one of"),
])
def test_bad_options_name_the_key(kw, match):
    with pytest.raises(ConfigError, match=match):
        CarAlignEnv(**kw)


def test_step_after_the_end_needs_reset():
    env = CarAlignEnv(budget_s=2.0)
    env.reset(seed=0)
    env.step(0)
    *_, term, _, _ = env.step(0)
    assert term
    with pytest.raises(gym.error.ResetNeeded):
        env.step(0)


@pytest.mark.slow
def test_infeasible_primitive_falls_back_and_says_so():
    env = CarAlignEnv(budget_s=4.0)
    env.reset(seed=0)
    *_, info = env.step(A["turn_left"])          # a stopped car cannot turn: it holds
    assert info["action_applied"] == "hold"
    env.step(A["accelerate"])
    *_, info = env.step(A["rotate"])             # moving: a rotate brakes first
    assert info["action_applied"] == "brake"


# --------------------------------------------------------------------------- registration
# gymnasium 1.x no longer loads the ``gymnasium.envs`` entry points: the installed
# ``alignlab-gym-autoload.pth`` (envs/gym/autoload.py, written by setup.py) registers the ids when
# gymnasium is imported.  These tests run fresh interpreters of the test venv.


def _python(code: str, *args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *args, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          timeout=300, env=env)


def _installed_hook() -> Path | None:
    """The ``.pth`` in a site directory of this interpreter (where site.py runs it), or None."""
    import site

    from alignlab.envs.gym import autoload as H

    dirs = [*site.getsitepackages(), site.getusersitepackages()]
    return next((Path(d) / H.PTH_NAME for d in dirs if (Path(d) / H.PTH_NAME).is_file()), None)


def test_the_start_up_hook_is_installed_and_current():
    from alignlab.envs.gym import autoload as H

    pth = _installed_hook()
    assert pth is not None, (
        f"{H.PTH_NAME} is not installed with alignlab: reinstall with pip install -e . (setup.py writes it)")
    text = pth.read_text(encoding="utf-8")
    assert text.startswith("import sys; ") and text.count("\n") == 1          # one line that site.py executes
    src = (Path(H.__file__)).read_text(encoding="utf-8")
    assert text == H.pth_line(src), f"{pth} is older than envs/gym/autoload.py: reinstall (pip install -e .)"


_MAKE_PLAIN = """
import sys, warnings
warnings.simplefilter("error")                  # gymnasium warns on re-registration: that fails here
import gymnasium
before = sorted(m for m in sys.modules if m == "alignlab" or m.startswith("alignlab."))
assert not before, before
spec = gymnasium.spec("alignlab/CarAlign-v0")
print("SPEC", spec.entry_point)
env = gymnasium.make("alignlab/CarAlign-v0", budget_s=3.0)
obs, _ = env.reset(seed=0)
for a in (2, 2, 2):
    obs, reward, term, trunc, info = env.step(a)
print("OK", env.spec.id, obs.shape, type(env.unwrapped).__name__, info["t_s"], term, info["distance_m"] > 0.5)
# the declared entry point (a gymnasium that loads plugins calls it in the namespace of its name)
from importlib.metadata import entry_points
(ep,) = [e for e in entry_points(group="gymnasium.envs") if e.name == "alignlab"]
assert ep.value == "alignlab.envs.gym.env:register_envs", ep.value
with gymnasium.envs.registration.namespace(ep.name):
    ep.load()()
ep.load()()
for i in ("alignlab/CarAlign-v0", "alignlab/BoatAlign-v0", "alignlab/QuadAlign-v0"):
    assert gymnasium.spec(i).entry_point.startswith("alignlab.envs.gym.env:")
print("OK", type(gymnasium.make("alignlab/QuadAlign-v0", budget_s=2.0).unwrapped).__name__)
"""


@pytest.mark.slow
def test_gymnasium_make_plain_id_in_a_fresh_interpreter():
    """``gymnasium.make("alignlab/CarAlign-v0")`` with no alignlab import before it; the env steps;
    registering again (the entry point, in or out of a plugin namespace) does not warn."""
    if _installed_hook() is None:
        pytest.fail("alignlab-gym-autoload.pth is not installed: reinstall with pip install -e .")
    p = _python(_MAKE_PLAIN)
    assert p.returncode == 0, p.stdout + p.stderr[-3000:]
    assert "SPEC alignlab.envs.gym.env:CarAlignEnv" in p.stdout
    assert f"OK {ENV_IDS['car']} ({len(T.OBS_NAMES)},) CarAlignEnv 3.0 True True" in p.stdout
    assert "OK QuadAlignEnv" in p.stdout


@pytest.mark.slow
def test_python_start_up_imports_nothing_for_the_hook():
    """Start-up runs the hook (a finder at the front of sys.meta_path) but imports no gymnasium,
    mujoco, numpy or alignlab; importing alignlab's modules directly still registers nothing twice."""
    if _installed_hook() is None:
        pytest.fail("alignlab-gym-autoload.pth is not installed: reinstall with pip install -e .")
    p = _python("""
        import sys
        heavy = sorted(m for m in sys.modules if m.split(".")[0] in ("gymnasium", "mujoco", "numpy", "numba", "alignlab"))
        hooks = [f for f in sys.meta_path if getattr(f, "_alignlab_gym_autoload", False)]
        print("HEAVY", heavy, "HOOKS", len(hooks))
    """)
    assert p.returncode == 0 and p.stderr == "", p.stderr[-3000:]
    assert "HEAVY [] HOOKS 1" in p.stdout
    p = _python("""
        import warnings
        warnings.simplefilter("error")
        import alignlab.envs.gym.env as g          # imports gymnasium (hook registers), then register_envs()
        import gymnasium
        print("OK", sum(i.startswith("alignlab/") for i in gymnasium.registry))
    """)
    assert p.returncode == 0, p.stderr[-3000:]
    assert "OK 3" in p.stdout


_FAKE_GYM = {
    "gymnasium/__init__.py": "from gymnasium.envs.registration import registry, register\n",
    "gymnasium/envs/__init__.py": "",
    "gymnasium/envs/registration.py": "registry = {}\ndef register(id, entry_point):\n    registry[id] = entry_point\n",
}


def _site_with_hook(tmp_path, files: dict[str, str]):
    """A site directory holding only the hook (no alignlab) and ``files`` (a stand-in gymnasium)."""
    from alignlab.envs.gym import autoload as H

    site = tmp_path / "site"
    site.mkdir(parents=True)
    (site / H.PTH_NAME).write_text(H.pth_line(Path(H.__file__).read_text(encoding="utf-8")), encoding="utf-8")
    for name, text in files.items():
        (site / name).parent.mkdir(parents=True, exist_ok=True)
        (site / name).write_text(text, encoding="utf-8")
    return site


_ISOLATED = """
import site, sys
sys.path[:] = [p for p in sys.path if "site-packages" not in p]    # stdlib only: no alignlab, no gymnasium
site.addsitedir({site!r})
print("HOOK", sum(getattr(f, "_alignlab_gym_autoload", False) for f in sys.meta_path))
"""


def test_the_hook_with_alignlab_gone_or_gymnasium_odd_does_nothing_harmful(tmp_path):
    """The ``.pth`` left behind by a half-uninstalled alignlab: start-up is silent; a gymnasium
    gets string entry points only (alignlab is not imported); a gymnasium without ``registry``
    or without ``register`` imports as usual; no gymnasium at all raises the usual error."""
    site = _site_with_hook(tmp_path, _FAKE_GYM)
    p = _python(_ISOLATED.format(site=str(site)) + textwrap.dedent("""
        import gymnasium
        print("REG", sorted(gymnasium.registry.items()))
        print("ALIGNLAB", [m for m in sys.modules if m.startswith("alignlab")])
    """), "-S")
    assert p.returncode == 0 and p.stderr == "", p.stderr[-3000:]
    assert "HOOK 1" in p.stdout and "ALIGNLAB []" in p.stdout
    assert ("REG [('alignlab/BoatAlign-v0', 'alignlab.envs.gym.env:BoatAlignEnv'), ('alignlab/CarAlign-v0', "
            "'alignlab.envs.gym.env:CarAlignEnv'), ('alignlab/QuadAlign-v0', 'alignlab.envs.gym.env:QuadAlignEnv')]"
            in p.stdout)
    # an id that is there already is left alone
    site2 = _site_with_hook(tmp_path / "b", {**_FAKE_GYM, "gymnasium/envs/registration.py":
                                             "registry = {'alignlab/CarAlign-v0': 'mine'}\n"
                                             "def register(id, entry_point):\n    registry[id] = entry_point\n"})
    p = _python(_ISOLATED.format(site=str(site2)) + "import gymnasium\nprint('CAR', gymnasium.registry['alignlab/CarAlign-v0'])\n",
                "-S")
    assert p.returncode == 0 and "CAR mine" in p.stdout, p.stdout + p.stderr[-3000:]
    # odd gymnasium modules: imported as they are, nothing raised
    for i, reg in enumerate(["x = 1\n", "registry = None\n", "raise ImportError('broken gymnasium')\n"]):
        site3 = _site_with_hook(tmp_path / f"c{i}", {**_FAKE_GYM, "gymnasium/__init__.py": "",
                                                     "gymnasium/envs/registration.py": reg})
        p = _python(_ISOLATED.format(site=str(site3)) + textwrap.dedent("""
            try:
                import gymnasium.envs.registration as r
                print("IMPORTED", sorted(k for k in vars(r) if not k.startswith("__")))
            except ImportError as e:
                print("IMPORTERROR", e)
        """), "-S")
        assert p.returncode == 0 and p.stderr == "", p.stderr[-3000:]
        assert ("IMPORTERROR broken gymnasium" if i == 2 else "IMPORTED") in p.stdout, p.stdout
    # no gymnasium installed: the usual ModuleNotFoundError
    site4 = _site_with_hook(tmp_path / "d", {})
    p = _python(_ISOLATED.format(site=str(site4)) + "import gymnasium\n", "-S")
    assert p.returncode == 1 and "ModuleNotFoundError: No module named 'gymnasium'" in p.stderr, p.stderr[-3000:]
    assert "HOOK 1" in p.stdout


def test_hook_table_is_the_environments():
    from alignlab.envs.gym import autoload as H

    assert H.ENTRY_POINTS == {ENV_IDS[k]: f"alignlab.envs.gym.env:{c.__name__}" for k, c in ENV_CLASSES.items()}


_MAKE = """
import sys, gymnasium
assert not any(m.startswith("alignlab") for m in sys.modules)
env = gymnasium.make("alignlab.envs.gym.env:alignlab/CarAlign-v0", budget_s=2.0)
obs, _ = env.reset(seed=0)
print("OK", env.spec.id, obs.shape)
"""


@pytest.mark.slow
def test_module_qualified_id_still_works():
    p = _python(_MAKE)
    assert p.returncode == 0, p.stderr[-2000:]
    assert f"OK {ENV_IDS['car']} ({len(T.OBS_NAMES)},)" in p.stdout


# --------------------------------------------------------------------------- no truth leak
#: the fixed plan of the leak test: accelerate for 60 % of the budget, one turn, then cruise
def _leak_plan(i: int, n_acc: int) -> int:
    return A["accelerate"] if i < n_acc else A["turn_right"] if i == n_acc else A["cruise"]


def leak_figures(kind: str, n_seeds: int = 8, budget_s: float = 8.0, **kw) -> dict:
    """Over ``n_seeds`` held-out seeds and a fixed plan: the leave-one-out residual (deg RMS) of the best
    linear predictor of the final heading error from the observation history (the final INS heading's
    sine and cosine, their means over the steps with a heading; the commanded turn is the same in every
    episode under a fixed plan, so the constant carries it), the RMS heading error and the RMS of the
    filter's own sigma."""
    names = list(T.OBS_NAMES)
    env = ENV_CLASSES[kind](budget_s=budget_s, **kw)
    n_acc = int(0.6 * env.max_steps)
    X, y, sig = [], [], []
    for s in range(n_seeds):
        o, _ = env.reset(seed=90_000 + s)
        hist = [o]
        for i in range(env.max_steps):
            o, _, term, trunc, info = env.step(_leak_plan(i, n_acc))
            hist.append(o)
            if term or trunc:
                break
        H = np.array(hist)
        known = H[:, names.index("heading_known")] > 0
        hs, hc = H[:, names.index("heading_sin")], H[:, names.index("heading_cos")]
        X.append([1.0, hs[-1], hc[-1], hs[known].mean(), hc[known].mean()])
        y.append(info["heading_error_deg"])
        sig.append(info["heading_sigma_deg"])
    X, y = np.array(X), np.array(y, dtype=float)
    res = []
    for i in range(len(y)):                     # leave one out: every prediction is on a held-out seed
        m = np.arange(len(y)) != i
        b, *_ = np.linalg.lstsq(X[m], y[m], rcond=None)
        res.append(y[i] - X[i] @ b)
    rms = lambda v: float(np.sqrt(np.mean(np.square(v))))  # noqa: E731
    return {"residual_deg": rms(res), "error_rms_deg": rms(y), "sigma_rms_deg": rms(sig)}


@pytest.mark.parametrize("kind", ["car", "boat", "quadrotor"])
def test_no_truth_leak_with_the_defaults(kind):
    # an observation that held the truth (a fixed true heading + the commanded turns) would let a linear
    # predictor explain the final error far below the filter's own sigma; with the heading drawn per
    # episode it explains nothing: the held-out residual stays at the size of the error and of sigma
    f = leak_figures(kind, budget_s=12.0 if kind == "boat" else 8.0)   # the boat needs 12 s to get a heading
    assert f["residual_deg"] >= 0.5 * min(f["error_rms_deg"], f["sigma_rms_deg"]), f


@pytest.mark.slow
def test_the_leak_test_catches_a_fixed_true_heading():
    # the old default (true heading always 30 deg): the predictor finds the error to a few 1e-4 deg
    f = leak_figures("car", randomize_heading=False)
    assert f["residual_deg"] < 0.05 * f["sigma_rms_deg"], f


# --------------------------------------------------------------------------- physically bounded actions
G0 = 9.80665
#: per vehicle: chassis tilt bound (deg; the quadrotor tilts to accelerate, up to its 30 deg limit) and
#: height range bound (m) over an episode
_CHASSIS = {"car": (5.0, 0.05), "boat": (8.0, 0.1), "quadrotor": (33.0, 0.5)}


def _envelope_check(env, actions) -> dict:
    """Drive ``actions`` (until the end) and return the peak truth figures, 0.1 s means."""
    lim, kind = env.limits, env.kind
    peak = dict.fromkeys(("fx", "fy", "fz_dev", "yaw_dps", "tilt_deg"), 0.0)
    zs = []
    for a in actions:
        *_, term, trunc, info = env.step(a)
        assert isinstance(info["action_limited"], list)
        tc = env.run.last_truth
        n = int(round(env.run_scenario.physics_hz / 10))
        m = len(tc.t_s) // n * n
        dt = n / env.run_scenario.physics_hz
        f = tc.dv_b[:m].reshape(-1, n, 3).sum(1) / dt
        w = np.degrees(tc.dtheta_b[:m].reshape(-1, n, 3).sum(1) / dt)
        C = tc.C_nb
        tilt = np.degrees(np.maximum(np.abs(np.arcsin(np.clip(-C[:, 2, 0], -1, 1))),
                                     np.abs(np.arctan2(C[:, 2, 1], C[:, 2, 2]))))
        for k, v in (("fx", np.abs(f[:, 0])), ("fy", np.abs(f[:, 1])), ("fz_dev", np.abs(f[:, 2] - G0)),
                     ("yaw_dps", np.abs(w[:, 2])), ("tilt_deg", tilt)):
            peak[k] = max(peak[k], float(v.max()))
        zs.append(tc.pos_w[:, 2])
        if term or trunc:
            break
    z = np.concatenate(zs)
    peak["z_range_m"] = float(z.max() - z.min())
    v = lim.vehicle
    lat = 1.5 * lim.lateral_mps2 + 0.5 if np.isfinite(lim.lateral_mps2) else 1.0
    yaw = 1.25 * max(min(env.sizes.turn_rate_dps, lim.max_yaw_rate_dps()), T.MOTION_DEFAULTS[kind]["rotate_yaw_dps"]) + 1
    tilt_max, z_max = _CHASSIS[kind]
    bounds = {"fx": max(v.max_accel_mps2, v.max_decel_mps2) + 0.5, "fy": lat, "fz_dev": 2.0, "yaw_dps": yaw,
              "tilt_deg": tilt_max, "z_range_m": z_max}
    for k, b in bounds.items():
        assert peak[k] <= b, (kind, env.action_mode, k, peak[k], b, peak)
    return peak


#: the sequence that made the old environment brake violently (hold while moving, then accelerate or turn)
_VIOLENT = [A["accelerate"]] * 8 + [A["hold"], A["accelerate"]] * 4 + [A["hold"], A["turn_right"]] * 4 + [A["rotate"]]


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["car", "boat", "quadrotor"])
@pytest.mark.parametrize("mode", ["discrete", "continuous"])
def test_random_actions_stay_in_the_vehicle_envelope(kind, mode):
    # oversized primitives on purpose: the limits, not the defaults, must keep the vehicle in its envelope
    env = ENV_CLASSES[kind](budget_s=25.0, action_mode=mode, accel_mps2=5.0, turn_rate_dps=40.0)
    notes = env.reset(seed=3)[1]["action_limited"]
    assert any("accel_mps2 = 5 clipped" in s for s in notes)         # recorded, not silent
    rng = np.random.default_rng(11)
    if mode == "discrete":
        acts = _VIOLENT + [int(x) for x in rng.choice(7, 40, p=[.05, .15, .35, .1, .15, .15, .05])]
    else:
        acts = [rng.uniform(-1, 1, 3).astype(np.float32) for _ in range(40)]
    _envelope_check(env, acts)


def test_hold_while_moving_ramps_down_and_says_so():
    env = CarAlignEnv(budget_s=12.0)
    env.reset(seed=0)
    for _ in range(5):
        env.step(A["accelerate"])                 # 5 m/s planned
    *_, info = env.step(A["hold"])
    assert info["action_applied"] == "brake" and info["action_requested"] == "hold"
    assert "hold at 5 m/s: braking at 1 m/s^2 to 4 m/s" in info["action_limited"][0]
    assert env.cmd.speed_mps == pytest.approx(4.0)
    *_, info = env.step(A["accelerate"])          # from 4 m/s, not from 0: no violent braking
    assert env.plan[-1].to_speed_mps == pytest.approx(5.0)


def test_oversized_sizes_are_clipped_and_recorded():
    env = CarAlignEnv(budget_s=4.0, accel_mps2=9.0, max_speed_mps=59.0)
    assert env.sizes.accel_mps2 == pytest.approx(1.25)        # jerk 2.5 m/s^3 x 1 s / 2 (< the 3.5 m/s^2 limit)
    _, info = env.reset(seed=0)
    assert any("accel_mps2 = 9 clipped to 1.25" in s for s in info["action_limited"])
    *_, info = env.step(A["accelerate"])
    assert info["action_applied"] == "accelerate"              # never silently "hold forever"
    boat = ENV_CLASSES["boat"](budget_s=4.0, accel_mps2=2.0, max_speed_mps=9.0)
    assert boat.sizes.max_speed_mps == 7.0 and boat.sizes.accel_mps2 == pytest.approx(0.4)


def test_turn_rate_is_capped_by_the_lateral_acceleration():
    env = CarAlignEnv(budget_s=30.0, turn_rate_dps=30.0, max_lateral_accel_mps2=2.0)
    env.reset(seed=0)
    for _ in range(14):
        env.step(A["accelerate"])                  # 14 m/s
    *_, info = env.step(A["turn_left"])
    m = env.plan[-1]
    assert m.kind == "turn" and 14.0 * np.radians(m.rate_dps) <= 2.0 + 1e-9
    assert "lateral" in info["action_limited"][0]


# --------------------------------------------------------------------------- tasks: options, difficulty, reward
def test_reset_options_and_registration_kwargs():
    env = CarAlignEnv(budget_s=3.0, site={"lat_deg": 10.0}, imu_grade="tactical")
    _, info = env.reset(seed=1, options={"heading_deg": 123.0})
    assert env.run_scenario.vehicle.heading_deg == 123.0
    assert env.run_scenario.imu.grade == "tactical" and abs(np.degrees(env.run_scenario.lat_rad) - 10.0) < 1e-9
    env.reset(seed=1, options={"site": {"lat_deg": -30.0}, "imu_grade": "consumer",
                               "sensors": {"gnss": {"preset": "rtk", "rate_hz": 5}, "magnetometer": {}}})
    sc = env.run_scenario
    assert sc.imu.grade == "consumer" and sc.aiding["gnss"].horizontal_sigma_m == 0.02 and "magnetometer" in sc.aiding
    env.reset(seed=1)                              # options are for one episode only
    sc = env.run_scenario
    assert sc.imu.grade == "tactical" and sc.aiding["gnss"].horizontal_sigma_m == 1.5 and "magnetometer" not in sc.aiding
    with pytest.raises(ConfigError, match="unknown option 'speed'; allowed: heading_deg"):
        env.reset(options={"speed": 1})
    with pytest.raises(ConfigError, match="sea_state applies to the boat only"):
        env.reset(options={"sea_state": 2})
    boat = ENV_CLASSES["boat"](budget_s=3.0, sea_state=3)
    boat.reset(seed=0)
    assert boat.run_scenario.vehicle.sea_state == 3


def test_heading_is_drawn_per_episode_and_difficulty_levels():
    env = CarAlignEnv(budget_s=2.0)
    hs = []
    for s in range(4):
        env.reset(seed=s)
        hs.append(env.run_scenario.vehicle.heading_deg)
    assert len(set(hs)) == 4 and all(0 <= h < 360 for h in hs)
    hard = CarAlignEnv(budget_s=2.0, difficulty="hard")
    hard.reset(seed=0)
    assert hard.run_scenario.imu.grade == "consumer" and abs(np.degrees(hard.run_scenario.lat_rad)) <= 60
    assert CarAlignEnv(budget_s=2.0, difficulty="easy").scenario.imu.grade == "tactical"
    with pytest.raises(ConfigError, match="difficulty must be one of easy, default, hard"):
        CarAlignEnv(difficulty="insane")


def test_reward_scale_does_not_depend_on_the_budget():
    refs = {b: CarAlignEnv(budget_s=b).heading_ref_deg for b in (20.0, 60.0, 120.0)}
    assert refs[20.0] == refs[60.0] == refs[120.0] == pytest.approx(0.2865, abs=1e-4)


def test_spec_max_episode_steps_is_set():
    env = gym.make("alignlab/CarAlign-v0", budget_s=4.0)
    assert env.spec.max_episode_steps == 120
    env.close()


def test_rotate_in_continuous_mode_is_one_macro_action():
    env = CarAlignEnv(budget_s=30.0, action_mode="continuous")
    env.reset(seed=0)
    *_, info = env.step(np.array([0.0, 0.0, 1.0], dtype=np.float32))
    assert info["action_applied"] == "rotate" and info["periods"] > 1      # a semi-MDP step: several periods
    assert info["t_s"] == pytest.approx(info["periods"] * env.decision_period_s)


# --------------------------------------------------------------------------- state, pickle
def _continue(env, actions):
    out = []
    for a in actions:
        o, r, term, trunc, info = env.step(a)
        out.append((o.tobytes(), r, info["heading_error_deg"]))
        if term or trunc:
            break
    return out


@pytest.mark.parametrize("how", ["pickle", "deepcopy", "state"])
def test_pickle_deepcopy_and_state_continue_bit_identically(how):
    import copy
    import pickle

    env = CarAlignEnv(budget_s=8.0)
    env.reset(seed=4)
    for a in (A["accelerate"], A["accelerate"], A["turn_right"]):
        env.step(a)
    if how == "pickle":
        twin = pickle.loads(pickle.dumps(env))
    elif how == "deepcopy":
        twin = copy.deepcopy(env)
    else:
        twin = CarAlignEnv(budget_s=8.0)
        twin.set_state(env.get_state())
    rest = [A["accelerate"], A["cruise"], A["brake"], A["cruise"], A["hold"]]
    assert _continue(twin, rest) == _continue(env, rest)
    assert twin.np_random.bit_generator.state == env.np_random.bit_generator.state
