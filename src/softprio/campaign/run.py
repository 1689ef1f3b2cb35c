"""Run a campaign: every (episode, method) as one task, on Dask distributed or in process.

No lost work: each finished task is written at once as ``episodes/<method>/<episode>.parquet``
(atomically); a re-run with the same ``out`` skips those (per method: adding a method to a
campaign, or changing one, reruns only that method's episodes); a task whose worker dies is
rescheduled by Dask on another worker; an episode that raises is recorded with its error.
Every attempt leaves a marker in ``attempts/`` named with the invocation that made it, so the
summary counts as retried only tasks attempted more than once by one invocation (a lost worker),
not tasks that a resumed invocation finishes.
"""

from __future__ import annotations

import io
import json
import os
import traceback
import uuid
from collections.abc import Callable
from pathlib import Path

import numpy as np
from tqdm import tqdm

from softprio.campaign.spec import CampaignSpec, episode_overrides, episode_seed, learned_weights, training_overrides
from softprio.fileio import atomic_write_bytes, atomic_write_text, strict_json


def task_key(method: str, episode: int) -> str:
    """File-name-safe key of one task."""
    return f"{method}/{episode:05d}"


def run_task(spec_json: str, method: str, episode: int, out: str, invocation: str = "local") -> dict:
    """Run one episode of one method and return its row (never raises: errors are rows)."""
    from softprio.runs import run_episode
    from softprio.scenario import load_scenario

    spec = CampaignSpec.model_validate_json(spec_json)
    marker = Path(out) / "attempts" / f"{method}.{episode:05d}.{invocation}.{uuid.uuid4().hex[:8]}"
    marker.parent.mkdir(parents=True, exist_ok=True)
    marker.write_text(str(os.getpid()))
    row: dict = {"method": method, "episode": episode, "seed": episode_seed(spec, episode), "status": "ok", "error": "",
                 "spec_hash": spec_hash(spec), "method_hash": method_hash(spec, method)}  # fmt: skip
    try:
        scenario_name, overrides = episode_overrides(spec, episode, method, Path(out))
        summary = run_episode(load_scenario(scenario_name, overrides)).summary
        row.update(metrics(summary, spec))
    except Exception as exc:
        row["status"] = "error"
        row["error"] = f"{type(exc).__name__}: {exc}"[:2000]
        row["traceback"] = traceback.format_exc()[-4000:]
    return row


def metrics(summary: dict, spec: CampaignSpec) -> dict:
    """The per-episode numbers of a run summary that the campaign aggregates."""
    # The worst true margin at the ticks and, on kinematic plants, halfway between them.
    margins = [
        min(m for m in (c["min_margin_m"], c.get("min_margin_between_ticks_m")) if m is not None)
        for c in summary["constraints"].values()
        if c["min_margin_m"] is not None
    ]
    # And the robot's collision meshes against the obstacles' centre-measured safety distances:
    # a capsule can keep its own margin while the link mesh it stands for does not.
    mesh = summary.get("mesh", {}).get("min_margin_m")
    if mesh is not None:
        margins.append(mesh)
    worst = min(margins) if margins else float("nan")
    objectives = list(summary["objectives"].values())
    pos = [o["final_error"] for o in objectives if o["type"] == "target_distance"]
    ali = [o["final_error"] for o in objectives if o["type"] == "axis_alignment"]
    s = spec.success
    violated = bool(margins) and worst < -s.max_violation_m
    converged_end = all(p <= s.position_m for p in pos) and all(a <= s.alignment for a in ali)
    ticks = max(summary["ticks"], 1)
    physics = summary.get("physics", {})
    qp, stall = summary["qp"], summary["stall"]
    recovery = summary.get("recovery") or {}
    return {
        "reachable": summary["goal"]["reachable"],
        "escape_ticks": qp["escape_ticks"],
        "max_escape_norm": qp["max_escape_norm"],
        "infeasible_ticks": qp["infeasible_ticks"],
        "infeasible_rows": ", ".join(f"{k} ({v})" for k, v in qp["infeasible_rows"].items()),
        "stall_time_s": stall["time_s"],
        "stalled_at_end": stall["at_end"],
        "recovery_searches": recovery.get("searches", 0),
        "recovery_reached": recovery.get("reached", 0),
        "recovery_time_s": recovery.get("time_s", 0.0),
        "recovery_max_search_s": recovery.get("max_search_s", 0.0),
        "mujoco_min_margin_m": np.nan if physics.get("min_margin_m") is None else physics["min_margin_m"],
        "contact_ticks": physics.get("contact_ticks", 0),
        "min_margin_m": worst,
        "mesh_min_margin_m": np.nan if mesh is None else mesh,
        "violation": violated,
        "success": (not violated) and converged_end,
        "final_position_m": max(pos) if pos else float("nan"),
        "final_alignment": max(ali) if ali else float("nan"),
        "time_to_converge_s": summary["time_to_converge_s"] if summary["time_to_converge_s"] is not None else np.nan,
        "alpha_total_variation": summary["alpha"]["total_variation"],
        "alpha_max_step": summary["alpha"]["max_step"],
        "infeasible_rate": (summary["qp"]["relaxed_ticks"] + summary["qp"]["fallback_ticks"]) / ticks,
        "tick_median_us": summary["timing_us"]["tick"]["median"],
        "implementation": summary["implementation"],
        "joint_limit_excursion": summary.get("joint_limits", {}).get("max_excursion", 0.0),
    }


