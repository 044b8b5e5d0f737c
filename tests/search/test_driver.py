"""The ask/tell driver with two trials in flight (instant trials, a repeatable completion order): the episode
budget counts the trials in flight, and a resume after a kill replays the results where they were told."""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import replace

import pytest

from powder_codesign.search import Registry, bohb, run_search
from powder_codesign.search.trial import run_trial
from tests.search.conftest import fail_at_call


class TwoInFlight:
    """Runs each trial in this process when it is submitted, and gives the results back oldest first and only
    while two are in flight (or when fewer are left): an order a two-worker pool can give, made repeatable."""

    description = "2 in flight, oldest result first"

    def __init__(self):
        self.outcomes = {}

    def capacity(self):
        return 2

    def submit(self, task, name):
        self.outcomes[name] = run_trial(task)
        return name

    def wait(self, handles):
        oldest = min(handles, key=lambda h: int(h.split("-")[1]))
        return [(oldest, self.outcomes.pop(oldest))]


@pytest.fixture
def two_in_flight(monkeypatch):
    @contextmanager
    def open_pool(workers, scheduler, run_dir, log):
        yield TwoInFlight()

    monkeypatch.setattr(bohb, "open_pool", open_pool)


def _trials(out):
    return [(r.key, r.budget, r.episodes, r.score, r.ask, r.told_after) for r in Registry(out) if r.kind == "trial"]


def test_two_in_flight_budget_and_resume_after_a_kill(tmp_path, tiny, fake, two_in_flight, monkeypatch):
    config = replace(tiny, total_episodes=40, use_similarity=False)
    full = run_search(config, tmp_path / "full", log=lambda m: None)
    reference = _trials(tmp_path / "full")
    assert full["episodes_spent"] <= 40 and "spent or in flight" in full["stopped"]
    assert {b for _, b, *_ in reference} == {1, 3, 9} and [2] in [e for _, _, e, *_ in reference]  # a promotion
    assert all(told >= ask + 1 for *_, ask, told in reference[:-1])  # each told after the next ask at least
    # every ask is trained and recorded, or held back because it did not fit the budget (then others are asked)
    asks = sorted(ask for *_, ask, _ in reference)
    assert full["held_back"] >= 1 and len(asks) < asks[-1]  # some held back before the last trial
    assert set(asks) <= set(range(1, len(asks) + full["held_back"] + 1))

    fail_at_call(monkeypatch, "_train", 12, KeyboardInterrupt())  # killed during the twelfth trial
    out = tmp_path / "killed"
    with pytest.raises(KeyboardInterrupt):
        run_search(config, out, log=lambda m: None)
    assert len(_trials(out)) == 10  # the eleventh had run, its result not yet told; the twelfth died
    fake.clear()
    resumed = run_search(config, out, resume=True, log=lambda m: None)
    assert _trials(out) == reference  # the same trials, results and order as the uninterrupted search
    assert resumed["replay"] == {"told": 10, "diverged": 0} and resumed["episodes_spent"] == full["episodes_spent"]
    assert len(fake) == len(reference) - 10  # only the trials without a record trained


def test_a_trial_that_does_not_fit_is_held_back_and_a_smaller_one_asked_also_after_a_resume(tmp_path, tiny, fake,
                                                                                             monkeypatch):
    config = replace(tiny, total_episodes=20, use_similarity=False)
    lines: list[str] = []
    full = run_search(config, tmp_path / "full", log=lines.append)
    reference = [(r.key, r.budget, r.episodes, r.score, r.ask) for r in Registry(tmp_path / "full")]
    held = [line for line in lines if "asking for another trial" in line]
    assert held and full["held_back"] == len(held)
    first_held = int(held[0].split("]")[0].removeprefix("[ask "))
    assert any(ask > first_held for *_, ask in reference)  # trials were asked and trained after it
    # b_min is 1 episode: the search spends its whole budget instead of stopping at the first misfit
    assert full["episodes_spent"] == 20 and "below the cheapest trial (1)" in full["stopped"]

    # killed in the last trial: its replay tells records asked after the misfits, while counting them all spent
    fail_at_call(monkeypatch, "_train", len(reference), KeyboardInterrupt())
    out = tmp_path / "killed"
    with pytest.raises(KeyboardInterrupt):
        run_search(config, out, log=lambda m: None)
    fake.clear()
    resumed = run_search(config, out, resume=True, log=lambda m: None)
    assert [(r.key, r.budget, r.episodes, r.score, r.ask) for r in Registry(out)] == reference
    assert resumed["held_back"] == full["held_back"] and resumed["stopped"] == full["stopped"]
    # a finished search resumed: its replay holds back the same asks (counting every record as spent, it never
    # stops while records are left to tell) and trains nothing
    fake.clear()
    again = run_search(config, tmp_path / "full", resume=True, log=lambda m: None)
    assert (again["held_back"], again["stopped"], len(fake)) == (full["held_back"], full["stopped"], 0)
