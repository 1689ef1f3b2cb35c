"""An episode's output: its result, its meta and the run folder written from them."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from softprio.fileio import atomic_write_text, current_umask, strict_json
from softprio.runs.recorder import save_run
from softprio.scenario import Scenario, dump
from softprio.scenario.build import Episode


@dataclass
class RunResult:
    """A finished episode: arrays (see :class:`Recorder`), meta and summary."""

    arrays: dict[str, np.ndarray]
    meta: dict
    summary: dict


def episode_meta(ep: Episode) -> dict:
    sc, ctrl = ep.scenario, ep.controller
    return {
        "scenario": sc.name,
        "method": sc.tuner.method,
        "level": ctrl.level,
        "dt": ctrl.dt,
        "duration": sc.control.duration,
        "seed": sc.seed,
        "robot": ep.robot.name,
        "joints": ep.robot.joint_names,
        "tasks": ctrl.weight_names,
        "safety": {
            "escape": ctrl.escape,
            "slide": bool(ctrl.sliding),
            "sliding_columns": len(ctrl.sliding),
            "recover": ctrl.recovery is not None,
        },
        "recovery": ctrl.recovery.summary() if ctrl.recovery is not None else None,
        "objectives": [{"name": o.function.name, "type": o.function.kind, "weight": o.weight} for o in ctrl.objectives],
        "constraints": [
            {
                "name": c.function.name,
                "kind": c.kind,
                "bound": c.bound,
                "inflation": c.inflation,
                "gain": c.gain,
                # Rows beyond it (margin > inflation + activation) are out of the QP and report a
                # lower bound of their margin (collision rows: the broad phase's), not the margin.
                "activation": c.activation,
                "type": c.function.kind,
                "frame": getattr(c.function, "frame", None),
                "obstacle": getattr(c.function, "obstacle", None),
            }
            for c in ctrl.constraints
        ],
        "obstacles": {
            k: {
                "radius": o.radius,
                "shape": o.geometry.type,
                "size": None if o.geometry.size is None else list(o.geometry.size),
                "length": o.geometry.length,
                "rotation": [list(r) for r in o.geometry.rotation],
            }
            for k, o in ep.world.obstacles.items()
        },
        "targets": list(ep.world.targets),
    }


def write_run(result: RunResult, scenario: Scenario, out: Path, figures: bool = True) -> None:
    """Write ``run.npz``, ``summary.json``, ``scenario.yaml`` and the figures into ``out``, as a
    whole: they are written into a temporary sibling folder that then replaces ``out``, so a
    reader (or a run killed half-way) never leaves a new run file beside an old summary. Other
    files already in ``out`` (a replay, say) are kept. Leftovers of killed writes are removed."""
    import shutil
    import tempfile

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    for stale in out.parent.glob(f".{out.name}.tmp-*"):  # a killed earlier write
        shutil.rmtree(stale, ignore_errors=True)
    tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.tmp-"))
    tmp.chmod(0o777 & ~current_umask())  # mkdtemp makes 0700
    try:
        save_run(tmp / "run.npz", result.arrays, result.meta)
        atomic_write_text(tmp / "scenario.yaml", dump(scenario))
        atomic_write_text(tmp / "summary.json", strict_json(result.summary))
        if figures:
            from softprio.runs.figures import plot_alpha, plot_objectives

            plot_alpha(result.arrays, result.meta, tmp / "alpha.png")
            plot_objectives(result.arrays, result.meta, tmp / "objectives.png")
            if "loop_time" in result.arrays:  # a run on a robot connection
                from softprio.runs.figures import plot_loop

                plot_loop(result.arrays, result.meta, tmp / "loop.png")
        if out.is_dir():
            ours = {"run.npz", "scenario.yaml", "summary.json", "alpha.png", "objectives.png", "loop.png"}
            for item in out.iterdir():  # keep what is not ours (view.html, notes)
                if item.name not in ours and not item.name.endswith(".tmp"):
                    shutil.move(str(item), tmp / item.name)
            old = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.tmp-old-"))
            old.rmdir()
            out.rename(old)
            tmp.rename(out)
            shutil.rmtree(old, ignore_errors=True)
        else:
            tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
