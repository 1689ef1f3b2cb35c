"""Statistical campaigns over random scenes, run on Dask (local cluster or any scheduler)."""

from softprio.campaign.run import run_campaign
from softprio.campaign.spec import CampaignSpec, builtin_campaigns, load_campaign
from softprio.campaign.summary import summarize_campaign

__all__ = ["CampaignSpec", "builtin_campaigns", "load_campaign", "run_campaign", "summarize_campaign"]