def _write_row(out: Path, row: dict) -> None:
    import pandas as pd

    buf = io.BytesIO()
    frame = pd.DataFrame([{k: v for k, v in row.items() if k != "traceback"}])
    frame.to_parquet(buf, index=False)
    atomic_write_bytes(out / "episodes" / f"{task_key(row['method'], row['episode'])}.parquet", buf.getvalue())
    if row.get("traceback"):
        atomic_write_text(out / "errors" / f"{row['method']}.{row['episode']:05d}.txt", row["traceback"])


def pending(spec: CampaignSpec, out: Path, episodes: int) -> list[tuple[str, int]]:
    """(method, episode) tasks without a result file yet."""
    return [
        (m, e)
        for e in range(episodes)
        for m in spec.methods
        if not (out / "episodes" / f"{task_key(m, e)}.parquet").is_file()
    ]


def spec_hash(spec: CampaignSpec) -> str:
    """A digest of everything in the spec that changes an episode's result (not the count)."""
    fields = spec.model_dump(mode="json")
    fields.pop("episodes")
    fields.pop("description")
    return _digest(fields)


def method_hash(spec: CampaignSpec, method: str) -> str:
    """A digest of what changes the episodes of one method: the spec without the other
    methods (and without the count and description)."""
    fields = spec.model_dump(mode="json")
    fields.pop("episodes")
    fields.pop("description")
    fields["methods"] = {method: fields["methods"][method]}
    return _digest(fields)


def _digest(fields: dict) -> str:
    import hashlib

    return hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()[:16]


def _recorded_spec(record: dict) -> CampaignSpec | None:
    """The spec a campaign.json was written for (None when it no longer validates)."""
    from pydantic import ValidationError

    fields = {k: v for k, v in record.items() if k not in ("spec_hash", "method_hashes")}
    try:
        return CampaignSpec.model_validate(fields)
    except ValidationError:
        return None


def _delete_method(out: Path, method: str) -> None:
    import shutil

    shutil.rmtree(out / "episodes" / method, ignore_errors=True)
    shutil.rmtree(out / "learned" / method, ignore_errors=True)
    for folder in ("attempts", "errors"):
        for item in (out / folder).glob(f"{method}.*"):
            item.unlink()


def check_resumable(spec: CampaignSpec, out: Path, fresh: bool = False, redo: tuple[str, ...] = ()) -> None:
    """Refuse to mix episodes of two specs in one folder, method by method: the episodes of a
    method whose definition is unchanged (:func:`method_hash`, against the spec recorded in
    campaign.json) are kept and skipped, so a method added to a campaign runs alone; a folder
    holding episodes of a changed or removed method is an error naming them. ``redo`` deletes
    those methods' episodes (and learned weights) first; ``fresh`` deletes every episode."""
    import shutil

    from softprio.errors import ScenarioError

    unknown = sorted(set(redo) - set(spec.methods) - {p.name for p in (out / "episodes").glob("*")})
    if unknown:
        raise ScenarioError(f"--redo names no method of this campaign or folder: {', '.join(unknown)}")
    if fresh:
        for folder in ("episodes", "attempts", "errors", "learned"):
            shutil.rmtree(out / folder, ignore_errors=True)
        return
    for method in redo:
        _delete_method(out, method)
    held = sorted(p.name for p in (out / "episodes").glob("*") if any(p.glob("*.parquet")))
    if not held:
        return
    previous = out / "campaign.json"
    record = json.loads(previous.read_text()) if previous.is_file() else {}
    old = _recorded_spec(record) if record else None
    if old is not None and record.get("spec_hash") != spec_hash(old):
        old = None  # written by another version of the spec schema: cannot tell what changed
    stale = [
        m for m in held
        if old is None or m not in spec.methods or m not in old.methods or method_hash(old, m) != method_hash(spec, m)
    ]  # fmt: skip
    if stale:
        was = record.get("spec_hash")
        raise ScenarioError(
            f"{out} holds episodes of a different campaign spec (hash {was} ≠ {spec_hash(spec)}) for "
            f"{', '.join(stale)}; use --redo {' --redo '.join(stale)} to rerun those methods, another --out, "
            "or --fresh to delete every episode"
        )
    if "method_hashes" not in record:
        _stamp_method_hashes(out, old, record.get("spec_hash"))


