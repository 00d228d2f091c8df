"""Command-line conventions: --version, help on every option, list, schema, init (issue 19 item 4)."""

from __future__ import annotations

import argparse
import copy
import json
from importlib.metadata import version

import jsonschema
import pytest

from alignlab.envs.cli.init import KINDS, scenario_text
from alignlab.envs.cli.main import COMMANDS, build_parser, load_entry_point, main
from alignlab.envs.scenario.file_schema import json_ready, scenario_json_schema, schema_error_path
from alignlab.envs.scenario.schema import builtin_dir, load_scenario, load_toml, validate_scenario
from alignlab.models.errors import ConfigError
from alignlab.models.sensors import catalog


def test_version_is_the_package_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out.split() == ["alignlab", version("alignlab")]


class _RecordingParser(argparse.ArgumentParser):
    """A parser that keeps every argument a command's ``configure`` adds."""

    added: list[argparse.Action]

    def add_argument(self, *a, **k):
        action = super().add_argument(*a, **k)
        if action.dest != "help":  # -h, added by argparse itself
            vars(self).setdefault("added", []).append(action)
        return action


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_every_option_has_help(name):
    p = _RecordingParser(prog=f"alignlab {name}")
    load_entry_point(COMMANDS[name].entry_point)(p)
    missing = [a.dest for a in vars(p).get("added", []) if not a.help or a.help == argparse.SUPPRESS]
    assert not missing, f"alignlab {name}: options without help: {missing}"


def test_top_level_options_have_help():
    text = " ".join(build_parser().format_help().split())
    assert "--version print the version of alignlab and exit" in text


