"""Campaigns: a matrix of missions x worlds x seeds x faults, each run its own run directory, flown on
a local process pool or on Ray, with a results table, a summary and plots (docs/campaigns.md)."""

from flie_bt.campaign.executors import LocalPool, RayExecutor
from flie_bt.campaign.run import CampaignResult, run_campaign
from flie_bt.campaign.spec import CampaignSpec, check_campaign, load_campaign

__all__ = [
    "CampaignResult",
    "CampaignSpec",
    "LocalPool",
    "RayExecutor",
    "check_campaign",
    "load_campaign",
    "run_campaign",
]
