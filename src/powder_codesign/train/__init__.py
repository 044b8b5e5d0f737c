"""Inner loop: learnt policies per design (SAC, TQC, CrossQ or DroQ), their evaluation, and a scripted
baseline with its per-design tuning (SPEC §4)."""

from powder_codesign.train.baseline import GAIN_BOUNDS, ScriptedController
from powder_codesign.train.checkpoint import CheckpointError
from powder_codesign.train.evaluate import EvaluationResult, evaluate
from powder_codesign.train.run import TrainingRun, train
from powder_codesign.train.settings import ALGORITHMS, LearnerSettings
from powder_codesign.train.tuning import BaselineTuning, tune_baseline

__all__ = ["ALGORITHMS", "GAIN_BOUNDS", "BaselineTuning", "CheckpointError", "EvaluationResult", "LearnerSettings",
           "ScriptedController", "TrainingRun", "evaluate", "train", "tune_baseline"]
