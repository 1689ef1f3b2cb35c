"""Suite ``tick``: the whole control tick of ``paper-static`` and its phases, compiled vs
reference, at acceleration and velocity level, on the states of a recorded episode."""

from __future__ import annotations

import numpy as np

from softprio.bench.common import Table, alternate, stats_us
from softprio.bench.extension import extension_table
from softprio.fast import compile_controller
from softprio.runs import run_episode
from softprio.scenario import build_episode, load_scenario
from softprio.scenario.build import Episode

TARGET_MEDIAN_US, TARGET_P99_US = 50.0, 150.0


def recorded_states(name: str, overrides: list[str]) -> tuple[list, Episode]:
    """(q, q̇, scene) of every tick of a reference run, and a fresh episode to replay them in."""
    sc = load_scenario(name, [*overrides, "control.implementation=reference"])
    arrays = run_episode(sc).arrays
    ep = build_episode(sc)
    states = [(q, v, ep.world.scene(t)) for q, v, t in zip(arrays["q"], arrays["v"], arrays["t"], strict=True)]
    return states, ep


def _measure(level: str, duration: str, passes: int, whole: Table, phases: Table) -> dict[str, dict]:
    states, ep = recorded_states("paper-static", [f"control.level={level}", duration])
    states = states * passes
    ref_ep = build_episode(ep.scenario)
    ref = ref_ep.controller
    ref.bind(states[0][2])
    fast = compile_controller(ep.controller, states[0][2])

    def tick_ref(i: int) -> None:
        ref.tick(*states[i])

    def tick_fast(i: int) -> None:
        fast.tick(*states[i])

    summary = {}
    times = alternate({"compiled": tick_fast, "reference": tick_ref}, len(states))
    ratio = float(np.median(times["reference"]) / np.median(times["compiled"]))
    for impl in ("compiled", "reference"):
        st = stats_us(times[impl])
        whole.add(
            level, impl, st["median_us"], st["p95_us"], st["p99_us"], st["n"], ratio if impl == "compiled" else 1.0
        )
        summary[impl] = st
    # As in a control loop: the compiled tick alone, back to back.
    alone = stats_us(alternate({"compiled": tick_fast}, len(states))["compiled"])
    whole.add(level, "compiled, alone", alone["median_us"], alone["p95_us"], alone["p99_us"], alone["n"], "")
    summary["compiled-alone"] = alone

    command = np.zeros(ref.robot.nv)
    steps = fast.phases()
    calls = {
        ("compiled", "kinematics"): lambda i: steps["kinematics"](states[i][0], states[i][1]),
        ("compiled", "tasks + QP build (kernel)"): lambda i: steps["kernel"](states[i][0], states[i][1]),
        ("compiled", "QP solve + command"): lambda i: steps["solve"](),
        ("reference", "kinematics"): lambda i: ref.robot.update(states[i][0], states[i][1]),
        ("reference", "sub-task solves"): lambda i: ref.compute_columns(states[i][2]),
        ("reference", "QP build"): lambda i: ref.build_problem(states[i][2]),
        ("reference", "QP build + solve"): lambda i: ref.tuner.solve(ref.build_problem(states[i][2])[0]),
        ("both", "integration"): lambda i: ref_ep.plant.step(command),
    }
    for (impl, phase), fn in calls.items():
        st = stats_us(alternate({phase: fn}, len(states))[phase])
        phases.add(level, impl, phase, st["median_us"], st["p99_us"])
    return summary


def run(quick: bool) -> list[Table]:
    """Time whole ticks (alternating compiled/reference, and compiled alone) and each phase."""
    passes = 1 if quick else 5
    duration = "control.duration=1.0" if quick else "control.duration=8.0"
    whole = Table(
        "Whole tick, paper-static (UR5, 3 tasks, 1 clearance constraint, joint limits)",
        ["level", "implementation", "median µs", "p95 µs", "p99 µs", "ticks", "reference / compiled"],
    )
    phases = Table(
        "Phases of the tick (same states, each phase timed in its own loop)",
        ["level", "implementation", "phase", "median µs", "p99 µs"],
    )
    results = {level: _measure(level, duration, passes, whole, phases) for level in ("acceleration", "velocity")}
    c = results["acceleration"]["compiled-alone"]
    met = c["median_us"] <= TARGET_MEDIAN_US and c["p99_us"] <= TARGET_P99_US
    whole.notes.append(
        f"Targets (acceleration level, compiled, alone): median ≤ {TARGET_MEDIAN_US:.0f} µs, p99 ≤ "
        f"{TARGET_P99_US:.0f} µs; measured {c['median_us']:.1f} / {c['p99_us']:.1f} µs — {'met' if met else 'NOT met'}."
    )
    whole.notes.append(
        "The compiled tick solves its QP through DAQP's C entry point where the DAQP version's layout is "
        "verified (softprio.fast.daqp_native), else through daqp.solve."
    )
    whole.notes.append(
        "Rows 'compiled' and 'reference' alternate tick by tick on the same recorded states in one process "
        "(each evicts the other from the caches); 'compiled, alone' runs back to back as in a control loop."
    )
    return [whole, phases, _torque_table(quick), _safety_table(quick), _geometry_table(quick), extension_table(quick)]


