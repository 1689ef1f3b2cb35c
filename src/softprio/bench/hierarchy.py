"""Suite ``hierarchy``: the compiled tick with hierarchy columns and the priority rule (the
campaigns' ``qp-prioritised``, :mod:`softprio.hierarchy_columns`) and with constrained hierarchy
columns (``qp-constrained``, :mod:`softprio.constrained_columns`) against each scene as shipped,
alternately on the same states."""

from __future__ import annotations

import numpy as np

from softprio.bench.common import Table, alternate, stats_us
from softprio.bench.tick import recorded_states
from softprio.fast import compile_controller
from softprio.scenario import build_episode, load_scenario

#: The settings of the campaigns' ``qp-prioritised`` (softprio.hierarchy_columns).
PRIORITISED = ["tuner.columns=hierarchy", "tuner.q_rule=priority", "tuner.smoothing=0"]
#: The settings of the campaigns' ``qp-constrained`` (softprio.constrained_columns).
CONSTRAINED = ["tuner.columns=constrained", "tuner.q_rule=priority", "tuner.smoothing=0", "tuner.priority_decay=1.0",
               "safety.slide=false"]  # fmt: skip
#: Issue #31's bound on the compiled tick of the new columns, against the scene as shipped.
HIERARCHY_TARGET_RATIO = 2.0


def run(quick: bool) -> list[Table]:
    """The compiled tick with hierarchy and with constrained columns against the scene as
    shipped, alternating on the states of one episode run with constrained columns."""
    table = Table(
        "Hierarchy and constrained columns: compiled tick against the scene as shipped, same states",
        ["scene", "columns", "median µs", "p95 µs", "p99 µs", "ticks", "× tasks"],
    )
    for name, dur in (("paper-static-improved", "8.0"), ("paper-static-whole-arm", "8.0"), ("ur5-cell", "10.0")):
        duration = f"control.duration={'1.0' if quick else dur}"
        states, ep = recorded_states(name, [*CONSTRAINED, duration])
        shipped = build_episode(load_scenario(name, [duration])).controller
        hierarchy = build_episode(load_scenario(name, [*PRIORITISED, duration])).controller
        controllers = {
            "tasks": compile_controller(shipped, states[0][2]),
            "hierarchy": compile_controller(hierarchy, states[0][2]),
            "constrained": compile_controller(ep.controller, states[0][2]),
        }
        calls = {key: (lambda i, c=c, s=states: c.tick(*s[i])) for key, c in controllers.items()}
        times = alternate(calls, len(states))
        base = float(np.median(times["tasks"]))
        for key in controllers:
            st = stats_us(times[key])
            ratio = float(np.median(times[key])) / base
            table.add(name, key, st["median_us"], st["p95_us"], st["p99_us"], st["n"], ratio)
            if key != "tasks":
                table.notes.append(f"{name}: {key} / tasks = {ratio:.2f} (target ≤ {HIERARCHY_TARGET_RATIO:g}: "
                                   f"{'met' if ratio <= HIERARCHY_TARGET_RATIO else 'NOT met'}).")  # fmt: skip
    table.notes.append(
        "'tasks' = the scene as shipped; 'hierarchy' = " + ", ".join(PRIORITISED) + " (the campaigns' qp-prioritised); "
        "'constrained' = " + ", ".join(CONSTRAINED) + " (qp-constrained). The states are those of a run with "
        "constrained columns."
    )
    return [table]
