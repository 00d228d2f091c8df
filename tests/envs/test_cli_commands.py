"""The command table of ``alignlab``: names and helps only at the top, a command's module on demand."""

from __future__ import annotations

import argparse
import ast
import subprocess
import sys
import textwrap

import pytest

from alignlab.envs.cli.main import COMMANDS, build_parser, load_entry_point, main

_MODULES_AFTER = """
import sys
from alignlab.envs.cli.main import main
try:
    main({argv!r})
except SystemExit as e:
    code = e.code
print("CODE", code)
print("MODULES", sorted(m for m in sys.modules if m.startswith("alignlab.")))
"""


def _modules_after(argv: list[str]) -> tuple[int, list[str], str]:
    p = subprocess.run([sys.executable, "-c", textwrap.dedent(_MODULES_AFTER.format(argv=argv))],
                       capture_output=True, text=True, timeout=300)
    lines = dict(line.split(" ", 1) for line in p.stdout.splitlines() if line.startswith(("CODE", "MODULES")))
    return int(lines["CODE"]), ast.literal_eval(lines["MODULES"]), p.stdout


def test_top_level_help_imports_no_command_module():
    code, mods, out = _modules_after(["--help"])
    assert code == 0
    flat = " ".join(out.split())
    for name, cmd in COMMANDS.items():                         # every command listed with its one-line help
        assert f"{name} {cmd.help}" in flat, name
    assert mods == ["alignlab.envs", "alignlab.envs.cli", "alignlab.envs.cli.main", "alignlab.envs.cli.output",
                    "alignlab.models", "alignlab.models.errors"]


def test_a_command_help_imports_that_command_only():
    code, mods, out = _modules_after(["budget", "--help"])
    assert code == 0 and "usage: alignlab budget" in out and "--json" in out
    commands = sorted(m for m in mods if m.startswith("alignlab.envs.cli.") and m.split(".")[-1] in COMMANDS)
    assert commands == ["alignlab.envs.cli.budget"]
    assert "alignlab.envs.run.runner" not in mods               # budget simulates nothing


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_every_entry_point_configures_its_parser(name):
    cmd = COMMANDS[name]
    module, _, function = cmd.entry_point.partition(":")
    assert module == f"alignlab.envs.cli.{name}" and function == "configure"
    p = argparse.ArgumentParser(prog=f"alignlab {name}")
    load_entry_point(cmd.entry_point)(p)
    assert callable(p.get_default("func"))
    # the full parser routes the command to the same handler
    args = build_parser(name).parse_args([name] + _minimal_args(name))
    assert args.command == name and args.func is p.get_default("func")


def _minimal_args(name: str) -> list[str]:
    return {"run": ["s.toml"], "review": ["a.mcap"], "rerun": ["a.mcap"], "replay": ["a.imu"], "realism": ["a.imu", "s.toml"], "budget": ["s.toml"],
            "suite": ["paper"], "recommend": ["s.toml"], "search": ["s.toml"], "list": ["grades"], "report": ["a.mcap", "-o", "r.html"],
            "init": ["car"], "completion": ["bash"]}.get(name, [])


def test_unknown_command_lists_every_command(capsys):
    with pytest.raises(SystemExit) as e:
        main(["bogus"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("alignlab: argument command: invalid choice: 'bogus'")   # the prefix once
    assert all(f"'{n}'" in err for n in COMMANDS)
