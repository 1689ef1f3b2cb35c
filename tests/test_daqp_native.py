"""DAQP called through its C entry point agrees with daqp.solve, and is refused where its
struct layout has not been checked."""

from __future__ import annotations

import daqp
import numpy as np
import pytest

from softprio.fast import daqp_native


def _random_qp(rng: np.random.Generator, n: int, m: int):
    L = rng.normal(size=(n, n))
    H = L @ L.T + 0.1 * np.eye(n)
    f = rng.normal(size=n)
    A = rng.normal(size=(m, n))
    bu = np.concatenate([np.ones(n), rng.uniform(0.0, 1.0, m)])
    bl = np.concatenate([np.zeros(n), np.full(m, -1e30)])
    return H, f, A, bu, bl


def test_native_solve_matches_daqp_solve(rng: np.random.Generator) -> None:
    lib = daqp_native.load()
    assert lib is not None  # the pinned DAQP range is the verified one
    H, f, A, bu, bl = _random_qp(rng, 6, 20)
    sense = np.zeros(26, dtype=np.int32)
    qp = daqp_native.NativeQP(lib, H, f, A, bu, bl, sense)
    flags = set()
    for _ in range(200):
        # New data in the same buffers, as the compiled tick writes them.
        H2, f2, A2, bu2, bl2 = _random_qp(rng, 6, 20)
        if rng.random() < 0.2:  # an infeasible one now and then: x ≥ 0, Σx ≤ −1
            A2[0], bu2[6] = 1.0, -1.0
        H[:], f[:], A[:], bu[:], bl[:] = H2, f2, A2, bu2, bl2
        flag, iterations = qp.solve()
        x_ref, _, flag_ref, info = daqp.solve(H2, f2, A2, bu2.copy(), bl2.copy(), np.zeros(26, dtype=np.int32))
        assert flag == flag_ref and iterations == info["iterations"]
        if flag == 1:
            np.testing.assert_allclose(qp.x, x_ref, atol=1e-12)
        flags.add(flag)
    assert 1 in flags and any(f < 0 for f in flags)  # both outcomes were exercised


def test_native_qp_checks_its_buffers() -> None:
    lib = daqp_native.load()
    assert lib is not None
    H, f, A = np.eye(2), np.zeros(2), np.ones((1, 2))
    with pytest.raises(ValueError, match="sense"):
        daqp_native.NativeQP(lib, H, f, A, np.ones(3), np.zeros(3), np.zeros(3, dtype=np.int64))
    with pytest.raises(ValueError, match="C-contiguous"):
        daqp_native.NativeQP(lib, np.asfortranarray(np.ones((2, 3)))[:, :2], f, A, np.ones(3), np.zeros(3),
                             np.zeros(3, dtype=np.int32))  # fmt: skip
    with pytest.raises(ValueError, match="shapes"):
        daqp_native.NativeQP(lib, H, f, A, np.ones(4), np.zeros(4), np.zeros(4, dtype=np.int32))


def test_unverified_daqp_version_falls_back(monkeypatch: pytest.MonkeyPatch) -> None:
    """Another DAQP version: no native path, and the compiled tick says it uses daqp.solve."""
    monkeypatch.setattr(daqp_native.metadata, "version", lambda _: "0.12.0")
    for fn in (daqp_native._library, daqp_native.load):
        fn.cache_clear()
    try:
        assert daqp_native.load() is None
        from softprio.fast import compile_controller
        from softprio.runs import run_episode
        from softprio.scenario import build_episode, load_scenario

        ep = build_episode(load_scenario("paper-static", ["control.duration=0.2"]))
        assert compile_controller(ep.controller, ep.world.scene(0.0)).qp_path == "daqp.solve"
        assert run_episode(load_scenario("paper-static", ["control.duration=0.2"])).summary["qp"]["optimal_ticks"] == 20
    finally:
        for fn in (daqp_native._library, daqp_native.load):
            fn.cache_clear()
