"""Property-based tests, second round (issue 31, item 5): the CLI's option parsers (``utils.checks`` and the
click types built on it, through the real commands' parsers) and more public entry points (similarity, the
environment's reset options, material libraries, scripted actions) with hostile values: negative, huge,
NaN, ±inf, empty, wrong types, duplicates. Each call either succeeds with a valid result or raises
``InputError`` (on the command line a click usage error), never another exception. Small: the whole module
runs in seconds."""

from __future__ import annotations

import json
import math

import click
import numpy as np
import pytest
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st

from powder_codesign import ToolDesign
from powder_codesign.cli.common import SEED, Bounded
from powder_codesign.env.weighing import RESET_OPTIONS, PowderWeighingEnv
from powder_codesign.errors import InputError
from powder_codesign.morphology.similarity import similarity
from powder_codesign.sim.library import MaterialLibrary
from powder_codesign.sim.rollout import parse_actions
from powder_codesign.utils import checks
from tests.hardening.test_bounds import NUMERIC

SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
NUMBERS = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**30, 10**30),
                    st.sampled_from([0, -0.0, 2**32, 2**32 - 1, 2**63, np.int64(-1), np.float32(np.nan)]))
SCALARS = st.one_of(NUMBERS, st.text(max_size=6), st.booleans(), st.none())
VALUES = st.one_of(SCALARS, st.lists(SCALARS, max_size=4), st.tuples(SCALARS, SCALARS),
                   st.dictionaries(st.text(max_size=3), SCALARS, max_size=2))
#: what a JSON file may hold (no NumPy scalars)
JSON_NUMBERS = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**30, 10**30))
JSON_SCALARS = st.one_of(JSON_NUMBERS, st.text(max_size=6), st.booleans(), st.none())
JSON_VALUES = st.one_of(JSON_SCALARS, st.lists(JSON_SCALARS, max_size=4),
                        st.dictionaries(st.text(max_size=3), JSON_SCALARS, max_size=2))
#: what a user may type for a number: any text, numbers' spellings, and the awkward ones
TYPED = st.one_of(st.text(max_size=8), st.floats().map(repr), st.integers(-10**25, 10**25).map(str),
                  st.sampled_from(["nan", "NaN", "inf", "-inf", "1e309", "-1e309", "0x10", "1_000", " 3 ", "+5",
                                   "-0", "1.", ".5", "1e3", "4294967296", "", " "]))


REFUSED = object()


def attempt(call, prefix: str = "", errors: type[Exception] | tuple[type[Exception], ...] = InputError,
            contains: str = ""):
    """*call()*, or :data:`REFUSED` when it raises one of *errors* whose message starts with *prefix* and holds
    *contains* (counted as a Hypothesis event, so ``--hypothesis-show-statistics`` shows how many values were
    refused); any other exception fails the test."""
    try:
        return call()
    except errors as exc:
        event("refused")
        assert str(exc).startswith(prefix) and contains in str(exc), str(exc)
        return REFUSED


# ------------------------------------------------------------------------------ utils.checks
@SETTINGS
@given(value=VALUES, count=st.integers(1, 5))
def test_a_seed_is_an_int_in_range_or_an_input_error(value, count):
    seed = attempt(lambda: checks.seed(value, count=count), "seed: ")
    if seed is REFUSED:
        return
    assert type(seed) is int and seed >= 0 and seed + count - 1 <= checks.MAX_SEED


@SETTINGS
@given(value=st.one_of(st.sampled_from([math.inf, -math.inf, math.nan, True, "1", 10**400]), VALUES),
       low=st.floats(-1e6, 1e6), span=st.one_of(st.floats(0, 1e6), st.just(math.inf)),
       integer=st.booleans(),
       low_open=st.booleans(), high_open=st.booleans())
