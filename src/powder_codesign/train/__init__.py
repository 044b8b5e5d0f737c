"""Inner loop: SAC policies per design, their evaluation, and a scripted baseline (SPEC §4)."""

from powder_codesign.train.baseline import ScriptedController
from powder_codesign.train.checkpoint import CheckpointError
from powder_codesign.train.evaluate import EvaluationResult, evaluate
from powder_codesign.train.run import SACSettings, TrainingRun, train

__all__ = ["CheckpointError", "EvaluationResult", "SACSettings", "ScriptedController", "TrainingRun", "evaluate",
           "train"]
