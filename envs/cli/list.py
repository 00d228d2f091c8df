"""``alignlab list strategies|grades|vehicles|manoeuvres|sensors [--json]``: what a scenario can name.

Each item has a one-line description and its key figures: a strategy its needs (aiding sections, the
Earth rate) and options; an IMU grade or named unit (``[imu] grade``) every catalog figure with its
unit and the public source it comes from (:mod:`alignlab.models.sensors.catalog`); a vehicle kind its
``[vehicle]`` options; a manoeuvre its keys; a sensor section its keys and defaults.  ``--json``
prints ``{"kind": ..., "items": [{"name", "description", ...}, ...]}``.
"""

from __future__ import annotations

import argparse
import inspect
import json
import re
from typing import Any

from alignlab.envs.cli.output import EXIT_OK, dumps

KINDS = ("strategies", "grades", "vehicles", "manoeuvres", "sensors")

VEHICLE_DESCRIPTIONS = {
    "car": "a four-wheeled car (MuJoCo), parked or driven; engine idle, road roughness, slopes",
    "boat": "a displacement boat (MuJoCo) on waves, current and wind; moored or drifting",
    "quadrotor": "a quadrotor (MuJoCo) hovering or on the ground; rotor vibration, wind and gusts",
}


def configure(p: argparse.ArgumentParser) -> None:
    """The options of ``alignlab list`` and its handler."""
    p.add_argument("what", choices=KINDS, help="what to list: " + ", ".join(KINDS))
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_list)


def _first_sentence(doc: str | None) -> str:
    text = " ".join((doc or "").strip().split("\n\n")[0].split())
    if text.startswith("``") and ":" in text[:40]:  # "``name``: what it does"
        text = text.split(":", 1)[1].strip()
    # the first ". " that ends a sentence: not the abbreviations of a reference ("Eq. 45", "e.g. x")
    end = next((m.start() for m in _SENTENCE_END.finditer(text)), -1)
    return (text if end < 0 else text[:end + 1]).rstrip()


_SENTENCE_END = re.compile(r"(?<!\bEq)(?<!\bEqs)(?<!\be\.g)(?<!\bi\.e)(?<!\bcf)(?<!\bvs)(?<!\bsec)(?<!\bch)(?<!\bFig)\. ")


def _field(name: str, f: Any) -> dict:
    """An option of a pydantic model: its default, constraints and description."""
    out: dict[str, Any] = {"name": name}
    if not f.is_required():
        d = f.get_default(call_default_factory=True)
        out["default"] = list(d) if isinstance(d, tuple) else d
    else:
        out["required"] = True
    for m in f.metadata:
        for attr in ("ge", "gt", "le", "lt"):
            v = getattr(m, attr, None)
            if v is not None:
                out[attr] = v
    if f.description:
        out["description"] = f.description
    return out


def strategies() -> list[dict]:
    from alignlab.estimator.alignment.strategies import STRATEGIES, available

    out = []
    for name in available():
        cls = STRATEGIES[name]
        out.append({"name": name, "description": _first_sentence(cls.__doc__), "requires": list(cls.requires),
                    "uses_earth_rate": bool(cls.uses_earth_rate),
                    "options": [_field(k, f) for k, f in cls.Options.model_fields.items()]})
    return out


def grades() -> list[dict]:
    from alignlab.models.sensors import catalog

    out = []
    for name in (*catalog.GRADES, *catalog.UNITS):
        e = catalog.entry(name)
        item: dict[str, Any] = {"name": name, "kind": "class" if name in catalog.CATALOG else "unit",
                                "description": catalog.DESCRIPTIONS.get(name, ""),
                                "source": catalog.SOURCES.get(name, ""),
                                "north_finding": catalog.is_north_finding(e["gyro"]["bias_repeatability_dph"])}
        for k, v in e.items():
            if k not in ("gyro", "accel"):
                item[k] = {"value": v, "unit": catalog.unit_of(k)} if catalog.unit_of(k) else v
        for part in ("gyro", "accel"):
            item[part] = {k: {"value": v, "unit": catalog.unit_of(k)} for k, v in e[part].items()}
        out.append(item)
    return out


