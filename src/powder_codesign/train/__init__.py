"""Inner loop: SAC policies per design, their evaluation, and a scripted baseline with its per-design tuning
(SPEC §4)."""

from powder_codesign.train.baseline import GAIN_BOUNDS, ScriptedController
from powder_codesign.train.checkpoint import CheckpointError
from powder_codesign.train.evaluate import EvaluationResult, evaluate
from powder_codesign.train.run import SACSettings, TrainingRun, train
from powder_codesign.train.tuning import BaselineTuning, tune_baseline

__all__ = ["GAIN_BOUNDS", "BaselineTuning", "CheckpointError", "EvaluationResult", "SACSettings",
           "ScriptedController", "TrainingRun", "evaluate", "train", "tune_baseline"]
