"""Campaigns: sweeps and Monte Carlo over any mission field, on a local pool or a Dask cluster.

Typical use (what ``uav-jsbsim campaign`` does)::

    from uav_jsbsim.campaign import load_campaign, run_campaign

    spec = load_campaign("campaigns/formation_monte_carlo.toml")
    result = run_campaign(spec, "runs/formation_mc", executor="local", workers=2)
    print(result.criteria)            # pass rates with Wilson intervals

Modules: :mod:`.spec` (the file format), :mod:`.draws` (seeds, distributions,
every run's mission), :mod:`.rows` (metrics and default criteria),
:mod:`.worker` (one run in a worker), :mod:`.executors` (local pool, Dask),
:mod:`.store` (runs.csv, resume), :mod:`.aggregate` (rates, intervals,
percentiles), :mod:`.report` (report.md and figures), :mod:`.engine` (all of it).
"""

from uav_jsbsim.campaign.engine import CampaignInterrupted, CampaignResult, prepare, run_campaign
from uav_jsbsim.campaign.spec import CampaignSpec, CampaignSpecError, campaign_from_dict, load_campaign

__all__ = [
    "CampaignInterrupted",
    "CampaignResult",
    "CampaignSpec",
    "CampaignSpecError",
    "campaign_from_dict",
    "load_campaign",
    "prepare",
    "run_campaign",
]
