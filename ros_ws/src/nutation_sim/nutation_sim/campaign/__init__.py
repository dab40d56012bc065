"""Monte Carlo dispersion campaigns (``nutation-sim montecarlo``), on Dask.

* :mod:`~nutation_sim.campaign.spec`: CAMPAIGN.yaml, its validation and the
  reproducible per-run draws;
* :mod:`~nutation_sim.campaign.runner`: one run (nonlinear simulation with end
  stops, batch fit, metrics, analytic prediction, pass/fail), the scalar engine's
  Dask task (the reference);
* :mod:`~nutation_sim.campaign.batched`: the batch engine's Dask task, many runs
  integrated on arrays (core.integrator.array) and fitted together
  (:mod:`~nutation_sim.campaign.fitting`), the same rows;
* :mod:`~nutation_sim.campaign.equality`: the two engines' rows compared;
* :mod:`~nutation_sim.campaign.store`: the crash-safe Parquet dataset;
* :mod:`~nutation_sim.campaign.engine`: the embedded LocalCluster or a scheduler,
  resuming only the missing runs;
* :mod:`~nutation_sim.campaign.summary`, :mod:`~nutation_sim.campaign.report`:
  P(fail) with its Clopper-Pearson interval, sensitivities, figures, report.md.

It uses the core's simulator and the estimation package directly (no rclpy); the
engine imports dask only when a campaign runs.
"""

from __future__ import annotations

from nutation_sim.campaign.errors import CampaignError
from nutation_sim.campaign.spec import CampaignSpec, load_campaign, parse_campaign

__all__ = ["CampaignError", "CampaignSpec", "load_campaign", "parse_campaign"]
