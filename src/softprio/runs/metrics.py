"""The metrics of ``summary.json``, computed from a run's arrays (keys documented in README)."""

from __future__ import annotations

import numpy as np

from softprio import stall
from softprio.runs.recorder import STATUS_CODES
from softprio.stall import ALIGNMENT_TOLERANCE, POSITION_TOLERANCE

#: A constraint counts as violated when its true margin is below this [m].
VIOLATION_TOLERANCE = 1e-4


def stall_mask(arrays: dict[str, np.ndarray], meta: dict) -> np.ndarray:
    """Per tick, True where the run is stalled (the rule of :mod:`softprio.stall`)."""
    kinds = [o["type"] for o in meta["objectives"]]
    return stall.stall_mask(arrays["objective_error"], kinds, meta["dt"])


def longest_run(mask: np.ndarray) -> int:
    """The length of the longest run of True in a boolean array (0 for none)."""
    edges = np.diff(np.concatenate([[0], np.asarray(mask, dtype=np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return int((ends - starts).max()) if starts.size else 0


def _stall_metrics(arrays: dict[str, np.ndarray], meta: dict) -> dict:
    stalled = stall_mask(arrays, meta)
    dt = meta["dt"]
    return {
        "ticks": int(stalled.sum()),
        "time_s": float(stalled.sum() * dt),
        "longest_s": float(longest_run(stalled) * dt),
        "at_end": bool(stalled[-1]) if stalled.size else False,
    }


def _recovery_metrics(arrays: dict[str, np.ndarray], meta: dict) -> dict:
    """The stall recovery's searches and outcomes (softprio.recovery); zeros when it is off."""
    out = meta.get("recovery") or {"searches": 0, "found": 0, "reached": 0, "max_search_s": 0.0, "events": []}
    ticks = int(arrays["recovering"].sum()) if "recovering" in arrays else 0
    return {**{k: v for k, v in out.items() if k != "time_s"}, "enabled": meta.get("recovery") is not None,
            "ticks": ticks, "time_s": ticks * meta["dt"]}  # fmt: skip


def _quantiles_us(x: np.ndarray) -> dict[str, float]:
    if x.size == 0:
        return {"median": float("nan"), "p99": float("nan")}
    return {"median": float(np.median(x) * 1e6), "p99": float(np.percentile(x, 99) * 1e6)}


def time_to_converge(t: np.ndarray, ok: np.ndarray) -> float | None:
    """First time from which ``ok`` holds until the end; None if it does not hold at the end."""
    if ok.size == 0 or not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    return float(t[0] if bad.size == 0 else t[bad[-1] + 1])


def summarize(arrays: dict[str, np.ndarray], meta: dict) -> dict:
    """Metrics of one run."""
    t, dt = arrays["t"], meta["dt"]
    alpha = arrays["alpha"]
    steps = np.abs(np.diff(alpha, axis=0)) if len(alpha) > 1 else np.zeros((0, alpha.shape[1]))
    constraints = {}
    for j, c in enumerate(meta["constraints"]):
        true_m, meas_m = arrays["margin_true"][:, j], arrays["margin"][:, j]
        constraints[c["name"]] = {
            "kind": c["kind"],
            "bound": c["bound"],
            "min_margin_m": float(true_m.min()) if true_m.size else None,
            "min_margin_measured_m": float(meas_m.min()) if meas_m.size else None,
            "time_in_violation_s": float(np.sum(true_m < -VIOLATION_TOLERANCE) * dt),
            # NaN where a halfway state provably cannot hold the minimum (runner.margins_between_ticks)
            "min_margin_between_ticks_m": float(np.nanmin(arrays["margin_between_ticks"][:, j]))
            if "margin_between_ticks" in arrays and len(t)
            else None,
        }
    objectives = {}
    converged = np.ones(len(t), dtype=bool)
    whole_seconds = [s for s in range(1, int(meta["duration"]) + 1)]
    for j, o in enumerate(meta["objectives"]):
        err = arrays["objective_error"][:, j]
        at = {str(s): float(err[min(round(s / dt), len(err)) - 1]) for s in whole_seconds} if len(err) else {}
        objectives[o["name"]] = {
            "type": o["type"],
            "final_value": float(arrays["g_o"][-1, j]) if len(err) else None,
            "final_error": float(err[-1]) if len(err) else None,
            "min_error": float(err.min()) if len(err) else None,
            "mean_error_last_half": float(err[len(err) // 2 :].mean()) if len(err) else None,
            "final_error_measured": float(arrays["objective_error_measured"][-1, j])
            if len(err) and "objective_error_measured" in arrays
            else None,
            "error_at_s": at,
        }
        tol = POSITION_TOLERANCE if o["type"] == "target_distance" else ALIGNMENT_TOLERANCE
        converged &= err <= tol
    status = arrays["status"]
    slack = arrays["slack"]
    summary = {
        "scenario": meta["scenario"],
        "method": meta["method"],
        "level": meta["level"],
        "implementation": meta.get("implementation", "reference"),
        "dt_s": dt,
        "duration_s": float(t[-1] + dt) if len(t) else 0.0,
        "ticks": len(t),
        "seed": meta["seed"],
        "tasks": meta["tasks"],
        "constraints": constraints,
        "min_margin_m": min((c["min_margin_m"] for c in constraints.values()), default=None),
        "min_margin_between_ticks_m": min(
            (m for c in constraints.values() if (m := c["min_margin_between_ticks_m"]) is not None), default=None
        ),
        "objectives": objectives,
        "time_to_converge_s": time_to_converge(t, converged) if meta["objectives"] else None,
        "alpha": {
            "max_step": float(steps.max()) if steps.size else 0.0,
            "total_variation": float(steps.sum()),
            "mean": {name: float(alpha[:, i].mean()) for i, name in enumerate(meta["tasks"])},
            "final": {name: float(alpha[-1, i]) for i, name in enumerate(meta["tasks"])} if len(t) else {},
        },
        "qp": {
            "optimal_ticks": int(np.sum(status == STATUS_CODES["optimal"])),
            "relaxed_ticks": int(np.sum(status == STATUS_CODES["relaxed"])),
            "fallback_ticks": int(np.sum(status == STATUS_CODES["fallback"])),
            "bo_steps": int(np.sum(status == STATUS_CODES["bo"])),
            "max_slack": float(slack.max()) if slack.size else 0.0,
            "escape_ticks": int(np.sum(status == STATUS_CODES["escape"])),
            "max_escape_norm": float(arrays["escape_norm"].max()) if len(t) and "escape_norm" in arrays else 0.0,
            "infeasible_ticks": int(np.sum((status == STATUS_CODES["relaxed"]) | (status == STATUS_CODES["fallback"]))),
            "infeasible_rows": meta.get("infeasible_rows", {}),
            "loosened_ticks": int(meta.get("loosened_ticks", 0)),
        },
        "safety": meta.get("safety", {"escape": False, "slide": False, "sliding_columns": 0}),
        "stall": _stall_metrics(arrays, meta),
        "recovery": _recovery_metrics(arrays, meta),
        "goal": meta.get("goal", {"reachable": True, "reasons": []}),
        "scene_fallback_ticks": int(arrays["scene_fallback"].sum()),
        "timing_us": {
            "tick": _quantiles_us(arrays["tick_time"]),
            "solve": _quantiles_us(
                arrays["solve_time"][(status != STATUS_CODES["fixed"]) & (status != STATUS_CODES["held"])]
            ),
        },
    }
    if meta["level"] == "torque":
        summary["torque"] = _torque_metrics(arrays, meta)
    if "mujoco_margin" in arrays:
        summary["physics"] = _physics_metrics(arrays, meta)
    summary["mesh"] = _mesh_metrics(arrays, meta)
    return summary


def _mesh_metrics(arrays: dict[str, np.ndarray], meta: dict) -> dict:
    """The robot's collision hulls against each obstacle's centre (see runs.checks.mesh_distances):
    the closest approach, and its margin to the largest centre-measured safety distance."""
    if "mesh_distance" not in arrays or not len(arrays["mesh_distance"]):
        return {"min_distance_to_centre_m": {}, "min_margin_m": None}
    mesh, safety = arrays["mesh_distance"], meta.get("centre_safety_distance", {})
    # NaN: ticks the bounded search proved farther than the closest approach (runner.closest_mesh_distances).
    closest = {name: float(np.nanmin(mesh[:, k])) for k, name in enumerate(meta["obstacles"])}
    margins = [closest[n] - d for n, d in safety.items() if n in closest]
    return {"min_distance_to_centre_m": closest, "min_margin_m": min(margins) if margins else None}


def _torque_metrics(arrays: dict[str, np.ndarray], meta: dict) -> dict:
    """Commanded torques against the model's effort limits."""
    tau, limit = np.abs(arrays["command"]), np.asarray(meta["torque_limits"])
    ratio = tau / limit if len(tau) else np.zeros((0, limit.size))
    return {
        "max_ratio_to_limit": float(ratio.max()) if ratio.size else 0.0,
        "max_abs_Nm": {j: float(tau[:, i].max()) if len(tau) else 0.0 for i, j in enumerate(meta["joints"])},
        "ticks_over_limit": int(np.sum(np.any(ratio > 1.0 + 1e-9, axis=1))),
    }


def _physics_metrics(arrays: dict[str, np.ndarray], meta: dict) -> dict:
    """What MuJoCo measured: clearances (at the ticks measured: runner.mujoco_clearances; NaN
    at the others, which provably hold no column minimum), contacts, applied torques."""
    mj, true_m = arrays["mujoco_margin"], arrays["margin_true"]
    per_con = {}
    for j, c in enumerate(meta["constraints"]):
        col = mj[:, j]
        measured = np.isfinite(col)
        if measured.any():
            per_con[c["name"]] = {
                "min_margin_m": float(col[measured].min()),
                "max_abs_difference_to_controller_m": float(np.abs(col[measured] - true_m[measured, j]).max()),
                "ticks_measured": int(measured.sum()),
            }
    mesh = arrays["mesh_clearance"]
    applied, command = arrays["applied_torque"], arrays["command"]
    return {
        "engine": "mujoco",
        "timestep_s": meta["plant"]["timestep"],
        "constraints": per_con,
        "min_margin_m": min((c["min_margin_m"] for c in per_con.values()), default=None),
        "min_mesh_clearance_m": {
            name: float(np.nanmin(mesh[:, k])) if np.isfinite(mesh[:, k]).any() else None
            for k, name in enumerate(meta["obstacles"])
        },
        "contact_ticks": int(np.sum(arrays["contacts"] > 0)),
        "saturated_ticks": int(np.sum(np.any(np.abs(applied - command) > 1e-9 * (1 + np.abs(command)), axis=1))),
    }
