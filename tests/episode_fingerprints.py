"""Fingerprints of a sample of committed campaign episodes, to show that a refactoring of the
compiled tick leaves every episode as it was (``python tests/episode_fingerprints.py --write``
records them; ``tests/test_episode_fingerprints.py`` reruns them).

Each fingerprint is the episode's joint trajectory q (every tick) and its campaign metrics, from
the built-in campaign's own draws (:func:`softprio.campaign.spec.episode_overrides`)."""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path

import numpy as np

FILE = Path(__file__).parent / "data" / "episode_fingerprints.json"

#: (campaign, method, episode): one episode of each campaign with a method on the compiled tick.
SAMPLE = [
    ("static-placements", "qp-improved", 3),
    ("static-placements", "qp-faithful", 7),
    ("static-placements-whole-arm", "qp-improved", 11),
    ("cell-placements", "qp-improved", 5),
    ("moving-obstacle", "qp-improved", 2),
    ("moving-target", "qp-improved", 4),
    ("whole-arm-moving", "qp-improved", 9),
    ("panda-placements", "qp-improved", 1),
    ("torque-placements", "qp-improved", 6),
    ("talos-placements", "qp-improved", 8),
    ("cell-placements", "fixed", 12),
]


def fingerprint(campaign: str, method: str, episode: int) -> dict:
    """The trajectory (q at every tick, as float64 bytes: sha256 and the array itself) and the
    campaign metrics of one episode."""
    from softprio.campaign.run import metrics
    from softprio.campaign.spec import episode_overrides, load_campaign
    from softprio.runs import run_episode
    from softprio.scenario import load_scenario

    spec = load_campaign(campaign)
    name, overrides = episode_overrides(spec, episode, method)
    result = run_episode(load_scenario(name, overrides))
    q = np.ascontiguousarray(result.arrays["q"], dtype=np.float64)
    numbers = {k: (None if v != v else v) for k, v in metrics(result.summary, spec).items()
               if isinstance(v, int | float) and "tick" not in k}  # NaN as null: strict JSON  # fmt: skip
    return {"campaign": campaign, "method": method, "episode": episode, "q_sha256": hashlib.sha256(q.tobytes()).hexdigest(),
            "q_final": q[-1].tolist(), "q_shape": list(q.shape), "metrics": numbers}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--write", action="store_true", help=f"record the fingerprints into {FILE.name}")
    args = parser.parse_args()
    rows = [fingerprint(*s) for s in SAMPLE]
    if args.write:
        FILE.write_text(json.dumps(rows, indent=1, allow_nan=False) + "\n")
        print(f"wrote {len(rows)} fingerprints to {FILE}")
        return
    recorded = {(r["campaign"], r["method"], r["episode"]): r for r in json.loads(FILE.read_text())}
    for row in rows:
        same = recorded[(row["campaign"], row["method"], row["episode"])]["q_sha256"] == row["q_sha256"]
        print(f"{row['campaign']:28s} {row['method']:12s} {row['episode']:3d}  {'bit-identical' if same else 'DIFFERENT'}")


if __name__ == "__main__":
    main()
