"""Campaigns on Dask: same results as serial, no lost work, resume, recorded failures."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from softprio.campaign import load_campaign, run_campaign, summarize_campaign
from softprio.campaign.run import method_hash, spec_hash
from softprio.campaign.spec import episode_overrides
from softprio.campaign.summary import load_rows, wilson
from softprio.errors import ScenarioError
from softprio.scenario import load_scenario

SPEC = """
name: test-campaign
base: paper-static
episodes: 8
seed: 3
duration: 0.6
vary:
  world.obstacles.ball.motion.position: {type: uniform, low: [0.55, -0.22, 0.40], high: [0.60, -0.18, 0.45]}
  start.q: {type: normal, mean: [-2.8, -2.0, -1.15, 0.0, 0.0, 0.0], std: 0.02}
methods:
  qp: {set: [tuner.method=qp]}
  fixed: {set: [tuner.method=fixed]}
"""
COMPARED = ["method", "episode", "seed", "status", "min_margin_m", "violation", "success", "final_position_m",
            "final_alignment", "alpha_total_variation", "alpha_max_step", "infeasible_rate"]  # fmt: skip


@pytest.fixture
def spec_file(tmp_path: Path) -> Path:
    path = tmp_path / "campaign.yaml"
    path.write_text(SPEC)
    return path


def test_episode_draws_are_reproducible_and_shared_by_methods(spec_file: Path) -> None:
    spec = load_campaign(str(spec_file))
    a, b = episode_overrides(spec, 5, "qp"), episode_overrides(spec, 5, "fixed")
    assert a[1][:3] == b[1][:3]  # same scene draws and seed for both methods
    assert episode_overrides(spec, 5, "qp") == a
    assert episode_overrides(spec, 6, "qp")[1][0] != a[1][0]


def test_local_cluster_matches_serial(spec_file: Path, tmp_path: Path) -> None:
    spec = load_campaign(str(spec_file))
    serial = load_rows(run_campaign(spec, tmp_path / "serial", workers=0, progress=False))
    dask = load_rows(run_campaign(spec, tmp_path / "dask", workers=2, progress=False))
    assert len(serial) == len(dask) == 16
    pd.testing.assert_frame_equal(serial[COMPARED], dask[COMPARED])


def test_killed_worker_loses_no_episode(spec_file: Path, tmp_path: Path) -> None:
    spec = load_campaign(str(spec_file))
    killed = []

    def kill_one(row: dict, client: object) -> None:
        if not killed and client is not None:
            worker = sorted(client.scheduler_info()["workers"])[0]
            pid = client.run(os.getpid, workers=[worker])[worker]
            os.kill(pid, signal.SIGKILL)  # the worker process dies mid-campaign
            killed.append(pid)

    out = run_campaign(spec, tmp_path / "killed", workers=2, progress=False, on_result=kill_one)
    rows = load_rows(out)
    assert killed and len(rows) == 16 and (rows["status"] == "ok").all()
    summary = summarize_campaign(out)
    assert sum(m["retried"] for m in summary["methods"].values()) >= 1


def test_resume_skips_finished_episodes(spec_file: Path, tmp_path: Path) -> None:
    spec = load_campaign(str(spec_file))
    out = tmp_path / "resume"

    def interrupt(row: dict, client: object) -> None:
        if len(list((out / "episodes").glob("*/*.parquet"))) >= 5:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_campaign(spec, out, workers=0, progress=False, on_result=interrupt)
    done = {p: p.stat().st_mtime_ns for p in (out / "episodes").glob("*/*.parquet")}
    assert len(done) == 5
    run_campaign(spec, out, workers=0, progress=False)
    rows = load_rows(out)
    assert len(rows) == 16 and (rows["attempts"] == 1).all()
    assert all(p.stat().st_mtime_ns == t for p, t in done.items())


def test_failing_episode_is_recorded(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(SPEC.replace("fixed: {set: [tuner.method=fixed]}", "broken: {set: [tasks.0.frame=nope]}"))
    out = run_campaign(load_campaign(str(path)), tmp_path / "bad", episodes=2, workers=0, progress=False)
    summary = summarize_campaign(out)
    assert summary["methods"]["broken"]["failed"] == 2
    assert "nope" in summary["methods"]["broken"]["errors"][0]
    assert summary["methods"]["qp"]["completed"] == 2
    report = (out / "report.md").read_text()
    assert "broken" in report and (out / "margin_cdf.png").is_file() and (out / "success.png").is_file()


def test_spec_errors_name_the_field(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(SPEC.replace("episodes: 8", "episodes: lots"))
    with pytest.raises(ScenarioError, match="field 'episodes'"):
        load_campaign(str(path))
    with pytest.raises(ScenarioError, match="no built-in campaign"):
        load_campaign("nope")


def test_wilson_interval() -> None:
    lo, hi = wilson(8, 10)
    assert lo == pytest.approx(0.490, abs=1e-3) and hi == pytest.approx(0.943, abs=1e-3)
    assert wilson(0, 5)[0] == 0.0 and np.isnan(wilson(0, 0)[0])


def test_builtin_campaigns_load(tmp_path: Path) -> None:
    from softprio.campaign import builtin_campaigns
    from softprio.campaign.spec import training_overrides

    assert builtin_campaigns() == [
        "camera-moving-obstacle", "cell-placements", "moving-obstacle", "moving-target", "panda-placements",
        "static-placements", "static-placements-whole-arm", "talos-placements", "torque-placements", "whole-arm-moving",
    ]  # fmt: skip
    for name in builtin_campaigns():
        spec = load_campaign(name)
        for method in spec.methods:
            scenario, overrides = episode_overrides(spec, 0, method, tmp_path)
            load_scenario(scenario, overrides)  # every draw gives a valid scenario
            if spec.methods[method].learn is not None:
                load_scenario(*training_overrides(spec, method))  # and so does the training scene
        if name == "camera-moving-obstacle":  # one controller, two ways of sensing the scene
            assert {"numeric-camera", "image-camera"} <= set(spec.methods)
            continue
        # Each compares fixed weights, the paper's QP, the improved QP before and with escape/sliding,
        # and the strict hierarchy (the one peer that maps every scene).
        assert list(spec.methods)[:4] == ["fixed", "qp-faithful", "qp-improved-unguarded", "qp-improved"]
        assert "hqp" in spec.methods


def test_near_segment_draws_lie_near_the_segment() -> None:
    import numpy as np

    from softprio.campaign.spec import NearSegment, sample

    dist = NearSegment(type="near_segment", start=[0, 0, 0], end=[1, 0, 0], s_low=0.2, s_high=0.8, radius=0.03)
    rng = np.random.default_rng(0)
    pts = np.array([sample(dist, rng) for _ in range(2000)])
    assert (pts[:, 0] >= 0.2 - 0.03).all() and (pts[:, 0] <= 0.8 + 0.03).all()
    assert (np.linalg.norm(pts[:, 1:], axis=1) <= 0.03 + 1e-12).all()
    assert np.abs(pts[:, 1:]).max() > 0.025  # fills the ball, not only its centre


def test_campaign_cli(spec_file: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from softprio.cli import main

    assert (
        main(["campaign", str(spec_file), "--episodes", "2", "--workers", "0", "--out", str(tmp_path), "--quiet"]) == 0
    )
    out = capsys.readouterr().out
    assert "qp" in out and "success" in out and (tmp_path / "report.md").is_file()
    assert main(["campaign", "no-such-campaign", "--quiet"]) == 2


def test_changed_spec_is_refused_and_counts_stay_consistent(spec_file: Path, tmp_path: Path) -> None:
    spec = load_campaign(str(spec_file))
    out = tmp_path / "mixed"
    run_campaign(spec, out, episodes=2, workers=0, progress=False)
    changed = spec.model_copy(update={"seed": 99})
    with pytest.raises(ScenarioError, match="different campaign spec"):
        run_campaign(changed, out, episodes=2, workers=0, progress=False)
    run_campaign(changed, out, episodes=2, workers=0, progress=False, fresh=True)
    rows = load_rows(out)
    assert len(rows) == 4 and set(rows["spec_hash"]) == {spec_hash(changed)}
    # Fewer episodes than the folder holds: campaign.json and the summary agree.
    run_campaign(changed, out, episodes=1, workers=0, progress=False)
    summary = summarize_campaign(out)
    assert summary["episodes"] == 1 and all(m["episodes"] == 1 for m in summary["methods"].values())
    # A resumed invocation that finishes tasks does not count them as retried.
    run_campaign(changed, out, episodes=3, workers=0, progress=False)
    assert all(m["retried"] == 0 for m in summarize_campaign(out)["methods"].values())


def _stamps(out: Path, method: str) -> dict[str, int]:
    return {p.name: p.stat().st_mtime_ns for p in (out / "episodes" / method).glob("*.parquet")}


def test_an_added_or_changed_method_reruns_alone(spec_file: Path, tmp_path: Path) -> None:
    import json

    spec = load_campaign(str(spec_file))
    out = run_campaign(spec, tmp_path / "grow", episodes=2, workers=0, progress=False)
    # A folder written before per-method hashes (no method_hash column, none in campaign.json).
    for path in (out / "episodes").glob("*/*.parquet"):
        pd.read_parquet(path).drop(columns="method_hash").to_parquet(path, index=False)
    record = json.loads((out / "campaign.json").read_text())
    del record["method_hashes"]
    (out / "campaign.json").write_text(json.dumps(record))
    kept = {m: _stamps(out, m) for m in ("qp", "fixed")}
    methods = {**spec.methods, "qp-smooth": spec.methods["qp"].model_copy(update={"set": ["tuner.smoothing=0.5"]})}
    grown = spec.model_copy(update={"methods": methods})
    run_campaign(grown, out, episodes=2, workers=0, progress=False)
    rows = load_rows(out)
    assert sorted(rows["method"].unique()) == ["fixed", "qp", "qp-smooth"] and len(rows) == 6
    for m in ("qp", "fixed"):  # stamped with their method's hash, not rerun: the same rows
        assert set(rows[rows["method"] == m]["method_hash"]) == {method_hash(spec, m)} == {method_hash(grown, m)}
    summary = summarize_campaign(out)
    assert set(summary["methods"]) == {"fixed", "qp", "qp-smooth"}
    assert all(m["episodes"] == 2 for m in summary["methods"].values())
    # Changing one method names it and keeps the others; --redo reruns it alone.
    changed = grown.model_copy(update={"methods": {**methods, "fixed": methods["fixed"].model_copy(
        update={"set": ["tuner.method=fixed", "tuner.smoothing=0.2"]})}})  # fmt: skip
    with pytest.raises(ScenarioError, match=r"different campaign spec .* for fixed; use --redo fixed") as err:
        run_campaign(changed, out, episodes=2, workers=0, progress=False)
    assert "qp" not in str(err.value).split(" for ")[1].split(";")[0]
    qp_before = _stamps(out, "qp")
    run_campaign(changed, out, episodes=2, workers=0, progress=False, redo=("fixed",))
    assert _stamps(out, "qp") == qp_before and _stamps(out, "fixed") != kept["fixed"]
    assert set(load_rows(out)["method_hash"]) == {method_hash(changed, m) for m in changed.methods}
    # A method removed from the spec is named too, until --redo deletes its episodes.
    shrunk = changed.model_copy(update={"methods": {k: v for k, v in changed.methods.items() if k != "qp-smooth"}})
    with pytest.raises(ScenarioError, match="for qp-smooth;"):
        run_campaign(shrunk, out, episodes=2, workers=0, progress=False)
    run_campaign(shrunk, out, episodes=2, workers=0, progress=False, redo=("qp-smooth",))
    assert sorted(load_rows(out)["method"].unique()) == ["fixed", "qp"]
    with pytest.raises(ScenarioError, match="--redo names no method"):
        run_campaign(shrunk, out, episodes=2, workers=0, progress=False, redo=("nope",))


def test_campaign_cli_refuses_a_changed_spec(spec_file: Path, tmp_path: Path, capsys) -> None:
    from softprio.cli import main

    out = tmp_path / "cli"
    assert main(["campaign", str(spec_file), "--episodes", "1", "--workers", "0", "--out", str(out), "--quiet"]) == 0
    spec_file.write_text(spec_file.read_text().replace("seed: 3", "seed: 4"))
    capsys.readouterr()
    assert main(["campaign", str(spec_file), "--episodes", "1", "--workers", "0", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("softprio: error:") and "--fresh" in err
    assert main(["campaign", str(spec_file), "--episodes", "1", "--workers", "0", "--out", str(out), "--quiet",
                 "--fresh"]) == 0  # fmt: skip


LEARNED_SPEC = """
name: test-learned
base: paper-static
episodes: 2
seed: 5
duration: 0.5
vary:
  world.obstacles.ball.motion.position: {type: uniform, low: [0.55, -0.22, 0.40], high: [0.60, -0.18, 0.45]}
