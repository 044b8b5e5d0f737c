"""Inner loop: learnt policies per design (SAC, TQC, CrossQ or DroQ), their evaluation, and a scripted
baseline (SPEC §4)."""

from powder_codesign.train.baseline import ScriptedController
from powder_codesign.train.checkpoint import CheckpointError
from powder_codesign.train.evaluate import EvaluationResult, evaluate
from powder_codesign.train.run import TrainingRun, train
from powder_codesign.train.settings import ALGORITHMS, LearnerSettings

__all__ = ["ALGORITHMS", "CheckpointError", "EvaluationResult", "LearnerSettings", "ScriptedController",
           "TrainingRun", "evaluate", "train"]