def _torque_table(quick: bool) -> Table:
    """Torque level (``ur5-static-torque``, states of a MuJoCo episode): the same tick plus
    CRBA, the bias forces, the effort rows and RNEA."""
    table = Table(
        "Torque level, ur5-static-torque (UR5 on MuJoCo, 4 tasks, tool point and 8 collision meshes, effort rows)",
        ["implementation", "median µs", "p95 µs", "p99 µs", "ticks", "reference / compiled"],
    )
    states, ep = recorded_states("ur5-static-torque", ["control.duration=1.0" if quick else "control.duration=4.0"])
    ref_ep = build_episode(ep.scenario)
    ref = ref_ep.controller
    ref.bind(states[0][2])
    fast = compile_controller(ep.controller, states[0][2])
    times = alternate(
        {"compiled": lambda i: fast.tick(*states[i]), "reference": lambda i: ref.tick(*states[i])}, len(states)
    )
    ratio = float(np.median(times["reference"]) / np.median(times["compiled"]))
    for impl in ("compiled", "reference"):
        st = stats_us(times[impl])
        table.add(impl, st["median_us"], st["p95_us"], st["p99_us"], st["n"], ratio if impl == "compiled" else 1.0)
    alone = stats_us(alternate({"compiled": lambda i: fast.tick(*states[i])}, len(states))["compiled"])
    table.add("compiled, alone", alone["median_us"], alone["p95_us"], alone["p99_us"], alone["n"], "")
    # The same controller at acceleration level (no CRBA, bias forces or effort rows), on the
    # same states, alternating with the torque tick: what torque control adds.
    acc_ep = build_episode(load_scenario("ur5-static-torque", ["control.level=acceleration", "plant.type=kinematic"]))
    acc = compile_controller(acc_ep.controller, states[0][2])
    pair = alternate({"torque": lambda i: fast.tick(*states[i]), "acc": lambda i: acc.tick(*states[i])}, len(states))
    torque_st, acc_st = stats_us(pair["torque"]), stats_us(pair["acc"])
    ratio = torque_st["median_us"] / acc_st["median_us"]
    table.add("compiled, acceleration level (same scene and states)", acc_st["median_us"], acc_st["p95_us"],
              acc_st["p99_us"], acc_st["n"], "")  # fmt: skip
    table.notes.append(f"QP solved through {fast.qp_path}.")
    table.notes.append(
        f"Torque / acceleration level, compiled, alternating on the same states: {torque_st['median_us']:.1f} / "
        f"{acc_st['median_us']:.1f} µs = ×{ratio:.2f} (target ≤ ×{TORQUE_TARGET_RATIO}: "
        f"{'met' if ratio <= TORQUE_TARGET_RATIO else 'NOT met'})."
    )
    return table


#: Target of the speed issue: the torque tick against the acceleration-level tick of the same scene.
TORQUE_TARGET_RATIO = 1.3


#: The earlier improved settings (``qp-improved-unguarded`` in the campaigns).
BEFORE = [
    "safety.escape=false",
    "safety.slide=false",
    "safety.recover=false",
    "control.singular_damping=0.0",
    "tuner.smoothing_rule=absolute",
    "tuner.smoothing=0.1",
]
SAFETY_TARGET_RATIO = 1.5