def _stamp_method_hashes(out: Path, old: CampaignSpec, old_hash: str | None) -> None:
    """Give the episode files of a folder written before per-method resume their method's hash
    (only rows of the recorded spec, so that the summary keeps them when the spec gains a method)."""
    import pandas as pd

    for path in (out / "episodes").glob("*/*.parquet"):
        frame = pd.read_parquet(path)
        if "method_hash" in frame or (frame["spec_hash"] != old_hash).any():
            continue
        frame["method_hash"] = [method_hash(old, m) for m in frame["method"]]
        buf = io.BytesIO()
        frame.to_parquet(buf, index=False)
        atomic_write_bytes(path, buf.getvalue())


def prepare_learned(spec: CampaignSpec, out: Path, todo: list[tuple[str, int]], progress: bool, client: object) -> None:
    """Learn the weights of every learned method that still has episodes to run, unless the
    folder already holds weights learned for this spec (a resumed campaign reuses them)."""
    from softprio.learning import learn_with, save_learning
    from softprio.runs import run_episode
    from softprio.scenario import load_scenario
    from softprio.tuners.scheduled import ScheduledWeights

    for method in dict.fromkeys(m for m, _ in todo):
        budget = spec.methods[method].learn
        if budget is None:
            continue
        path = learned_weights(out, method)
        if path.is_file() and _learned_for(json.loads(path.read_text()), spec, method):
            continue
        scenario = load_scenario(*training_overrides(spec, method))
        result = learn_with(scenario, budget, progress, client)
        # How the learned weights do on the scene they were trained on, for the report.
        replay = run_episode(scenario, tuner=ScheduledWeights(result.schedule, scenario.control.dt)).summary
        keep = ("success", "min_margin_m", "final_position_m", "final_alignment", "time_to_converge_s")
        on_training = {k: None if v != v else v for k, v in metrics(replay, spec).items() if k in keep}  # NaN: null
        save_learning(result, scenario, path.parent, spec_hash=spec_hash(spec), method=method,
                      method_hash=method_hash(spec, method), budget_episodes=budget.episodes,
                      training_scene=on_training)  # fmt: skip


def _learned_for(saved: dict, spec: CampaignSpec, method: str) -> bool:
    """Whether saved weights were learned for this method as the spec defines it (files from
    before per-method hashes: for exactly this spec)."""
    if "method_hash" in saved:
        return saved["method_hash"] == method_hash(spec, method)
    return saved.get("spec_hash") == spec_hash(spec)


def run_campaign(
    spec: CampaignSpec,
    out: Path,
    episodes: int | None = None,
    workers: int = 2,
    scheduler: str | None = None,
    progress: bool = True,
    on_result: Callable[[dict, object], None] | None = None,
    fresh: bool = False,
    redo: tuple[str, ...] = (),
) -> Path:
    """Run what is not done yet; ``workers=0`` runs in this process. Returns ``out``.

    Every episode file records its method's hash (:func:`method_hash`): episodes of unchanged
    methods are kept, a folder holding episodes of a changed or removed method is refused
    (:func:`check_resumable`); ``redo`` deletes those methods' episodes first, ``fresh=True``
    every episode.
    ``on_result(row, client)`` is called after each result is saved (tests use it to kill a
    worker mid-campaign; ``client`` is None in process).
    """
    n = episodes or spec.episodes
    out.mkdir(parents=True, exist_ok=True)
    check_resumable(spec, out, fresh, tuple(redo))
    record = {**spec.model_dump(mode="json"), "episodes": n, "spec_hash": spec_hash(spec),
              "method_hashes": {m: method_hash(spec, m) for m in spec.methods}}  # fmt: skip
    atomic_write_text(out / "campaign.json", strict_json(record))
    todo = pending(spec, out, n)
    invocation = uuid.uuid4().hex[:8]
    spec_json = spec.model_dump_json()
    if scheduler is None and workers == 0:
        prepare_learned(spec, out, todo, progress, None)
    bar = tqdm(total=len(todo), desc=spec.name, unit="episode", disable=not progress)
    if scheduler is None and workers == 0:
        for method, episode in todo:
            row = run_task(spec_json, method, episode, str(out), invocation)
            _write_row(out, row)
            bar.update()
            if on_result:
                on_result(row, None)
        bar.close()
        return out
    from dask.distributed import Client, as_completed

    from softprio.cluster import local_cluster

    cluster = None
    if scheduler is None:
        cluster = local_cluster(workers)
        client = Client(cluster)
    else:
        client = Client(scheduler)
    try:
        prepare_learned(spec, out, todo, progress, client)
        futures = [
            client.submit(run_task, spec_json, m, e, str(out), invocation, key=f"{m}-{e}-{uuid.uuid4().hex[:6]}")
            for m, e in todo
        ]
        for future in as_completed(futures):
            row = future.result()
            _write_row(out, row)
            bar.update()
            if on_result:
                on_result(row, client)
    finally:
        bar.close()
        client.close()
        if cluster is not None:
            cluster.close()
    return out