@example(value=math.inf, low=0.0, span=math.inf, integer=False, low_open=False, high_open=False)  # an open-ended range
@example(value=-math.inf, low=-math.inf, span=0.0, integer=False, low_open=False, high_open=False)
@example(value=math.nan, low=-math.inf, span=math.inf, integer=False, low_open=False, high_open=False)
@example(value=10**400, low=0.0, span=math.inf, integer=False, low_open=False, high_open=False)  # found: Overflow
@example(value=10**400, low=0.0, span=math.inf, integer=True, low_open=False, high_open=False)
def test_a_number_is_finite_and_within_its_bounds_or_an_input_error(value, low, span, integer, low_open, high_open):
    high = low + span if math.isfinite(low) else span
    bounds = checks.interval(low, high, low_open, high_open)
    x = attempt(lambda: checks.number(value, "x", low, high, low_open=low_open, high_open=high_open,
                                      integer=integer), "x: ", contains=bounds)
    if x is REFUSED:
        return
    assert (low < x if low_open else low <= x) and (x < high if high_open else x <= high)
    assert type(x) is int if integer else type(x) is float and math.isfinite(x)


@SETTINGS
@given(value=VALUES)
def test_an_identifier_is_a_file_name_or_an_input_error(value):
    name = attempt(lambda: checks.identifier(value, "name"))
    if name is REFUSED:
        return
    assert isinstance(name, str) and name == name.strip() and name not in ("", ".", "..")
    assert not any(c in name for c in checks.FORBIDDEN_IN_NAMES)


@SETTINGS
@given(text=st.one_of(st.text(max_size=12), st.lists(st.sampled_from(["a", "b", " ", "", "a "]), max_size=5)
                      .map(",".join)))
def test_a_comma_list_has_distinct_non_empty_items_or_is_an_input_error(text):
    items = attempt(lambda: checks.comma_list(text, "--materials"), "--materials: ")
    if items is REFUSED:
        return
    assert items and len(set(items)) == len(items) and all(i and i == i.strip() for i in items)
    assert ",".join(items) == ",".join(p.strip() for p in text.split(","))


@SETTINGS
@given(value=st.one_of(VALUES, st.lists(st.lists(NUMBERS, min_size=0, max_size=4), max_size=3)))
def test_points_are_finite_triples_or_an_input_error(value):
    p = attempt(lambda: checks.points(value, "points"))
    if p is REFUSED:
        return
    assert p.ndim == 2 and p.shape[1] == 3 and np.isfinite(p).all()


# ------------------------------------------------------------------------------ the CLI's parsers
@SETTINGS
@given(text=TYPED)
def test_the_seed_type_gives_a_seed_or_a_usage_error(text):
    seed = attempt(lambda: SEED.convert(text, None, None), errors=click.BadParameter)
    if seed is REFUSED:
        return
    assert type(seed) is int and 0 <= seed <= checks.MAX_SEED and int(text.strip()) == seed


@SETTINGS
@given(option=st.sampled_from(NUMERIC), text=TYPED)
def test_every_numeric_option_of_every_command_parses_within_its_range_or_is_a_usage_error(option, text):
    path, param = option
    command = _command(path)
    # the command's real parser (click's make_context converts every value given), nothing runs
    ctx = attempt(lambda: command.make_context(path[-1], [param.opts[0], text], resilient_parsing=False),
                  errors=click.UsageError)
    if ctx is REFUSED:
        return
    value, t = ctx.params[param.name], param.type
    assert isinstance(t, Bounded) and math.isfinite(value)
    assert (t.low < value if t.low_open else t.low <= value) and (value < t.high if t.high_open else value <= t.high)
    assert type(value) is (int if t.integer else float)


def _command(path: tuple[str, ...]) -> click.Command:
    from tests.hardening.test_bounds import _commands

    return dict(_commands())[path]


@SETTINGS
@given(text=st.one_of(st.text(max_size=20), st.lists(st.tuples(TYPED, TYPED), max_size=3).map(
    lambda steps: ";".join(f"{a},{b}" for a, b in steps))))
def test_scripted_actions_parse_within_the_arms_limits_or_are_an_input_error(text):
    from powder_codesign.sim.rollout import action_limits

    actions = attempt(lambda: parse_actions(text), "actions")
    if actions is REFUSED:
        return
    incline, shake = action_limits()
    assert actions and all(abs(a) <= incline and 0 <= s <= shake for a, s in actions)


# ------------------------------------------------------------------------------ the Python API
VALID_DESIGNS = st.sampled_from([ToolDesign(), ToolDesign.preset("simbohb-b")])
DESIGNS = st.one_of(VALID_DESIGNS, VALID_DESIGNS, SCALARS, st.sampled_from(["standard", ToolDesign]))


UNIT_WEIGHTS = st.lists(st.floats(0, 1), min_size=3, max_size=3).filter(lambda w: sum(w) > 0).map(
    lambda w: [x / sum(w) for x in w])


