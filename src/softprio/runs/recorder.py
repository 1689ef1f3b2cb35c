"""One row per tick, preallocated; saved atomically as a NumPy ``.npz`` run file."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from softprio.controller import TickOutput
from softprio.fileio import atomic_write_bytes, strict_json

#: Integer codes of the tuner status column.
STATUS_CODES = {"optimal": 0, "relaxed": 1, "fallback": 2, "fixed": 3, "bo": 4, "held": 5, "escape": 6}


class Recorder:
    """Arrays of shape (ticks, ...) filled by :meth:`record`.

    Columns: ``t`` [s], ``q`` (the configuration, nq entries: [rad] or [m], a continuous joint as
    (cos θ, sin θ); :meth:`Robot.joint_positions` gives angles), ``v`` [rad/s], ``command`` ([rad/s²] or [rad/s]),
    ``alpha``, ``g_o`` (objective values), ``objective_error`` (distance [m], g+1, ... against
    the true scene), ``objective_error_measured`` (the same as the controller measured it),
    ``g_c`` (constraint values as the controller measured them), ``margin`` (b − g from
    the measured scene), ``margin_true`` (b − g from the true scene), ``status``
    (:data:`STATUS_CODES`), ``slack``, ``solve_time`` [s], ``tick_time`` [s],
    ``scene_fallback`` (bool), ``obstacles`` and ``targets`` (true positions [m]),
    ``escape_norm`` (‖δ‖ of the escape correction, 0 when none [rad/s², rad/s]),
    ``recovering`` (bool: the stall recovery drove the tick, softprio.recovery).
    ``infeasible_rows`` counts, per row name, the ticks on which that row needed slack;
    ``loosened_ticks`` the ticks that gave up a speed-dependent separation (TuningResult.loosened_rows).

    ``extra`` adds columns by name and per-tick shape, filled from :meth:`record`'s
    ``extra``: on MuJoCo ``mujoco_margin`` [m] (per constraint), ``mesh_clearance`` [m]
    (per obstacle), ``contacts``, ``applied_torque`` [N·m] and ``physics_time`` (the wall time
    [s] of the period's simulation, MujocoPlant.period_time); at torque level
    ``acceleration`` (q̈* [rad/s²]).
    """

    def __init__(
        self,
        ticks: int,
        nv: int,
        n_tasks: int,
        n_obj: int,
        n_con: int,
        n_obstacles: int,
        n_targets: int,
        extra: dict[str, tuple[int, ...]] | None = None,
        nq: int | None = None,
    ) -> None:
        self.n = 0
        z = np.zeros
        self.data: dict[str, np.ndarray] = {
            "t": z(ticks),
            "q": z((ticks, nv if nq is None else nq)),
            "v": z((ticks, nv)),
            "command": z((ticks, nv)),
            "alpha": z((ticks, n_tasks)),
            "g_o": z((ticks, n_obj)),
            "objective_error": z((ticks, n_obj)),
            "objective_error_measured": z((ticks, n_obj)),
            "g_c": z((ticks, n_con)),
            "margin": z((ticks, n_con)),
            "margin_true": z((ticks, n_con)),
            "status": z(ticks, dtype=np.int8),
            "slack": z(ticks),
            "solve_time": z(ticks),
            "tick_time": z(ticks),
            "scene_fallback": z(ticks, dtype=bool),
            "escape_norm": z(ticks),
            "recovering": z(ticks, dtype=bool),
            "obstacles": z((ticks, n_obstacles, 3)),
            "targets": z((ticks, n_targets, 3)),
        }
        #: The columns every tick writes, in record's order (fewer lookups on the hot path).
        self._hot = tuple(self.data[name] for name in (
            "t", "q", "v", "command", "alpha", "g_o", "objective_error_measured", "g_c", "margin", "status", "slack",
            "solve_time", "tick_time", "scene_fallback",
        ))  # fmt: skip
        #: Whether the true objective errors / margins were never given (then they are the
        #: controller's own, copied in by :meth:`arrays`); a run gives all of them or none.
        self._own_truth = [True, True]
        self.infeasible_rows: dict[str, int] = {}
        #: Ticks whose tightened problem had no solution and gave up its speed-dependent room.
        self.loosened_ticks = 0
        self.extra = dict(extra or {})
        for name, shape in self.extra.items():
            if name in self.data:
                raise ValueError(f"extra column {name!r} clashes with a standard column")
            self.data[name] = z((ticks, *shape))

    def record(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        out: TickOutput,
        margin_true: np.ndarray | None,
        obstacles: np.ndarray | None = None,
        targets: np.ndarray | None = None,
        extra: dict[str, np.ndarray | float] | None = None,
        objective_error_true: np.ndarray | None = None,
    ) -> None:
        """Store one tick (``extra`` must give every extra column; ``margin_true`` None and
        ``objective_error_true`` None mean the controller's own margins and errors, right when it
        saw the true scene and state: those columns are then filled once, by :meth:`arrays`; the true
        ``obstacles`` and ``targets`` positions (n, 3) may instead be set for all ticks at once
        afterwards with :meth:`set_trajectories`)."""
        k, d = self.n, self.data
        t_, q_, v_, command_, alpha_, g_o_, errors_, g_c_, margin_, status_, slack_, solve_, tick_, flag_ = self._hot
        t_[k] = t
        q_[k] = q
        v_[k] = v
        command_[k] = out.command
        alpha_[k] = out.alpha
        g_o_[k] = out.objective_values
        errors_[k] = out.objective_errors
        g_c_[k] = out.constraint_values
        margin_[k] = out.constraint_margins
        own_error, own_margin = objective_error_true is None, margin_true is None
        if k == 0:
            self._own_truth = [own_error, own_margin]
        elif own_error is not self._own_truth[0] or own_margin is not self._own_truth[1]:
            raise ValueError("record: give margin_true / objective_error_true at every tick or at none")
        if objective_error_true is not None:
            d["objective_error"][k] = objective_error_true
        if margin_true is not None:
            d["margin_true"][k] = margin_true
        result = out.result
        status_[k] = STATUS_CODES[result.status]
        slack = result.slack
        slack_[k] = slack if math.isfinite(slack) else -1.0
        solve_[k] = result.solve_time
        tick_[k] = out.tick_time
        flag_[k] = out.scene_fallback
        if out.correction is not None:
            d["escape_norm"][k] = float(np.linalg.norm(out.correction))
        if out.recovering:
            d["recovering"][k] = True
        if result.violated_rows:
            for row in result.violated_rows:
                self.infeasible_rows[row] = self.infeasible_rows.get(row, 0) + 1
        if result.loosened_rows:
            self.loosened_ticks += 1
        if obstacles is not None:
            d["obstacles"][k] = obstacles
        if targets is not None:
            d["targets"][k] = targets
        if self.extra:
            if extra is None or extra.keys() != self.extra.keys():
                raise ValueError(f"record needs the extra columns {sorted(self.extra)}")
            for name, value in extra.items():
                d[name][k] = value
        self.n += 1

    def set_trajectories(self, obstacles: np.ndarray, targets: np.ndarray) -> None:
        """The true obstacle and target positions [m] of every tick recorded so far, (n, n_obstacles,
        3) and (n, n_targets, 3), in the world's order (:meth:`World.trajectories`)."""
        n = self.n
        self.data["obstacles"][:n] = obstacles.reshape(n, -1, 3)
        self.data["targets"][:n] = targets.reshape(n, -1, 3)

    def arrays(self) -> dict[str, np.ndarray]:
        """The recorded rows (trimmed to the ticks actually run)."""
        n, d = self.n, self.data
        for flag, (true, own) in zip(self._own_truth, (("objective_error", "objective_error_measured"),
                                                         ("margin_true", "margin")), strict=True):  # fmt: skip
            if flag:  # never given: the controller's own
                d[true][:n] = d[own][:n]
        return {k: v[:n] for k, v in d.items()}


def save_run(path: Path, arrays: dict[str, np.ndarray], meta: dict) -> None:
    """Save the run file: the arrays plus a JSON ``meta`` entry (names, units, settings)."""
    import io

    buf = io.BytesIO()
    np.savez_compressed(buf, meta=np.array(strict_json(meta, indent=None)), **arrays)
    atomic_write_bytes(path, buf.getvalue())


def load_run(path: Path | str) -> tuple[dict[str, np.ndarray], dict]:
    """Arrays and meta of a run file written by :func:`save_run`."""
    with np.load(path, allow_pickle=False) as f:
        arrays = {k: f[k] for k in f.files if k != "meta"}
        meta = json.loads(str(f["meta"]))
    return arrays, meta
