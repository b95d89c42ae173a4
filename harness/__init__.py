"""A validation harness for adaptive flight controllers: the Python API (docs/api.md).

Load a scenario, fly it, read its time series and verdicts as tables, run a campaign and read its
results::

    import harness

    sc = harness.load_scenario("engine_fail")          # a shipped case by name, or a file
    outcome = harness.run_scenario(harness.scenario_with(sc, duration_s=10))
    harness.overview(outcome)                          # one row per controller: status, verdict, Jperf
    harness.verdicts(outcome)                          # one row per controller and criterion
    harness.timeseries(outcome)                        # every logged channel, one row per step

Each name is imported from the module that owns it on first use, so ``import harness`` itself loads
nothing heavy (no numpy, pandas, numba, torch, jsbsim, matplotlib or dask); ``harness.NAME.__module__``
says where a name lives.
"""
from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # the names as the type checker sees them; at run time __getattr__ imports each on first use
    from aircraft_models.aircraft import AircraftData, load_aircraft
    from aircraft_models.trim import TrimPoint, trim_level_flight
    from harness.api import (
        campaign_results,
        metrics,
        overview,
        save_scenario,
        scenario_with,
        shipped_scenarios,
        verdicts,
    )
    from harness.campaign.report import pass_rates
    from harness.campaign.runner import Campaign, CampaignError, export_sample, load_campaign, run_campaign
    from harness.loop.simulate import RunResult
    from harness.report.results import read_timeseries, timeseries, write_results
    from harness.run import ScenarioOutcome, run_scenario
    from harness.scenario import Scenario, ScenarioError, load_scenario, parse_scenario

#: public name -> the module that defines it
_HOMES: dict[str, str] = {
    # scenarios
    "Scenario": "harness.scenario",
    "ScenarioError": "harness.scenario",
    "load_scenario": "harness.scenario",
    "parse_scenario": "harness.scenario",
    "shipped_scenarios": "harness.api",
    "scenario_with": "harness.api",
    "save_scenario": "harness.api",
    # flying
    "run_scenario": "harness.run",
    "ScenarioOutcome": "harness.run",
    "RunResult": "harness.loop.simulate",
    # results of a scenario
    "timeseries": "harness.report.results",
    "verdicts": "harness.api",
    "metrics": "harness.api",
    "overview": "harness.api",
    "write_results": "harness.report.results",
    "read_timeseries": "harness.report.results",
    # campaigns
    "run_campaign": "harness.campaign.runner",
    "load_campaign": "harness.campaign.runner",
    "export_sample": "harness.campaign.runner",
    "Campaign": "harness.campaign.runner",
    "CampaignError": "harness.campaign.runner",
    "campaign_results": "harness.api",
    "pass_rates": "harness.campaign.report",
    # aircraft and trim
    "AircraftData": "aircraft_models.aircraft",
    "load_aircraft": "aircraft_models.aircraft",
    "TrimPoint": "aircraft_models.trim",
    "trim_level_flight": "aircraft_models.trim",
}

__all__ = ["AircraftData", "Campaign", "CampaignError", "RunResult", "Scenario", "ScenarioError", "ScenarioOutcome",
           "TrimPoint", "campaign_results", "export_sample", "load_aircraft", "load_campaign", "load_scenario",
           "metrics", "overview", "parse_scenario", "pass_rates", "read_timeseries", "run_campaign", "run_scenario",
           "save_scenario", "scenario_with", "shipped_scenarios", "timeseries", "trim_level_flight", "verdicts",
           "write_results"]


def __getattr__(name: str) -> Any:
    """Import a public name from its module on first use (PEP 562), and keep it here."""
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'harness' has no attribute {name!r}")
    value = getattr(importlib.import_module(home), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
