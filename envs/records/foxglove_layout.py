"""A Foxglove layout for alignlab logs (``alignlab review LOG.mcap --foxglove-layout OUT.json``).

Import the file in Foxglove (Layouts, "Import from file..."), then open the log.  The layout names only
topics the log has (:func:`layout_for`): a 3D panel following the vehicle (truth ``base_link`` and the
estimate ``base_link_estimate``, the sensor frames of ``/frames``), a map with the GNSS fixes, the true and
the estimated positions, one plot per angle of its error with the +-3 sigma envelope
(``/estimate/attitude.<angle>_3sigma_deg`` and its ``@negative``), a plot of the one-sigma convergence,
one plot per aid of the filter's innovations with +-3 predicted sigma (``/estimate/innovations/<kind>``),
and the events and the final result.  docs/foxglove.md says what each panel shows.
"""

from __future__ import annotations

import re
from collections.abc import Iterable

from alignlab.envs.records import writer as rec

#: the panels' ids: Foxglove's "<PanelType>!<id>" form
_3D, _MAP, _SIGMA, _EVENTS, _RESULT = "3D!alignlab", "Map!alignlab", "Plot!sigma", "RawMessages!events", \
    "RawMessages!result"
_ANGLES = ("heading", "roll", "pitch")
_COLOURS = {"error": "#1f77b4", "plus": "#d62728", "minus": "#d62728"}
#: one colour per component of an innovation (its +-3 sigma lines in the same colour)
_COMPONENT_COLOURS = ("#1f77b4", "#2ca02c", "#9467bd")


def _plot(title: str, paths: list[tuple[str, str, str | None]]) -> dict:
    return {"title": title, "paths": [{"value": v, "enabled": True, "timestampMethod": "receiveTime", "label": lab,
                                       **({"color": c} if c else {})} for v, lab, c in paths],
            "showXAxisLabels": True, "showYAxisLabels": True, "showLegend": True, "legendDisplay": "floating",
            "showPlotValuesInLegend": False, "isSynced": True, "xAxisVal": "timestamp", "sidebarDimension": 240}


