"""Which of a campaign's scenes have a reachable goal, judged for the whole robot.

An episode's own check (:func:`softprio.runs.checks.goal_reachability`) only asks whether the
goal point lies inside a safety distance. Here a scene where *no* method succeeded gets a
posture search (:func:`softprio.runs.reachability.posture_search`) with the campaign's success
tolerances: a scene is counted unreachable only when no method reached its goal and the search
found no posture that meets the tolerances with every constraint kept. Scenes are identified by
what decides reachability — robot, start, world, seed, duration, objectives and constraints —
so methods that share those share the verdict; the search results are kept in
``reachability/`` of the campaign folder and are never recomputed.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict
from pathlib import Path

from softprio.campaign.spec import CampaignSpec, episode_overrides
from softprio.fileio import atomic_write_text, strict_json
from softprio.scenario import Scenario, load_scenario

#: Written in the campaign folder: per (method, episode) row, whether its goal counts as reachable.
VERDICTS = "reachability/verdicts.json"


#: Fields of objectives and constraints that change how a controller pursues them, not where
#: the goals and the safety distances are: left out of :func:`scene_key`.
_PURSUIT = ("weight", "tolerance", "form", "gain", "inflation", "activation", "separation_time")


def scene_key(scenario: Scenario) -> str:
    """A digest of what decides whether the scenario's goals can be reached: robot, start,
    world, seed, duration, the objectives' frames and targets and the constraints' bounds."""
    dump = scenario.model_dump(mode="json")
    fields = {k: dump[k] for k in ("robot", "start", "world", "seed")}
    for part in ("objectives", "constraints"):
        fields[part] = [{k: v for k, v in item.items() if k not in _PURSUIT} for item in dump[part]]
    fields["duration"] = dump["control"]["duration"]
    return hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()[:16]


def _search(scenario: Scenario, spec: CampaignSpec) -> dict:
    from softprio.runs.reachability import posture_search
    from softprio.scenario import build_episode

    ep = build_episode(scenario)
    ep.controller.bind(ep.world.scene(0.0))
    s = spec.success
    result = posture_search(ep, ep.world.scene(scenario.control.duration), s.position_m, s.alignment, s.max_violation_m)
    return asdict(result)


def check_reachability(spec: CampaignSpec, out: Path, progress: bool = False) -> dict[str, bool]:
    """Judge every completed row of the campaign in ``out`` and write :data:`VERDICTS`;
    returns "method/episode" → reachable. Searches only the scenes where no method succeeded and
    the goal point is outside every safety distance."""
    from softprio.campaign.summary import load_rows

    frame = load_rows(out)
    if frame.empty:
        return {}
    frame = frame[(frame["status"] == "ok") & (frame["episode"] < spec.episodes) & frame["method"].isin(spec.methods)]
    keys = {}
    for method, episode in zip(frame["method"], frame["episode"], strict=True):
        name, overrides = episode_overrides(spec, int(episode), method, out)
        keys[(method, int(episode))] = (name, overrides, scene_key(load_scenario(name, overrides)))
    groups: dict[str, list] = {}
    for (method, episode), success, point in zip(
        zip(frame["method"], frame["episode"].astype(int), strict=True), frame["success"], frame["reachable"],
        strict=True,
    ):  # fmt: skip
        groups.setdefault(keys[(method, episode)][2], []).append((method, episode, bool(success), bool(point)))
    folder = out / "reachability"
    folder.mkdir(exist_ok=True)
    reached: dict[str, bool] = {}
    todo = [k for k, rows in groups.items() if not any(r[2] for r in rows) and any(r[3] for r in rows)]
    for i, key in enumerate(todo):
        path = folder / f"{key}.json"
        if not path.is_file():
            method, episode = next((r[0], r[1]) for r in groups[key] if r[3])
            name, overrides, _ = keys[(method, episode)]
            result = {"episode": episode, "method": method, **_search(load_scenario(name, overrides), spec)}
            atomic_write_text(path, strict_json(result))
            if progress:
                print(f"reachability {i + 1}/{len(todo)}: episode {episode} ({method}): "
                      f"{'posture found' if result['found'] else 'no posture found'}", flush=True)  # fmt: skip
        record = json.loads(path.read_text())
        reached[key] = bool(record["found"]) or bool(record["skipped"])
    verdicts = {
        f"{method}/{episode}": point and (any(r[2] for r in groups[key]) or reached.get(key, True))
        for key, rows in groups.items()
        for method, episode, _, point in rows
    }
    atomic_write_text(out / VERDICTS, strict_json(verdicts))
    return verdicts
