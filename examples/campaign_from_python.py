"""A campaign from Python: two methods of a built-in campaign on a few random scenes, in this process.

    python examples/campaign_from_python.py [OUT]
"""

import sys
import tempfile
from pathlib import Path

from softprio.campaign import load_campaign, run_campaign, summarize_campaign
from softprio.campaign.spec import select_methods

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp()) / "campaign"
spec = select_methods(load_campaign("static-placements"), ["fixed", "qp-improved"])
run_campaign(spec, out, episodes=3, workers=0, progress=False)  # workers=2: a local Dask cluster
for name, m in summarize_campaign(out)["methods"].items():
    print(f"{name:12s} success {m['success_rate']:.0%}, worst margin {m['worst_margin_m'] * 1000:+.1f} mm")
print(f"episodes and report in {out}")
