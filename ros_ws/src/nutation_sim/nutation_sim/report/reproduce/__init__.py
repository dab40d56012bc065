"""Every quantitative claim of Wadleigh, Galloway and Mathur, checked with this code.

:func:`reproduce` checks each claim (analytic checks, sweeps and simulations with end
stops), draws its figures and returns the claims; :func:`write_report` renders
``report.md``. ``nutation-sim reproduce --out DIR`` (``make paper``) runs both.

One job per module: :mod:`.cases` (the design-curve constants and the spin table from
``config/spin_table.yaml``), :mod:`.numbers` (the computations), :mod:`.figures`
(matplotlib), :mod:`.claims` (the paper's words, thresholds and PASS/FAIL),
:mod:`.markdown` (the report) and :mod:`.run` (the order of the checks).

What the paper does not give is assumed and stated: sigma = Ix/Iy = 1.2 and lambda =
0.5 for the design curves of Figs. 3-5 (the test damper's lambda), and sigma = 1.2
with the spin-table values of ``config/spin_table.yaml`` for the test.
"""

from nutation_sim.report.reproduce.cases import SpinTableCase, spin_table_case
from nutation_sim.report.reproduce.claims import Claim, Reproduction
from nutation_sim.report.reproduce.markdown import write_report
from nutation_sim.report.reproduce.run import reproduce

__all__ = [
    "Claim",
    "Reproduction",
    "SpinTableCase",
    "reproduce",
    "spin_table_case",
    "write_report",
]
