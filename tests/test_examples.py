"""Every script in examples/ runs to its end and prints what it says it shows."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
EXPECTED = {
    "own_robot.py": "reached",
    "moving_target.py": "from the moving goal",
    "campaign_from_python.py": "qp-improved",
    "robot_loop.py": "deadline misses",
    "live_view.py": "frames drawn",
    "own_task.py": "on the compiled tick",
}


@pytest.mark.slow
@pytest.mark.parametrize("script", sorted(p.name for p in EXAMPLES.glob("*.py")))
def test_example_runs(script, tmp_path):
    args = {"campaign_from_python.py": [str(tmp_path / "campaign")], "live_view.py": ["0"]}.get(script, [])
    proc = subprocess.run([sys.executable, str(EXAMPLES / script), *args], capture_output=True, text=True, timeout=600,
                          cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert EXPECTED.get(script, "") in proc.stdout
