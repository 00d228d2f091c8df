"""The ``alignlab`` command line (DESIGN.md "Command line").

Results go to stdout (``--json``: exactly one JSON object); progress and
messages go to stderr.  Exit status: 0 done, 1 an expectation failed, 2 bad
input (one line naming the file and the key, nothing written); 141 (128 + SIGPIPE) when the reader
of stdout went away (``alignlab budget ... | head -1``), quietly.

The commands are a table (:data:`COMMANDS`) of names, one-line helps and ``"module:function"``
entry points, as gymnasium registers its environments: building the top-level parser needs only
the names and helps, so ``alignlab --help`` imports no command module; the module of a command
(``alignlab.envs.cli.<name>``) is imported when that command runs or its ``--help`` is asked, and
its ``configure(parser)`` adds the command's options and handler (``parser.set_defaults(func=...)``).
"""

from __future__ import annotations

import argparse
import gc
import importlib
import os
import sys
from collections.abc import Sequence
from typing import NamedTuple

from alignlab.envs.cli.output import EXIT_BAD_INPUT, EXIT_BROKEN_PIPE
from alignlab.models.errors import ConfigError


class Command(NamedTuple):
    """A sub-command: its one-line help, and the ``"module:function"`` that configures its parser."""

    help: str
    entry_point: str


#: the sub-commands, in the order ``alignlab --help`` lists them
COMMANDS: dict[str, Command] = {
    "run": Command("run a scenario (or a Monte Carlo of it)", "alignlab.envs.cli.run:configure"),
    "demo": Command("the main job on built-in defaults", "alignlab.envs.cli.demo:configure"),
    "bench": Command("speed and memory figures", "alignlab.envs.cli.bench:configure"),
    "review": Command("summarise, compare, plot or repair MCAP logs", "alignlab.envs.cli.review:configure"),
    "rerun": Command("re-run the scenario a log holds and say whether it reproduces",
                     "alignlab.envs.cli.rerun:configure"),
    "scenarios": Command("list the built-in scenarios", "alignlab.envs.cli.scenarios:configure"),
    "replay": Command("run a strategy on recorded IMU data (PSINS, CSV, alignlab MCAP)",
                      "alignlab.envs.cli.replay:configure"),
    "realism": Command("compare a real IMU recording with a simulated scenario (PSD bands, Allan, steps)",
                       "alignlab.envs.cli.realism:configure"),
    "budget": Command("the paper's rules for a scenario (no simulation)", "alignlab.envs.cli.budget:configure"),
    "suite": Command("run scenario regression suites ([expect] sections)", "alignlab.envs.cli.suite:configure"),
    "recommend": Command("rank the alignment strategies for a scenario's sensors and constraints",
                         "alignlab.envs.cli.recommend:configure"),
    "search": Command("search manoeuvre plans (heuristic optimizer) against the baselines",
                      "alignlab.envs.cli.search:configure"),
    "list": Command("list strategies, IMU grades, vehicles, manoeuvres or sensors with their figures",
                    "alignlab.envs.cli.list:configure"),
    "schema": Command("print the JSON Schema of the scenario format", "alignlab.envs.cli.schema:configure"),
    "report": Command("write one self-contained HTML page from run logs, Monte Carlo and suite results",
                      "alignlab.envs.cli.report:configure"),
    "init": Command("print a commented scenario for a vehicle kind (alignlab init car > my.toml)",
                    "alignlab.envs.cli.init:configure"),
    "completion": Command("print a shell completion script (bash, zsh or tcsh; eval it or install it)",
                          "alignlab.envs.cli.completion:configure"),
}


