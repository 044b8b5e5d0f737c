"""The classical silo checks (SPEC §2.2), at the production stepping, independent of any tool: an orifice
narrower than about 4–5 grains clogs, wider ones flow, and the rate follows Beverloo's (D − k·d)^(5/2)."""

from __future__ import annotations

from functools import cache

import pytest

from powder_codesign.sim import fidelity_config, load_library
from powder_codesign.sim.discharge import Discharge, discharge, fit_beverloo

FIDELITIES = ("low", "high")


def _solver(fidelity: str) -> tuple:
    c = fidelity_config(fidelity)
    return c.dt, c.iterations, c.sor, c.shock, c.radius_mm, c.sleep_speed


@cache
def run(fidelity: str, ratio: float, material: str = "salt") -> Discharge:
    config = fidelity_config(fidelity)
    return discharge(load_library(fidelity=fidelity)[material].parameter_sets[0], config,
                     ratio * 2 * config.radius_mm)


def _skip_if_same_stepping(fidelity: str) -> None:
    if fidelity != "low" and _solver(fidelity) == _solver("low"):
        pytest.skip(f"{fidelity} fidelity steps as low fidelity does: the same discharge")


@pytest.mark.parametrize("fidelity", FIDELITIES)
def test_an_orifice_of_three_grains_clogs_and_one_of_six_flows(fidelity):
    _skip_if_same_stepping(fidelity)
    narrow, wide = run(fidelity, 3), run(fidelity, 6)
    assert narrow.discharged_fraction < 0.02 and not narrow.flowing_at_end()
    assert wide.flowing_at_end() and wide.discharged_fraction > 0.3
    assert wide.rate_mg_s() > 0


@pytest.mark.slow
@pytest.mark.parametrize("fidelity", FIDELITIES)
def test_the_discharge_rate_follows_beverloos_law(fidelity):
    """W^(2/5) is a straight line in D over orifices of 5–7 grains (r² ≥ 0.95), with the literature's
    constants for spheres, C 0.5–0.7 and an empty annulus of k = 1.3–2 grains; measured on salt: C 0.54,
    k 1.51, r² 1.000 (docs/sim.md; with shock propagation, before issue 29: C 0.42, k 1.10)."""
    _skip_if_same_stepping(fidelity)
    runs = [run(fidelity, r) for r in (5, 6, 7)]
    rates = [r.rate_mg_s() for r in runs]
    assert rates[0] < rates[1] < rates[2]
    fit = fit_beverloo(runs)
    assert fit.r2 >= 0.95
    assert 1.3 <= fit.k <= 2.0
    assert 0.5 <= fit.C <= 0.7