def _list(capsys, what: str) -> list[dict]:
    assert main(["list", what, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["kind"] == what
    return out["items"]


def test_list_grades_gives_every_figure_with_unit_and_source(capsys):
    items = {it["name"]: it for it in _list(capsys, "grades")}
    assert set(items) == set(catalog.CATALOG) | set(catalog.UNITS)      # the classes and the named units
    for name, it in items.items():
        e = catalog.entry(name)
        assert it["source"] and it["description"], name
        for part in ("gyro", "accel"):
            assert {k: v["value"] for k, v in it[part].items()} == e[part], (name, part)
            assert all(v["unit"] for v in it[part].values()), (name, part)
    nav = items["navigation"]
    assert nav["gyro"]["bias_repeatability_dph"] == {"value": 0.01, "unit": "deg/h"}
    assert nav["gyro"]["arw_dpsh"]["unit"] == "deg/sqrt(h)" and nav["accel"]["vrw_ugpsqhz"]["unit"] == "ug/sqrt(Hz)"
    assert nav["north_finding"] and not items["tactical"]["north_finding"]       # the paper's 0.1 deg/h rule
    assert items["stim300"]["kind"] == "unit" and items["stim300"]["bandwidth_hz"] == {"value": 66.0, "unit": "Hz"}


def test_list_strategies_vehicles_manoeuvres_sensors(capsys):
    st = {it["name"]: it for it in _list(capsys, "strategies")}
    assert st["gnss-odometer"]["requires"] == ["gnss", "odometer"] and st["gyrocompass"]["uses_earth_rate"]
    assert all(it["description"] for it in st.values())
    # a description is a whole sentence: not cut at a reference's abbreviation ("(Eq. 45-46)")
    assert all(it["description"].endswith(".") and it["description"].count("(") == it["description"].count(")")
               for it in st.values()), {k: v["description"] for k, v in st.items()}
    assert "(Eq. 45-46)" in st["gnss-inmotion"]["description"]
    veh = {it["name"]: it for it in _list(capsys, "vehicles")}
    assert set(veh) == {"car", "boat", "quadrotor"}
    assert {"name": "heading_deg", "default": 0.0, "ge": -360.0, "le": 360.0} in veh["car"]["options"]
    man = {it["name"]: it for it in _list(capsys, "manoeuvres")}
    assert man["turn"]["keys"] == ["by_deg", "rate_dps"] and "hold_s" in man
    sen = {it["name"] for it in _list(capsys, "sensors")}
    assert sen == {"imu", "gnss", "dual_antenna", "odometer", "dvl", "magnetometer"}
    assert main(["list", "grades"]) == 0                                         # the text form
    text = capsys.readouterr().out
    assert "navigation" in text and "source:" in text and "0.01 deg/h" in text


def _builtin_files():
    return sorted(builtin_dir().rglob("*.toml"))


def test_builtin_scenarios_include_the_paper_suite():
    names = [p.relative_to(builtin_dir()).as_posix() for p in _builtin_files()]
    assert any(n.startswith("paper/") for n in names) and "parked-level.toml" in names


@pytest.fixture(scope="module")
def validator():
    schema = scenario_json_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema, format_checker=jsonschema.Draft202012Validator.FORMAT_CHECKER)


def test_schema_command_prints_the_schema(capsys):
    assert main(["schema"]) == 0
    assert json.loads(capsys.readouterr().out) == json.loads(json.dumps(scenario_json_schema()))


@pytest.mark.parametrize("path", _builtin_files(), ids=lambda p: p.relative_to(builtin_dir()).as_posix())
def test_schema_validates_every_builtin_scenario(validator, path):
    errors = list(validator.iter_errors(json_ready(load_toml(path))))
    assert not errors, f"{path.name}: {schema_error_path(errors[0])}: {errors[0].message}"


BAD = [
    ("site.lat_deg", lambda r: r.setdefault("site", {}).update(lat_deg=100.0)),
    ("strategy.no_such_option", lambda r: r["strategy"].update(no_such_option=1)),
    ("imu.gyro.arw_dpsh", lambda r: r["imu"].setdefault("gyro", {}).update(arw_dpsh=-0.1)),
    ("vehicle.heading_deg", lambda r: r["vehicle"].update(heading_deg=1000.0)),
    ("manoeuvre[0].hold_s", lambda r: r.update(manoeuvre=[{"hold_s": -5.0}])),
    ("manoeuvre[1].turn.by_deg", lambda r: r.update(manoeuvre=[{"hold_s": 5.0},
                                                               {"turn": {"by_deg": "x", "rate_dps": 5.0}}])),
    ("manoeuvre[0].spin", lambda r: r.update(manoeuvre=[{"spin": 1.0}])),
    ("duration_s", lambda r: r.update(duration_s=-1.0)),
    ("colour", lambda r: r.update(colour="red")),
    ("imu.grade", lambda r: r["imu"].update(grade="no-such-grade")),
    ("strategy.method", lambda r: r["strategy"].update(method="no-such-method")),
    ("expect.heading_error_deg_max", lambda r: r.update(expect={"heading_error_deg_max": -1.0})),
]


@pytest.mark.parametrize(("key", "spoil"), BAD, ids=[k for k, _ in BAD])
def test_schema_refuses_a_bad_scenario_with_the_loaders_key_path(validator, key, spoil):
    raw = load_toml(builtin_dir() / "parked-level.toml")
    bad = copy.deepcopy(raw)
    spoil(bad)
    with pytest.raises(ConfigError) as e:
        validate_scenario(bad)
    assert e.value.key == key                                            # what the loader names
    errors = list(validator.iter_errors(json_ready(bad)))
    assert errors, key
    assert schema_error_path(errors[0]) == key                           # what the schema names


@pytest.mark.parametrize("kind", KINDS)
def test_init_writes_a_commented_scenario_that_loads(tmp_path, capsys, validator, kind):
    assert main(["init", kind]) == 0
    text = capsys.readouterr().out
    assert text == scenario_text(kind) and text.count("#") > 10
    p = tmp_path / f"{kind}.toml"
    p.write_text(text, encoding="utf-8")
    sc = load_scenario(p)
    assert sc.vehicle.kind == kind
    assert not list(validator.iter_errors(json_ready(load_toml(p))))


def test_scenarios_lists_descriptions_and_the_paper_suite(capsys):
    assert main(["scenarios", "--json"]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)["scenarios"]}
    assert "parked-level" in rows and "paper/north-speed" in rows
    assert all(r["description"] and r["method"] and r["vehicle"] for r in rows.values())
    assert len(rows) == len(_builtin_files())
    sc = load_scenario("paper/north-speed")                       # a paper/ name runs like any built-in
    assert sc.name and str(sc.source).endswith("paper/north-speed.toml")
    assert main(["scenarios"]) == 0
    text = capsys.readouterr().out
    assert "paper/north-speed" in text and rows["parked-level"]["description"][:40] in " ".join(text.split())