def vehicles() -> list[dict]:
    from alignlab.models.vehicles.options import VEHICLE_OPTIONS

    return [{"name": kind, "description": VEHICLE_DESCRIPTIONS.get(kind, ""),
             "options": [_field(k, f) for k, f in model.model_fields.items() if k != "kind"]}
            for kind, model in VEHICLE_OPTIONS.items()]


def manoeuvres() -> list[dict]:
    from alignlab.envs.scenario.file_schema import _MANOEUVRE_TYPES
    from alignlab.models.vehicles.manoeuvres import _SUBKEYS, KEYS

    return [{"name": k, "description": _MANOEUVRE_TYPES[k][1],
             "keys": list(_SUBKEYS.get(k, ())) or [k],
             "example": f"{k} = 60" if k.endswith("_s") else
             f"{k} = {{ {', '.join(f'{s} = ...' for s in _SUBKEYS[k])} }}"} for k in KEYS]


def sensors() -> list[dict]:
    from alignlab.models.sensors.config import AIDING_SECTIONS, MODELS
    from alignlab.models.sensors.imu_config import ImuConfig

    out = [{"name": "imu", "section": "[imu]", "description": "the inertial measurement unit (required): a grade "
            "or named unit (alignlab list grades), the output rate, gyro and accel tables",
            "options": [_field(k, f) for k, f in ImuConfig.model_fields.items()]}]
    for s in AIDING_SECTIONS:
        m = MODELS[s]
        out.append({"name": s, "section": f"[{s}]", "description": _first_sentence(inspect.getdoc(m)),
                    "options": [_field(k, f) for k, f in m.model_fields.items()]})
    return out


_LISTS = {"strategies": strategies, "grades": grades, "vehicles": vehicles, "manoeuvres": manoeuvres,
          "sensors": sensors}


def _figure(d: dict) -> str:
    return f"{d['value']:g} {d['unit']}"


def format_items(what: str, items: list[dict]) -> str:
    """The list as text: one line per item, then its key figures indented."""
    lines = []
    for it in items:
        lines.append(f"{it['name']:16s} {it['description']}")
        if what == "strategies":
            needs = ", ".join(f"[{s}]" for s in it["requires"]) or "IMU only"
            opts = ", ".join(o["name"] for o in it["options"]) or "none"
            lines.append(f"{'':16s}   needs {needs}; Earth rate {'yes' if it['uses_earth_rate'] else 'no'}; "
                         f"options: {opts}")
        elif what == "grades":
            g, a = it["gyro"], it["accel"]
            lines.append(f"{'':16s}   gyro bias {_figure(g['bias_repeatability_dph'])} turn-on, "
                         f"{_figure(g['bias_instability_dph'])} in-run, ARW {_figure(g['arw_dpsh'])}; "
                         f"accel bias {_figure(a['bias_repeatability_mg'])}, VRW {_figure(a['vrw_ugpsqhz'])}; "
                         f"{'North finding' if it['north_finding'] else 'not North finding'}")
            lines.append(f"{'':16s}   source: {it['source']}")
        elif what == "manoeuvres":
            lines.append(f"{'':16s}   [[manoeuvre]] {it['example']}")
        else:
            opts = ", ".join(f"{o['name']}" + (f" = {json.dumps(o['default'])}" if "default" in o else "")
                             for o in it["options"])
            lines.append(f"{'':16s}   {opts}")
    return "\n".join(lines)


def cmd_list(args: argparse.Namespace) -> int:
    """Print the list (text, or one JSON object with ``--json``)."""
    items = _LISTS[args.what]()
    if args.json:
        print(dumps({"kind": args.what, "items": items}))
    else:
        print(format_items(args.what, items))
    return EXIT_OK
