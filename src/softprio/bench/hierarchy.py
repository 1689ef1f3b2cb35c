"""Suite ``hierarchy``: the compiled tick with hierarchy columns and the priority rule (the
campaigns' ``qp-prioritised``, :mod:`softprio.hierarchy_columns`) against each scene as shipped,
alternately on the same states."""

from __future__ import annotations

import numpy as np

from softprio.bench.common import Table, alternate, stats_us
from softprio.bench.tick import recorded_states
from softprio.fast import compile_controller
from softprio.scenario import build_episode, load_scenario

#: The settings of the campaigns' ``qp-prioritised`` (softprio.hierarchy_columns).
PRIORITISED = ["tuner.columns=hierarchy", "tuner.q_rule=priority", "tuner.smoothing=0"]
#: Issue #31's bound on the compiled tick with hierarchy columns, against the scene as shipped.
HIERARCHY_TARGET_RATIO = 2.0


def run(quick: bool) -> list[Table]:
    """The compiled tick with hierarchy columns and the priority rule against the scene as
    shipped, alternating on the states of one episode run with hierarchy columns."""
    table = Table(
        "Hierarchy columns and the priority rule: compiled tick against the scene as shipped, same states",
        ["scene", "columns", "median µs", "p95 µs", "p99 µs", "ticks", "hierarchy / tasks"],
    )
    for name, dur in (("paper-static-improved", "8.0"), ("paper-static-whole-arm", "8.0"), ("ur5-cell", "10.0")):
        states, ep = recorded_states(name, [*PRIORITISED, f"control.duration={'1.0' if quick else dur}"])
        shipped = build_episode(load_scenario(name, [f"control.duration={'1.0' if quick else dur}"]))
        hier = compile_controller(ep.controller, states[0][2])
        tasks = compile_controller(shipped.controller, states[0][2])
        calls = {"tasks": lambda i, c=tasks, s=states: c.tick(*s[i]),
                 "hierarchy": lambda i, c=hier, s=states: c.tick(*s[i])}  # fmt: skip
        times = alternate(calls, len(states))
        ratio = float(np.median(times["hierarchy"]) / np.median(times["tasks"]))
        for key in ("tasks", "hierarchy"):
            st = stats_us(times[key])
            table.add(name, key, st["median_us"], st["p95_us"], st["p99_us"], st["n"],
                      ratio if key == "hierarchy" else 1.0)  # fmt: skip
        table.notes.append(
            f"{name}: hierarchy / tasks = {ratio:.2f} (target ≤ {HIERARCHY_TARGET_RATIO:g}: "
            f"{'met' if ratio <= HIERARCHY_TARGET_RATIO else 'NOT met'})."
        )
    table.notes.append(
        "'tasks' = the scene as shipped; 'hierarchy' = " + ", ".join(PRIORITISED) + " (the campaigns' qp-prioritised). "
        "The states are those of a run with hierarchy columns; escape ticks are among them."
    )
    return [table]
