"""The design effects the bench showed (SPEC §2.2, issue 29), in the task as posed: the load a scoop leaves
(a 90 % fill of the design's capacity, spike walls included), ten maximal feasible steps (5°, 3 mm), the mean
over three beds (parameter sets 0–2), in both fidelities (each at its own stepping, with its own calibrated
library; high fidelity waits longer for the powder to rest).
Measured (docs/sim.md, "The design effects"): a full ring holds back semolina but releases more of the
free-flowing powders than the open bowl (its load is larger); a larger bowl doses more coarsely. Under a
weaker shake (the bench parameter ``TaskConfig.shake_time_s`` at 0.1 s, Γ 0.19) the ring holds back every
in-distribution powder.
Slow: about 20 rollouts per fidelity, 5 minutes each."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from powder_codesign import ToolDesign
from tests.sim.conftest import MAX_STEP, powder, scooped_sim

SETS = (0, 1, 2)
FIDELITIES = ("low", "high")


@cache
def doses(design: str, material: str, parameter_set: int, fidelity: str, shake_time: float | None = None
          ) -> tuple[float, ...]:
    """The mass that has left the tool after each of ten maximal steps (mg), shaking out and back in
    *shake_time* each (default the twin's 0.05 s)."""
    sim = scooped_sim(ToolDesign.preset(design), powder(material, fidelity, parameter_set), fidelity,
                      shake_time=shake_time)
    out = []
    for _ in range(10):
        result = sim.step(*MAX_STEP)
        out.append(result.dispensed_mg + result.spilled_mg)
    return tuple(out)


def released(design: str, material: str, fidelity: str, shake_time: float | None = None) -> float:
    return float(np.mean([doses(design, material, k, fidelity, shake_time)[-1] for k in SETS]))


HEAPED_OVER_THE_RING = pytest.mark.xfail(strict=True, reason=(
    "issue 29, open: the full ring's larger load (110 against 62 mg) pours over its spikes under 3 mm shakes"))


@pytest.mark.slow
@pytest.mark.parametrize("fidelity", FIDELITIES)
@pytest.mark.parametrize("material", [pytest.param("sand", marks=HEAPED_OVER_THE_RING),
                                      pytest.param("salt", marks=HEAPED_OVER_THE_RING),
                                      pytest.param("sugar", marks=HEAPED_OVER_THE_RING), "semolina"])
def test_a_full_spike_ring_releases_less_than_the_same_bowl_without_spikes(material, fidelity):
    """SPEC §2.2 asks it of every in-distribution powder. Measured in low fidelity (mean of sets 0–2, ten
    maximal steps): sand 72.6 against 56.4 mg, salt 64.0 / 52.8, sugar 55.3 / 50.0, semolina 42.6 / 45.6 mg.
    The ring holds back a larger share of its load (39–66 % released against 74–91 %), but its load is 1.8
    times the open bowl's, and the twin does not meet the claim for the three free-flowing powders: strict
    expected failures, so that a twin that meets it says so."""
    assert released("grid-d1.1-w1.1-full", material, fidelity) < released("grid-d1.1-w1.1-none", material, fidelity)


@pytest.mark.slow
@pytest.mark.parametrize("material", ["sand", "salt", "sugar", "semolina"])
def test_under_a_weaker_shake_the_full_ring_holds_back_every_powder(material):
    """The same comparison with the shake out and back in 0.1 s each (Γ 0.19 against the twin's 0.77; a bench
    whose arm executes a smoothed shake: ``powder-codesign shake-test``), low fidelity. Measured (mean of sets
    0–2, ten maximal steps): sand 41.1 against 46.8 mg, salt 22.7 / 40.5, sugar 7.2 / 36.9, semolina 1.5 /
    29.4 mg, in every bed; the open bowl still doses 15 mg of each."""
    full = released("grid-d1.1-w1.1-full", material, "low", 0.1)
    none = released("grid-d1.1-w1.1-none", material, "low", 0.1)
    assert full < none and none > 15.0


@pytest.mark.slow
@pytest.mark.parametrize("fidelity", FIDELITIES)
@pytest.mark.parametrize("material", ["sand", "salt"])
def test_a_larger_bowl_doses_in_coarser_steps(material, fidelity):
    """The largest per-step increment of ten maximal steps, mean over three beds: the 1.1 × 1.1 open bowl's
    is more than 1.5 times the 0.7 × 0.7's (measured 8.9 against 5.3 mg for sand, 7.6 against 4.3 mg for
    salt)."""
    def coarsest(design: str) -> float:
        return float(np.mean([np.max(np.diff([0.0, *doses(design, material, k, fidelity)])) for k in SETS]))

    assert coarsest("grid-d1.1-w1.1-none") > 1.5 * coarsest("grid-d0.7-w0.7-none")