def test_set_changes_one_manoeuvre_by_index():
    from alignlab.envs.scenario.schema import apply_overrides

    raw = {"manoeuvre": [{"hold_s": 5.0}, {"turn": {"by_deg": 90.0, "rate_dps": 10.0}}]}
    out = apply_overrides(copy.deepcopy(raw), ["manoeuvre[1].turn.by_deg=45", "manoeuvre[0].hold_s=7"])
    assert out["manoeuvre"] == [{"hold_s": 7}, {"turn": {"by_deg": 45, "rate_dps": 10.0}}]
    for bad, words in (("manoeuvre[5].hold_s=1", "manoeuvre[5] does not exist (manoeuvre has 2 items)"),
                       ("manoeuvre[0=1", "bad key"), ("site.lat_deg[0]=1", "site.lat_deg is not a list")):
        with pytest.raises(ConfigError) as e:
            apply_overrides(copy.deepcopy(raw) | {"site": {"lat_deg": 1.0}}, [bad])
        assert words in str(e.value), (bad, str(e.value))
    sc = load_scenario("car-multi-position", ["manoeuvre[1].rotate.by_deg=90"])
    assert sc.manoeuvres[1].kind == "rotate" and sc.manoeuvres[1].by_deg == 90.0


def test_run_says_which_gnss_keys_the_preset_filled():
    from alignlab.envs.cli.run import human_summary, preset_filled

    sc = load_scenario("car-gnss-inmotion", ["gnss={horizontal_sigma_m = 0.03}"])
    filled = preset_filled(sc)
    assert filled["preset"] == "sps" and "horizontal_sigma_m" not in filled["keys"]
    assert filled["keys"]["vertical_sigma_m"] == 3.0 and filled["keys"]["correlated_fraction"] == 0.9
    res = {"scenario": "x", "seed": 0, "method": "m", "sensors": {"gnss": {"preset_filled": filled}},
           "final": {"t_s": 1.0, **{f"{a}{k}": None for a in ("heading", "roll", "pitch")
                                    for k in ("_deg", "_error_deg", "_sigma_deg")}}}
    assert "gnss: preset 'sps' filled the keys not set: vertical_sigma_m = 3" in human_summary(res)
    assert preset_filled(load_scenario("parked-level")) == {}


def test_the_full_parser_has_help_on_every_option_of_every_command():
    """The walk over the parser ``alignlab`` runs (every command configured): each argument has help, and
    no option of a usage line escaped the walk (one added through an argument group, say)."""
    import re

    full = build_parser(every=True)
    assert set(full.commands) == set(COMMANDS)
    for name, sp in [("alignlab", full), *full.commands.items()]:
        walked = [a for a in sp.arguments if a.dest != "help"]
        missing = [a.dest for a in walked if not a.help or a.help == argparse.SUPPRESS]
        assert not missing, f"{name}: options without help: {missing}"
        usage = sp.format_usage()
        in_usage = set(re.findall(r"(?<![\w-])(--?[A-Za-z][\w-]*)", usage)) - {"-h", "--help"}
        known = {o for a in walked for o in a.option_strings}
        assert in_usage <= known, f"{name}: options the walk did not see: {in_usage - known}"
