"""Campaigns: many variants of a scenario (or of a vehicle's slope map), run on a process pool
or a Ray cluster, one table of results (``hylos sweep``, docs/campaigns.md).

* :mod:`hylos.campaign.spec`: the campaign file, validated and planned into variants;
* :mod:`hylos.campaign.simulate_study` / :mod:`hylos.campaign.slope_study`: what a variant runs;
* :mod:`hylos.campaign.worker`: one variant in a worker (its failure is its row);
* :mod:`hylos.campaign.runner`: the folder, resume, the pool; :mod:`hylos.campaign.ray_runner`;
* :mod:`hylos.campaign.results`: results.csv / results.parquet; :mod:`hylos.campaign.figures`.
"""

from hylos.campaign.runner import Outcome, run_campaign
from hylos.campaign.spec import Campaign, Variant, campaign_from_dict, load_campaign

__all__ = ["Campaign", "Outcome", "Variant", "campaign_from_dict", "load_campaign", "run_campaign"]
