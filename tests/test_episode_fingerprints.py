"""Sampled campaign episodes rerun against their recorded fingerprints (tests/episode_fingerprints.py):
a change to the compiled tick must leave the committed campaigns' episodes as they were."""

from __future__ import annotations

import json

import numpy as np
import pytest

from episode_fingerprints import FILE, fingerprint

RECORDED = json.loads(FILE.read_text())
#: The quick ones (the rest run in `python tests/episode_fingerprints.py`, which says bit-identical or not).
QUICK = [r for r in RECORDED if r["campaign"] in ("static-placements", "cell-placements", "moving-obstacle")]


@pytest.mark.parametrize("row", QUICK, ids=lambda r: f"{r['campaign']}-{r['method']}-{r['episode']}")
def test_sampled_campaign_episode_is_unchanged(row: dict) -> None:
    got = fingerprint(row["campaign"], row["method"], row["episode"])
    assert got["q_shape"] == row["q_shape"]
    # 1e-9 rather than bits: another CPU's BLAS may round differently (bit identity: the script).
    np.testing.assert_allclose(got["q_final"], row["q_final"], rtol=0, atol=1e-9)
    assert got["metrics"].keys() == row["metrics"].keys()
    for key, value in row["metrics"].items():
        if value is None:  # NaN (e.g. a MuJoCo margin on a kinematic plant)
            assert got["metrics"][key] is None, key
        else:
            assert got["metrics"][key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
