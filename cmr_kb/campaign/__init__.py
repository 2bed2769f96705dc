"""Campaigns: thousands of independent trials of identification, monitoring or the loop, on
Dask, resumable, summarised with 95% intervals; and the accuracy study of the measurement path.

Above the loop: a campaign runs any layer below it, and nothing below imports a campaign.
"""

from cmr_kb.campaign.report import CLAIMS, claim_holds, summarize, summary_table, write_campaign_report
from cmr_kb.campaign.run import CampaignRun, read_results, run_campaign
from cmr_kb.campaign.spec import CampaignSpec, LoadedCampaign, load_campaign, parse_campaign

__all__ = [
    "CLAIMS",
    "CampaignRun",
    "CampaignSpec",
    "LoadedCampaign",
    "claim_holds",
    "load_campaign",
    "parse_campaign",
    "read_results",
    "run_campaign",
    "summarize",
    "summary_table",
    "write_campaign_report",
]