def package_version() -> str:
    """The installed version of the ``alignlab`` distribution (``alignlab --version``)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("alignlab")
    except PackageNotFoundError:  # run from a source tree that is not installed
        return "unknown"


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit status 2; :attr:`arguments` keeps the actions added (the
    completion script reads them), :attr:`commands` the sub-parsers by name (the top-level parser's)."""

    def __init__(self, *a, **k):
        self.arguments: list[argparse.Action] = []
        self.commands: dict[str, argparse.ArgumentParser] = {}
        super().__init__(*a, **k)

    def add_argument(self, *a, **k):  # noqa: D102
        action = super().add_argument(*a, **k)
        self.arguments.append(action)
        return action

    def error(self, message: str):  # noqa: D102
        # "alignlab: ..." for the top-level parser, "alignlab run: ..." for a command's (the prefix once)
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: {message}\n")


class _VersionAction(argparse.Action):
    """``--version``: the installed version, looked up only when asked (importlib.metadata reads the
    distribution's metadata: ~20-40 ms of every command's start-up otherwise, ``python -X importtime``)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings=option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        sys.stdout.write(f"alignlab {package_version()}\n")   # on stdout, as argparse's version action
        parser.exit()


def load_entry_point(entry_point: str):
    """The function named by ``"package.module:function"`` (its module imported now)."""
    module, _, name = entry_point.partition(":")
    return getattr(importlib.import_module(module), name)


def build_parser(command: str | None = None, every: bool = False) -> argparse.ArgumentParser:
    """The ``alignlab`` parser; only ``command``'s sub-parser is configured (its module imported), or
    every command's with ``every`` (the shell completion script needs them all).

    Every sub-command is listed with its help, so the top-level usage, ``--help`` and the
    "invalid choice" error are those of the full parser.
    """
    p = _Parser(prog="alignlab", description="A testbed for inertial navigation alignment.")
    p.add_argument("--version", action=_VersionAction, help="print the version of alignlab and exit")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, cmd in COMMANDS.items():
        sp = sub.add_parser(name, help=cmd.help)
        p.commands[name] = sp
        if every or name == command:
            load_entry_point(cmd.entry_point)(sp)
    return p


def _command_of(argv: Sequence[str]) -> str | None:
    """The sub-command named on a command line: its first word that is not an option."""
    return next((a for a in argv if not a.startswith("-")), None)


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``alignlab ARGV...`` (default ``sys.argv[1:]``) and return the exit status."""
    as_program = argv is None          # the console script: the process ends with the command
    argv = list(sys.argv[1:] if argv is None else argv)
    # start-up of the program: no cyclic garbage collection while the command's modules are imported
    # (numpy, MuJoCo, pydantic's models: ~0.1 s of collections of objects that live as long as the
    # process, measured with gc.callbacks on `run parked-level`), and those objects are left out of
    # later collections (gc.freeze).  Not when called from Python (a test calls main() many times).
    collect = as_program and gc.isenabled()
    if collect:
        gc.disable()
    try:
        parser = build_parser(_command_of(argv))
        args = parser.parse_args(argv)
    finally:
        if collect:
            gc.freeze()
            gc.enable()
    try:
        code = int(args.func(args))
        sys.stdout.flush()  # a closed pipe shows here, inside the handler below
        return code
    except BrokenPipeError:
        _quiet_broken_pipe()
        return EXIT_BROKEN_PIPE
    except ConfigError as e:
        print(prefixed(args.command, str(e)), file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("alignlab: interrupted", file=sys.stderr)
        return 130


def prefixed(command: str, message: str) -> str:
    """``alignlab COMMAND: message``, the prefix once: a message of a library function that already names the
    command (``suite: ...``) is not prefixed twice (``alignlab suite: suite: ...``)."""
    for head in (f"alignlab {command}: ", f"{command}: "):
        if message.startswith(head):
            message = message[len(head):]
            break
    return f"alignlab {command}: {message}"


def _quiet_broken_pipe() -> None:
    """The reader of stdout went away (``alignlab budget ... | head -1``): exit quietly, as a tool killed by
    SIGPIPE does.  stdout is pointed at /dev/null so that the interpreter's final flush does not
    print "Exception ignored ... BrokenPipeError" (the recipe of the Python ``signal`` docs)."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # stdout without a file descriptor (captured in a test): nothing to flush
        pass


if __name__ == "__main__":
    sys.exit(main())
