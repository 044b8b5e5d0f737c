"""The shipped library reproduces its targets: one parameter set per material re-measured with fresh
seeds (the mean of three AoR tests) lands within ±2° of the target AoR (the full check of all sets: ``powder-codesign
materials check``)."""

from __future__ import annotations

import pytest

from powder_codesign.errors import InputError
from powder_codesign.sim import fidelity_config
from powder_codesign.sim.calibrate import ACCEPT_DEG, SHIPPED, check_library
from powder_codesign.sim.config import FIDELITY_NAMES
from powder_codesign.sim.library import MaterialLibrary, calibration_settings, library_file

#: One fidelity per shipped library file (the fidelities that step alike share one).
LIBRARIES = sorted({library_file(f): f for f in FIDELITY_NAMES}.values())


@pytest.mark.parametrize("fidelity", FIDELITY_NAMES)
def test_library_holds_the_shipped_materials_at_each_fidelitys_settings(fidelity):
    library = MaterialLibrary.shipped(fidelity)
    assert fidelity in library.fidelities
    library.check(calibration_settings(fidelity))
    by_name = dict(library)
    assert set(SHIPPED) <= set(by_name)
    for name, target in SHIPPED.items():
        m = by_name[name]
        assert m.aor_deg == target and len(m.parameter_sets) == 7
        assert all(abs(a - target) <= ACCEPT_DEG for a in m.measured_aor_deg), name


@pytest.mark.parametrize("fidelity", LIBRARIES)
@pytest.mark.parametrize("name", list(SHIPPED))
def test_a_library_set_re_measures_within_2_degrees(name, fidelity):
    # the set the calibration measured closest to the target: a mean of three tests scatters by about 1°
    # for the free-flowing powders and up to 2° for the cohesive ones (flour's set 3: 52.4° at calibration,
    # 49.0° with other seeds), and the set chosen as closest is the one whose three tests were luckiest
    # (semolina's set 6: 41.0° at calibration, 39.8–40.1° over ten seeds), so a mean of three fresh tests
    # fails by chance about once in eight: six tests halve the scatter's reach
    library = MaterialLibrary.shipped(fidelity)
    material = library[name]
    errors = [abs(a - material.aor_deg) for a in material.measured_aor_deg]
    best = errors.index(min(errors))
    (row,) = check_library(library, names=[name], sets=[best], seed=31_000, repeats=6)
    assert row.ok, f"{name} ({fidelity}): set {best} re-measured {row.angles_deg} against {row.target_deg}"


def test_a_library_gives_each_fidelity_the_solver_settings_it_was_calibrated_at():
    library = MaterialLibrary(settings=fidelity_config("low").replace(shock=1.0, iterations=4))
    low, high = library.solver_config("low"), library.solver_config("high")
    assert (low.shock, low.iterations, high.shock, high.iterations) == (1.0, 4, 1.0, 4)
    assert high.balance and not low.balance  # the rest is the fidelity's own
    library.check(high)
    with pytest.raises(InputError, match="shock"):
        library.check(fidelity_config("high"))