def layout_for(topics: Iterable[str]) -> dict:
    """The layout (a JSON-able dict in Foxglove's layout format) for a log with ``topics``."""
    have = set(topics)
    config: dict[str, dict] = {}
    tiles: list[str] = []
    if rec.TOPIC_TRUTH_POSE in have or rec.TOPIC_ESTIMATE_POSE in have:
        config[_3D] = {
            "followMode": "follow-pose", "followTf": rec.BODY_FRAME,
            "scene": {"enableStats": False, "transforms": {"showLabel": True, "axisScale": 1.0}},
            "cameraState": {"distance": 12.0, "perspective": True, "phi": 60.0, "thetaOffset": 45.0,
                            "targetOffset": [0, 0, 0], "target": [0, 0, 0], "targetOrientation": [0, 0, 0, 1],
                            "fovy": 45.0, "near": 0.5, "far": 5000.0},
            "transforms": {f"frame:{f}": {"visible": True} for f in (rec.BODY_FRAME, rec.ESTIMATE_BODY_FRAME)},
            "topics": {t: {"visible": True, **({"type": "axis", "axisScale": 2.0} if t.endswith("/pose") else {})}
                       for t in (rec.TOPIC_TRUTH_POSE, rec.TOPIC_ESTIMATE_POSE) if t in have},
            "layers": {"grid": {"layerId": "foxglove.Grid", "visible": True, "frameLocked": True, "label": "Grid",
                                "instanceId": "grid", "size": 50, "divisions": 50, "lineWidth": 1,
                                "color": "#248eff", "position": [0, 0, 0], "rotation": [0, 0, 0], "order": 1}},
        }
        tiles.append(_3D)
    fixes = [t for t in ("/sensors/gnss", rec.TOPIC_TRUTH_FIX, rec.TOPIC_ESTIMATE_FIX) if t in have]
    if fixes:
        config[_MAP] = {"layer": "map", "zoomLevel": 19, "maxNativeZoom": 18, "disabledTopics": [],
                        "customTileUrl": "", "followTopic": rec.TOPIC_TRUTH_FIX if rec.TOPIC_TRUTH_FIX in have
                        else fixes[0],
                        "topicColors": {t: c for t, c in zip(fixes, ("#ff7f0e", "#2ca02c", "#1f77b4"), strict=False)}}
        tiles.append(_MAP)
    if rec.TOPIC_ATTITUDE in have:
        a = rec.TOPIC_ATTITUDE
        for angle in _ANGLES:
            pid = f"Plot!{angle}"
            config[pid] = _plot(f"{angle} error with +-3 sigma (deg)", [
                (f"{a}.{angle}_error_deg", f"{angle} error", _COLOURS["error"]),
                (f"{a}.{angle}_3sigma_deg", "+3 sigma", _COLOURS["plus"]),
                (f"{a}.{angle}_3sigma_deg.@negative", "-3 sigma", _COLOURS["minus"])])
            tiles.append(pid)
        config[_SIGMA] = _plot("one-sigma convergence (deg)",
                               [(f"{a}.{angle}_sigma_deg", f"{angle} sigma", None) for angle in _ANGLES])
        tiles.append(_SIGMA)
    for topic in innovation_topics(have):
        kind = topic.rsplit("/", 1)[1].replace("_", "-")
        unit = rec.INNOVATION_UNITS.get(kind, "")
        paths = []
        for i in range(rec.INNOVATION_DIMS.get(kind, 1)):
            c = _COMPONENT_COLOURS[i % len(_COMPONENT_COLOURS)]
            paths += [(f"{topic}.z[{i}]", f"z[{i}]", c), (f"{topic}.sigma3[{i}]", f"+3 sigma[{i}]", c),
                      (f"{topic}.sigma3[{i}].@negative", f"-3 sigma[{i}]", c)]
        pid = f"Plot!innovation_{topic.rsplit('/', 1)[1]}"
        config[pid] = _plot(f"{kind} innovation with +-3 predicted sigma ({unit})" if unit else
                            f"{kind} innovation with +-3 predicted sigma", paths)
        tiles.append(pid)
    if rec.TOPIC_EVENTS in have:
        config[_EVENTS] = {"topicPath": rec.TOPIC_EVENTS, "diffEnabled": False, "diffMethod": "custom",
                           "diffTopicPath": "", "showFullMessageForDiff": False, "expansion": "all"}
        tiles.append(_EVENTS)
    if rec.TOPIC_RESULT in have:
        config[_RESULT] = {"topicPath": rec.TOPIC_RESULT, "diffEnabled": False, "diffMethod": "custom",
                           "diffTopicPath": "", "showFullMessageForDiff": False, "expansion": "all"}
        tiles.append(_RESULT)
    return {"configById": config, "globalVariables": {}, "userNodes": {}, "playbackConfig": {"speed": 1.0},
            "layout": _mosaic(tiles)}


def innovation_topics(topics: Iterable[str]) -> list[str]:
    """The innovation topics (``/estimate/innovations/<kind>``) among ``topics``, sorted."""
    return sorted(t for t in topics if t.startswith(rec.TOPIC_INNOVATIONS + "/"))


def _mosaic(tiles: list[str]) -> dict | str | None:
    """A balanced mosaic tree: the 3D and map views on the left half, the plots on the right."""
    if not tiles:
        return None
    views = [t for t in tiles if t in (_3D, _MAP)]
    rest = [t for t in tiles if t not in views]
    if views and rest:
        return {"direction": "row", "first": _split(views, "column"), "second": _split(rest, "column"),
                "splitPercentage": 45}
    return _split(tiles, "column")


def _split(tiles: list[str], direction: str) -> dict | str:
    if len(tiles) == 1:
        return tiles[0]
    k = len(tiles) // 2
    other = "row" if direction == "column" else "column"
    return {"direction": direction, "first": _split(tiles[:k], other), "second": _split(tiles[k:], other),
            "splitPercentage": 100.0 * k / len(tiles)}


_TOPIC_RE = re.compile(r"^(/[^.\s]+)")


def topics_named(layout: dict) -> set[str]:
    """Every topic a layout names (plot paths, topic keys and topic paths of its panels)."""
    out: set[str] = set()
    for cfg in layout.get("configById", {}).values():
        for p in cfg.get("paths", []):
            m = _TOPIC_RE.match(p["value"])
            if m:
                out.add(m.group(1))
        out.update(cfg.get("topics", {}))
        out.update(cfg.get("topicColors", {}))
        for k in ("topicPath", "followTopic"):
            if cfg.get(k):
                out.add(cfg[k])
    return out
