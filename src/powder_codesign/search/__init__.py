"""Outer loop: co-design search (SPEC §5): grid search, BOHB and similarity-accelerated BOHB."""

from powder_codesign.search.bohb import run_search
from powder_codesign.search.config import SearchConfig, preset
from powder_codesign.search.grid import run_grid
from powder_codesign.search.objective import Objective
from powder_codesign.search.registry import Registry, TrialRecord

search = run_search
grid = run_grid

__all__ = ["Objective", "Registry", "SearchConfig", "TrialRecord", "grid", "preset", "run_grid", "run_search",
           "search"]
