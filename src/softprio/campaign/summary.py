"""Aggregate a campaign's episodes per method, with 95 % confidence intervals, plots and a report."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from softprio.fileio import atomic_write_text, strict_json

Z95 = 1.959963984540054


def wilson(successes: int, n: int) -> tuple[float, float]:
    """95 % Wilson score interval of a proportion."""
    if n == 0:
        return (float("nan"), float("nan"))
    p = successes / n
    denom = 1 + Z95**2 / n
    centre = (p + Z95**2 / (2 * n)) / denom
    half = Z95 * np.sqrt(p * (1 - p) / n + Z95**2 / (4 * n * n)) / denom
    return (float(max(0.0, centre - half)), float(min(1.0, centre + half)))


def bootstrap_median(x: np.ndarray, seed: int = 0, draws: int = 2000) -> tuple[float, float, float]:
    """Median and its 95 % percentile-bootstrap interval (seeded)."""
    x = x[np.isfinite(x)]
    if x.size == 0:
        return (float("nan"),) * 3
    rng = np.random.default_rng(seed)
    meds = np.median(rng.choice(x, size=(draws, x.size), replace=True), axis=1)
    return float(np.median(x)), float(np.percentile(meds, 2.5)), float(np.percentile(meds, 97.5))


def _quantiles(x: np.ndarray) -> dict[str, float]:
    """10th, 50th and 90th percentile of the finite values (NaN when none)."""
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {"p10": float("nan"), "p50": float("nan"), "p90": float("nan")}
    return {f"p{q}": float(np.percentile(x, q)) for q in (10, 50, 90)}


def load_rows(out: Path):
    """Every episode row written so far, with the number of attempts of each."""
    import pandas as pd

    files = sorted((out / "episodes").glob("*/*.parquet"))
    frame = pd.concat([pd.read_parquet(f) for f in files], ignore_index=True) if files else pd.DataFrame()
    if frame.empty:
        return frame
    per_run: dict[tuple[str, int, str], int] = {}
    for marker in (out / "attempts").glob("*"):
        parts = marker.name.split(".")
        method, episode, invocation = parts[0], int(parts[1]), parts[2] if len(parts) > 3 else ""
        per_run[(method, episode, invocation)] = per_run.get((method, episode, invocation), 0) + 1
    counts: dict[tuple[str, int], int] = {}  # the most attempts any one invocation made
    for (method, episode, _), k in per_run.items():
        counts[(method, episode)] = max(counts.get((method, episode), 0), k)
    frame["attempts"] = [counts.get((m, int(e)), 1) for m, e in zip(frame["method"], frame["episode"], strict=True)]
    return frame.sort_values(["method", "episode"]).reset_index(drop=True)


def summarize_campaign(out: Path) -> dict:
    """Per-method statistics of the campaign in ``out``; also writes summary.json, plots, report.md."""
    frame = load_rows(out)
    spec = json.loads((out / "campaign.json").read_text())
    if not frame.empty:  # only this campaign's episodes, only as many as it asked for
        frame = frame[frame["episode"] < spec["episodes"]]
        if "method_hashes" in spec and "method_hash" in frame:  # each method's rows of its own definition
            frame = frame[frame["method_hash"] == frame["method"].map(spec["method_hashes"])]
        elif "spec_hash" in frame and "spec_hash" in spec:
            frame = frame[frame["spec_hash"] == spec["spec_hash"]]
    verdicts_file = out / "reachability" / "verdicts.json"
    if not frame.empty and verdicts_file.is_file():  # the whole-robot judgement (campaign.reachability)
        verdicts = json.loads(verdicts_file.read_text())
        frame = frame.copy()
        frame["reachable"] = [
            bool(verdicts.get(f"{m}/{int(e)}", r))
            for m, e, r in zip(frame["method"], frame["episode"], frame["reachable"], strict=True)
        ]
    methods = {}
    for method, rows in frame.groupby("method", sort=False) if not frame.empty else []:
        ok = rows[rows["status"] == "ok"]
        n = len(ok)
        succ, viol = int(ok["success"].sum()), int(ok["violation"].sum())
        reach = ok[ok["reachable"].astype(bool)] if "reachable" in ok else ok
        n_reach, succ_reach = len(reach), int(reach["success"].sum())
        infeasible = ok["infeasible_ticks"] > 0 if "infeasible_ticks" in ok else ok["infeasible_rate"] > 0
        unexplained = ok[ok["violation"].astype(bool) & ~infeasible]
        ttc = bootstrap_median(ok["time_to_converge_s"].to_numpy(dtype=float))
        tv = bootstrap_median(ok["alpha_total_variation"].to_numpy(dtype=float))
        methods[method] = {
            "episodes": len(rows),
            "completed": n,
            "failed": int((rows["status"] != "ok").sum()),
            "retried": int((rows["attempts"] > 1).sum()),
            "success_rate": succ / n if n else float("nan"),
            "success_ci95": wilson(succ, n),
            "reachable": n_reach,
            "success_rate_reachable": succ_reach / n_reach if n_reach else float("nan"),
            "success_reachable_ci95": wilson(succ_reach, n_reach),
            "violations_without_infeasible_ticks": len(unexplained),
            "episodes_with_infeasible_ticks": int(infeasible.sum()),
            "infeasible_episodes": [
                {"episode": int(r["episode"]), "min_margin_m": float(r["min_margin_m"]), "rows": r["infeasible_rows"]}
                for _, r in ok[infeasible].iterrows()
            ][:10]
            if "infeasible_rows" in ok
            else [],
            "episodes_with_escape": int((ok["escape_ticks"] > 0).sum()) if "escape_ticks" in ok else 0,
            "stall_time_median_s": float(ok["stall_time_s"].median()) if n and "stall_time_s" in ok else float("nan"),
            "stalled_at_end": int(ok["stalled_at_end"].sum()) if "stalled_at_end" in ok else 0,
            "recovery": _recovery(ok),
            "violation_rate": viol / n if n else float("nan"),
            "violation_ci95": wilson(viol, n),
            "worst_margin_m": float(ok["min_margin_m"].min()) if n else float("nan"),
            "median_margin_m": float(ok["min_margin_m"].median()) if n else float("nan"),
            "time_to_converge_median_s": ttc[0],
            "time_to_converge_quantiles_s": _quantiles(ok["time_to_converge_s"].to_numpy(dtype=float)),
            "time_to_converge_ci95_s": ttc[1:],
            "converged_fraction": float(np.isfinite(ok["time_to_converge_s"].to_numpy(dtype=float)).mean())
            if n
            else 0.0,
            "alpha_total_variation_median": tv[0],
            "alpha_total_variation_ci95": tv[1:],
            "infeasible_tick_rate": float(ok["infeasible_rate"].mean()) if n else float("nan"),
            "tick_median_us": float(ok["tick_median_us"].median()) if n else float("nan"),
            "errors": sorted(set(rows.loc[rows["status"] != "ok", "error"]))[:5],
        }
        if n and "joint_limit_excursion" in ok:
            excursion = ok["joint_limit_excursion"].to_numpy(dtype=float)
            methods[method]["joint_limits"] = {
                "worst_excursion": float(excursion.max()),
                "episodes_beyond": int((excursion > 0).sum()),
            }
        if n and "mujoco_min_margin_m" in ok and np.isfinite(ok["mujoco_min_margin_m"].to_numpy(dtype=float)).any():
            methods[method]["physics"] = {
                "worst_mujoco_margin_m": float(ok["mujoco_min_margin_m"].min()),
                "episodes_with_contact": int((ok["contact_ticks"] > 0).sum()),
            }
    summary = {"campaign": spec["name"], "episodes": spec["episodes"], "methods": methods,
               "posture_search": _posture_searches(out)}  # fmt: skip
    atomic_write_text(out / "summary.json", strict_json(summary))
    if not frame.empty:
        _plots(frame, methods, out)
    _report(summary, spec, out)
    return summary


def _plots(frame, methods: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from softprio.runs.figures import save_figure

    fig, ax = plt.subplots(figsize=(6.5, 3.6))
    for method in methods:
        x = np.sort(frame.loc[(frame["method"] == method) & (frame["status"] == "ok"), "min_margin_m"].to_numpy() * 1e3)
        if x.size:
            ax.step(x, np.arange(1, x.size + 1) / x.size, where="post", label=method)
    ax.axvline(0.0, color="k", ls="--", lw=1)
    ax.set(xlabel="minimum clearance margin per episode [mm]", ylabel="fraction of episodes", title="CDF of the margin")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, out / "margin_cdf.png")

    fig, ax = plt.subplots(figsize=(6.5, 3.4))
    names = list(methods)
    rates = [methods[m]["success_rate"] for m in names]
    # max(0, ·): rounding can put a bound a hair inside the rate at 0 % or 100 %.
    lo = [max(0.0, r - methods[m]["success_ci95"][0]) for r, m in zip(rates, names, strict=True)]
    hi = [max(0.0, methods[m]["success_ci95"][1] - r) for r, m in zip(rates, names, strict=True)]
    ax.bar(names, rates, yerr=[lo, hi], capsize=6, color="tab:blue", alpha=0.8)
    ax.set(ylabel="success rate (95 % CI)", ylim=(0, 1.05), title="Success by method")
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    save_figure(fig, out / "success.png")


def _posture_searches(out: Path) -> dict:
    """The scenes that got a posture search (no method succeeded there), and their verdicts."""
    records = [json.loads(p.read_text()) for p in sorted((out / "reachability").glob("*.json"))
               if p.name != "verdicts.json"]  # fmt: skip
    unreachable = [r for r in records if not r["found"] and not r["skipped"]]
    found = [r for r in records if r["found"]]
    return {
        "searched": len(records),
        "found": [{"episode": r["episode"], "method": r["method"]} for r in found],
        "unreachable": [{"episode": r["episode"], "method": r["method"]} for r in unreachable],
        "unreachable_episodes": sorted({int(r["episode"]) for r in unreachable}),
        "found_episodes": sorted({int(r["episode"]) for r in found}),
    }


def _episodes(numbers: list[int]) -> str:
    return ", ".join(str(n) for n in numbers) or "none"


def _pct(x: float) -> str:
    return "—" if x != x else f"{100 * x:.0f} %"


def _recovery(ok) -> dict:
    """The stall recovery's counts over a method's completed episodes (zeros without its columns)."""
    if "recovery_searches" not in ok or not len(ok):
        return {"episodes": 0, "searches": 0, "reached": 0, "successes": 0, "max_search_s": 0.0, "median_search_s": 0.0}
    ok = ok.fillna({c: 0 for c in ("recovery_searches", "recovery_reached", "recovery_max_search_s")})  # older rows
    searched = ok[ok["recovery_searches"] > 0]
    return {
        "episodes": len(searched),
        "searches": int(ok["recovery_searches"].sum()),
        "reached": int((ok["recovery_reached"] > 0).sum()),
        "successes": int(searched["success"].sum()),
        "max_search_s": float(ok["recovery_max_search_s"].max()),
        "median_search_s": float(searched["recovery_max_search_s"].median()) if len(searched) else 0.0,
    }


def _interval_s(median: float, ci: tuple[float, float]) -> str:
    return "—" if median != median else f"{median:.2f} s ({ci[0]:.2f}-{ci[1]:.2f})"  # NaN: none converged


def _learned_lines(spec: dict, out: Path) -> list[str]:
    """What each learned method was trained with, and how its weights do on that training scene."""
    lines = []
    for name, m in spec["methods"].items():
        path = out / "learned" / name / "weights.json"
        if not m.get("learn") or not path.is_file():
            continue
        w, b = json.loads(path.read_text()), m["learn"]
        t = w["training_scene"]
        converged = "never" if t["time_to_converge_s"] is None else f"at {t['time_to_converge_s']:.2f} s"
        lines += [
            "",
            f"`{name}`: weights learned offline by CMA-ES on the nominal scene (`{w['scenario']}` before the "
            f"draws): {b['parameterisation']} α(t)"
            + (f" with {b['basis']} RBFs per task" if b["parameterisation"] == "rbf" else "")
            + f", population {b['population']}, {b['generations']} generations, {b['restarts']} IPOP restarts "
            f"({w['budget_episodes']} episodes), seed {b['seed']}; best fitness {w['fitness']:.4g}. On that training "
            f"scene they {'succeed' if t['success'] else 'fail'}: final position error "
            f"{t['final_position_m'] * 1000:.1f} mm, worst margin {t['min_margin_m'] * 1000:+.1f} mm, converged "
            f"{converged}. Every episode replays them. Learning curve: `learned/{name}/learning_curve.png`.",
        ]
    return lines


def _report(summary: dict, spec: dict, out: Path) -> None:
    s = spec["success"]
    lines = [
        f"# Campaign `{summary['campaign']}`",
        "",
        spec.get("description", ""),
        "",
        f"Base scenario `{spec['base']}`, {spec['episodes']} episodes per method, campaign seed {spec['seed']} "
        "(each episode's seed derives from it, so any episode can be rerun alone). Varied: "
        + (", ".join(f"`{k}`" for k in spec["vary"]) or "nothing")
        + f". Success: no clearance violation beyond {s['max_violation_m'] * 1000:.1f} mm, and at the end every "
        f"position error ≤ {s['position_m'] * 1000:.0f} mm and alignment error ≤ {s['alignment']}. Margins are "
        "those of the constraints (at the ticks and, on kinematic plants, between them) and of the robot's "
        "collision meshes (convex hulls) against every safety distance measured from an obstacle's centre.",
        "",
        "| method | episodes | success (95 % CI) | success, reachable goals (95 % CI) | violation (95 % CI) | "
        "worst margin | median margin | converged | time to converge, median (95 % CI) | stalled at the end | "
        "α total variation, median | episodes with escape | episodes with infeasible ticks | violations without "
        "infeasible ticks | infeasible ticks | tick, median | retried | failed |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, m in summary["methods"].items():
        sc, vc, tc = m["success_ci95"], m["violation_ci95"], m["time_to_converge_ci95_s"]
        rc = m["success_reachable_ci95"]
        lines.append(
            f"| {name} | {m['completed']}/{m['episodes']} | {_pct(m['success_rate'])} ({_pct(sc[0])}-{_pct(sc[1])}) | "
            f"{_pct(m['success_rate_reachable'])} ({_pct(rc[0])}-{_pct(rc[1])}) of {m['reachable']} | "
            f"{_pct(m['violation_rate'])} ({_pct(vc[0])}-{_pct(vc[1])}) | {m['worst_margin_m'] * 1000:+.1f} mm | "
            f"{m['median_margin_m'] * 1000:+.1f} mm | {_pct(m['converged_fraction'])} | "
            f"{_interval_s(m['time_to_converge_median_s'], tc)} | {m['stalled_at_end']} | "
            f"{m['alpha_total_variation_median']:.1f} | {m['episodes_with_escape']} | "
            f"{m['episodes_with_infeasible_ticks']} | {m['violations_without_infeasible_ticks']} | "
            f"{100 * m['infeasible_tick_rate']:.2f} % | {m['tick_median_us']:.0f} µs | {m['retried']} | {m['failed']} |"
        )
    search = summary.get("posture_search", {})
    if search.get("searched"):
        from softprio.runs.reachability import RANDOM_STARTS

        lines += [
            "",
            f"Goal reachability for the whole robot: {search['searched']} scenes got a posture search, those where "
            "no method with the same robot, world, goals and constraints succeeded (a method with other constraints, "
            f"such as capsules, has scenes of its own); SLSQP from the start and {RANDOM_STARTS} seeded random "
            "postures, with the success tolerances and every constraint (`softprio.campaign.reachability`). A "
            f"posture was found in {len(search['found'])} (episodes {_episodes(search['found_episodes'])}); none in "
            f"{len(search['unreachable'])} (episodes {_episodes(search['unreachable_episodes'])}): those count as "
            "unreachable.",
        ]
    physics = {name: m["physics"] for name, m in summary["methods"].items() if "physics" in m}
    if physics:
        lines += ["", "Measured by MuJoCo (its own kinematics and collision detection):", ""]
        lines += [
            f"- `{name}`: worst clearance margin {p['worst_mujoco_margin_m'] * 1000:+.1f} mm; episodes with a "
            f"robot-obstacle contact: {p['episodes_with_contact']}/{summary['methods'][name]['completed']}"
            for name, p in physics.items()
        ]
    beyond = {name: m["joint_limits"] for name, m in summary["methods"].items()
              if m.get("joint_limits", {}).get("episodes_beyond")}  # fmt: skip
    if beyond:
        lines += ["", "Joint position limits crossed (the recorded joint positions against the URDF's limits):", ""]
        lines += [
            f"- `{name}`: {j['episodes_beyond']}/{summary['methods'][name]['completed']} episodes, worst "
            f"{j['worst_excursion'] * 1000:.1f} mrad (or mm) beyond a limit"
            for name, j in beyond.items()
        ]
    recovered = {name: m["recovery"] for name, m in summary["methods"].items() if m.get("recovery", {}).get("episodes")}
    if recovered:
        lines += ["", "Stall recovery (`softprio.recovery`: a posture search on a stall, then a joint-space drive):",
                  ""]  # fmt: skip
        lines += [
            f"- `{name}`: {r['episodes']}/{summary['methods'][name]['completed']} episodes searched "
            f"({r['searches']} searches); the witness was reached in {r['reached']} "
            f"(of those episodes {r['successes']} succeed); longest search {r['max_search_s']:.2f} s (per "
            f"episode, median {r['median_search_s']:.2f} s)"
            for name, r in recovered.items()
        ]
    infeasible = {name: m["infeasible_episodes"] for name, m in summary["methods"].items() if m["infeasible_episodes"]}
    if infeasible:
        lines += [
            "",
            "Episodes with ticks where even the escape problem (or, without escape, the α-QP) was infeasible, "
            "with their worst margin and the rows that needed slack (ticks; a peer's IK QP that had no solution "
            "names no rows):",
            "",
        ]
        for name, eps in infeasible.items():
            lines += [f"- `{name}`: " + "; ".join(
                f"episode {e['episode']} ({e['min_margin_m'] * 1000:+.1f} mm): {e['rows'] or 'no solution'}"
                for e in eps)]  # fmt: skip
    lines += _learned_lines(spec, out)
    lines += ["", "![margin CDF](margin_cdf.png) ![success](success.png)", ""]
    for name, m in summary["methods"].items():
        for err in m["errors"]:
            lines.append(f"- `{name}` failed episodes: {err}")
    atomic_write_text(out / "report.md", "\n".join(lines) + "\n")