@SETTINGS
@given(a=DESIGNS, b=DESIGNS, weights=st.one_of(UNIT_WEIGHTS, VALUES, st.lists(NUMBERS, min_size=3, max_size=3)))
def test_similarity_is_in_the_unit_interval_or_an_input_error(a, b, weights):
    s = attempt(lambda: similarity(a, b, weights))
    if s is REFUSED:
        return
    assert isinstance(a, ToolDesign) and isinstance(b, ToolDesign) and 0.0 <= s <= 1.0 + 1e-12


@pytest.fixture(scope="module")
def env():
    e = PowderWeighingEnv("standard", materials=["salt"], load_mg=(2.0, 2.0), target_mg=1.0)
    yield e
    e.close()


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(options=st.one_of(VALUES, st.dictionaries(st.sampled_from([*RESET_OPTIONS, "targt_mg", "seed"]),
                                                 st.one_of(VALUES, st.sampled_from(["salt", "sand", 0, 1, 40])),
                                                 max_size=3)))
@example(options={"targt_mg": 2.0})
@example(options={"target_mg": 0})
@example(options={"parameter_set": 99})
def test_reset_options_give_a_valid_start_or_an_input_error(env, options):
    started = attempt(lambda: env.reset(seed=0, options=options))
    if started is REFUSED:
        return
    obs, info = started
    assert options is None or (isinstance(options, dict) and set(options) <= set(RESET_OPTIONS))  # unknown: refused
    assert np.isfinite(obs).all() and info["target_mg"] > 0 and math.isfinite(info["target_mg"])
    assert info["material"] in env.library and 0 <= info["parameter_set"] < len(env.material.parameter_sets)


@st.composite
def _material(draw) -> dict:
    """A valid library record, often with one field (or a parameter set's field) replaced by a hostile value."""
    n = draw(st.integers(0, 2))
    record = {"name": draw(st.sampled_from(["salt", "sugar", "sand", "flour"])),
              "aor_deg": draw(st.floats(10, 70)),
              "parameter_sets": [{"friction_static": draw(st.floats(0, 1))} for _ in range(n)],
              "measured_aor_deg": [draw(st.floats(20, 60)) for _ in range(n)]}
    hostile = st.one_of(st.sampled_from(["a/b", "..", " x", "", "a\\b", 5, True, math.nan, math.inf, -1e308, [1]]),
                        JSON_VALUES)
    field = draw(st.sampled_from([None, "name", "aor_deg", "parameter_sets", "measured_aor_deg", "in_distribution",
                                  "note", "parameter_set_field"]))
    if field == "parameter_set_field" and n:
        record["parameter_sets"][0][draw(st.sampled_from(["cohesion", "friction_static", "nope"]))] = draw(hostile)
    elif field is not None and field != "parameter_set_field":
        record[field] = draw(hostile)
    return record


MATERIAL = _material()


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(materials=st.one_of(st.lists(MATERIAL, min_size=1, max_size=3, unique_by=lambda m: str(m.get("name"))),
                           st.lists(MATERIAL, max_size=3), JSON_VALUES),
       version=st.sampled_from([1] * 9 + [2, "1", None]))
@example(materials=[{"name": "a/b", "aor_deg": 30.0}], version=1)  # the kinds the first campaign found
@example(materials=[{"name": "x", "aor_deg": math.nan}], version=1)
@example(materials=[{"name": "x", "aor_deg": 30.0}, {"name": "x", "aor_deg": 31.0}], version=1)
def test_a_material_library_file_reads_as_valid_powders_or_an_input_error(tmp_path_factory, materials, version):
    path = tmp_path_factory.mktemp("lib") / "lib.json"
    path.write_text(json.dumps({"version": version, "materials": materials}))  # NaN and ±inf as json writes them
    library = attempt(lambda: MaterialLibrary.read(path))
    if library is REFUSED:
        return
    names = list(library)
    assert len(set(names)) == len(names) and all(checks.identifier(n, "name") == n for n in names)
    for m in library.values():
        assert math.isfinite(m.aor_deg) and all(math.isfinite(a) for a in m.measured_aor_deg)
        assert isinstance(m.in_distribution, bool)
    json.loads(json.dumps(library.to_dict(), allow_nan=False))  # writes back as strict JSON