def _safety_table(quick: bool) -> Table:
    """The compiled tick with escape authority, sliding columns, the stall recovery's per-tick
    watch and relative smoothing on, against
    the same scene's earlier settings, alternating on the states of one episode (run with both on,
    so that constraints are active and sliding columns are non-zero)."""
    table = Table(
        "Escape authority, sliding columns and stall recovery: compiled tick, on vs off (unguarded), same states",
        ["scene", "settings", "median µs", "p95 µs", "p99 µs", "ticks", "on / off"],
    )
    for name, dur in (("paper-static-improved", "8.0"), ("ur5-static-torque", "4.0")):
        states, ep = recorded_states(name, [f"control.duration={'1.0' if quick else dur}"])
        off_ep = build_episode(load_scenario(name, BEFORE))
        on = compile_controller(ep.controller, states[0][2])
        off = compile_controller(off_ep.controller, states[0][2])
        times = alternate(
            {"on": lambda i, c=on, s=states: c.tick(*s[i]), "off": lambda i, c=off, s=states: c.tick(*s[i])},
            len(states),
        )
        ratio = float(np.median(times["on"]) / np.median(times["off"]))
        for key in ("off", "on"):
            st = stats_us(times[key])
            table.add(name, key, st["median_us"], st["p95_us"], st["p99_us"], st["n"], ratio if key == "on" else 1.0)
        table.notes.append(
            f"{name}: on / off = {ratio:.2f} (target ≤ {SAFETY_TARGET_RATIO}: "
            f"{'met' if ratio <= SAFETY_TARGET_RATIO else 'NOT met'})."
        )
    table.notes.append(
        "'on' = the scene as shipped (safety.escape, safety.slide, safety.recover, relative smoothing; no stall in "
        "these episodes, so the recovery costs its per-tick stall watch only); 'off' = "
        + ", ".join(BEFORE)
        + ". Escape ticks solve a second QP in Python (rare; in the p99, not the median)."
    )
    return table


#: Target of the issue on collision geometry: the compiled ur5-cell tick, median [µs].
CELL_TARGET_US = 150.0
#: Passes over the recorded states per scene in the geometry table.
GEOMETRY_PASSES = 3


def _geometry_table(quick: bool) -> Table:
    """Collision geometry on the compiled tick: capsules against the collision meshes on one
    scene, and the ur5-cell with shelves, a moving cylinder, the table and self-collision; the
    share of the tick spent in the Python-side distance queries is timed apart on the same states."""
    table = Table(
        "Collision geometry: compiled tick alone, by scene",
        ["scene", "collision rows", "median µs", "p95 µs", "p99 µs", "distance queries, median µs", "ticks"],
    )
    for name, dur in (
        ("paper-static-whole-arm-capsules", "8.0"),
        ("paper-static-whole-arm", "8.0"),
        ("ur5-cell", "10.0"),
    ):
        states, ep = recorded_states(name, [f"control.duration={'1.0' if quick else dur}"])
        fast = compile_controller(ep.controller, states[0][2])
        # Three passes over the states: a shared machine's bursts weigh less in the median.
        passes = 1 if quick else GEOMETRY_PASSES
        samples = [alternate({"tick": lambda i, c=fast, s=states: c.tick(*s[i])}, len(states))["tick"]
                   for _ in range(passes)]  # fmt: skip
        tick = stats_us(np.concatenate(samples))

        steps = fast.phases()

        def queries(i: int, p=steps, s=states) -> None:
            p["kinematics"](np.ascontiguousarray(s[i][0]), np.ascontiguousarray(s[i][1]))
            p["external"](s[i][0], s[i][1], s[i][2])

        ext = stats_us(alternate({"q": queries}, len(states))["q"])
        rows = len(fast.external)
        table.add(name, rows, tick["median_us"], tick["p95_us"], tick["p99_us"], ext["median_us"] if rows else 0.0,
                  tick["n"])  # fmt: skip
        if name == "ur5-cell":
            met = tick["median_us"] <= CELL_TARGET_US
            table.notes.append(
                f"ur5-cell: median {tick['median_us']:.0f} µs against a target of {CELL_TARGET_US:.0f} µs: "
                f"{'met' if met else 'NOT met'}; of it, 'distance queries' {ext['median_us']:.0f} µs: the broad "
                "phase, then the pairs it keeps computed in one call into Pinocchio (computeDistances over the pairs "
                "switched active), their results and gradients read in place by Numba."
            )
    table.notes.append(
        "Collision rows are evaluated in Python (coal through Pinocchio, batched per robot) and fed to the "
        "kernel; 'distance queries' includes the kinematics pass they need."
    )
    return table