methods:
  learned: {learn: {parameterisation: constant, population: 3, generations: 2, restarts: 1, seed: 2}}
"""


def test_learned_method_trains_once_on_the_nominal_scene_and_replays(tmp_path: Path) -> None:
    from softprio.learning import LearningBudget, evaluate
    from softprio.tuners.scheduled import WeightSchedule

    path = tmp_path / "learned.yaml"
    path.write_text(LEARNED_SPEC)
    spec = load_campaign(str(path))
    out = run_campaign(spec, tmp_path / "out", workers=0, progress=False)
    weights = out / "learned" / "learned" / "weights.json"
    saved = __import__("json").loads(weights.read_text())
    assert saved["spec_hash"] == spec_hash(spec) and saved["method_hash"] == method_hash(spec, "learned")
    curve = __import__("json").loads((out / "learned" / "learned" / "learning.json").read_text())["curve"]
    # IPOP: 2 generations of 3, then 2 of 6.
    assert [c["restart"] for c in curve] == [0, 0, 1, 1] and curve[-1]["evaluations"] == 18
    assert LearningBudget(population=3, generations=2, restarts=1).episodes == 18
    # The weights are the best schedule on the nominal scene (no draws), as their fitness says.
    nominal = load_scenario("paper-static", ["tuner.method=fixed", "control.duration=0.5"])
    assert evaluate(nominal, WeightSchedule.load(weights)) == pytest.approx(saved["fitness"], rel=1e-12)
    rows = load_rows(out)
    assert len(rows) == 2 and (rows["status"] == "ok").all()
    assert all(f"tuner.weights_file={weights}" in episode_overrides(spec, e, "learned", out)[1] for e in (0, 1))
    stamp = weights.stat().st_mtime_ns
    (out / "episodes" / "learned" / "00001.parquet").unlink()
    run_campaign(spec, out, workers=0, progress=False)  # resumes: the weights are reused, not re-learned
    assert weights.stat().st_mtime_ns == stamp and len(load_rows(out)) == 2
    with pytest.raises(ValueError, match="needs the campaign folder"):
        episode_overrides(spec, 0, "learned")
    report = summarize_campaign(out) and (out / "report.md").read_text()
    assert "weights learned offline by CMA-ES on the nominal scene" in report and "(18 episodes)" in report
    from softprio.campaign.overview import write_overview

    overview = write_overview(tmp_path).read_text()
    rows = [line for line in overview.splitlines() if line.startswith("| learned |")]
    assert len(rows) == 1 and "of 2 |" in rows[0]
    assert "`learned` on its own training scene" in overview
    with pytest.raises(FileNotFoundError, match="no campaign summaries"):
        write_overview(tmp_path / "out" / "learned")


def test_the_local_cluster_runs_its_workers_with_its_quiet_settings() -> None:
    import dask
    from dask.distributed import Client

    from softprio.cluster import WORKER_CONFIG, local_cluster

    cluster = local_cluster(1)
    try:
        with Client(cluster) as client:
            seen = client.run(lambda: {k: dask.config.get(k) for k in WORKER_CONFIG})
        assert list(seen.values()) == [WORKER_CONFIG]
    finally:
        cluster.close()
    assert dask.config.get("distributed.worker.profile.enabled") is True  # this process is left as it was


def test_overview_of_folders_without_core_methods_has_no_empty_grid(tmp_path) -> None:
    """campaigns/qp-prioritised holds one method, outside the core columns: the overview is the
    per-campaign tables, not a grid with no method column."""
    import shutil
    from pathlib import Path

    from softprio.campaign.overview import write_overview

    source = Path(__file__).resolve().parents[1] / "campaigns" / "qp-prioritised" / "static-placements"
    folder = tmp_path / "static-placements"
    folder.mkdir()
    for name in ("summary.json", "campaign.json"):
        shutil.copy(source / name, folder / name)
    text = write_overview(tmp_path).read_text()
    assert "| campaign |" not in text and "Each cell" not in text
    assert "| qp-prioritised |" in text
