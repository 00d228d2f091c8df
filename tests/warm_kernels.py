"""Compile the numba kernels into the test session's fresh cache before the xdist workers start.

``tests/conftest.py`` gives each test session a fresh numba cache; every process that needs a kernel
before another has written it compiles its own copy (about 40 s of the car, filter, boat and quadrotor
kernels on the 2-core machine), and at the start of a ``-n 2`` session the two workers, and the
process pools some tests start, all do.  ``python -m tests.warm_kernels GROUP`` runs short built-in
scenarios that call the kernels of GROUP (``car``: the car, the truth, the sensors and the filter;
``sea-air``: the boat and the quadrotor), so that the workers load them from the cache instead.
"""

from __future__ import annotations

import sys

#: short runs that between them call every kernel of a group (all strategies' filters on the car)
GROUPS = {
    "car": (("car-gnss-odometer", ["duration_s=20"]), ("car-multi-position", ["duration_s=20"]),
            ("car-gnss-inmotion", ["duration_s=20"])),
    "sea-air": (("boat-moored-typical", ["duration_s=20"]), ("quad-hover-typical", ["duration_s=20"]),
                ("marine/workboat-underway-rtk", ["duration_s=20"])),
}


def warm(group: str) -> None:
    from alignlab.envs.run.runner import Run
    from alignlab.envs.scenario.schema import builtin_dir, load_scenario

    for name, sets in GROUPS[group]:
        src = str(builtin_dir() / f"{name}.toml") if "/" in name else name  # marine/: a folder, not a name
        Run(load_scenario(src, sets, None), 0, None).run()


if __name__ == "__main__":
    warm(sys.argv[1])
