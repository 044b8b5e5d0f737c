"""Granular powder simulation: a numba position-based-dynamics solver in the moving tool (SPEC §2)."""

from powder_codesign.sim.config import FIDELITIES, SimConfig, fidelity_config
from powder_codesign.sim.materials import Material, ParticleParams, get_material, load_library
from powder_codesign.sim.motion import MotionConfig, MotionLimitError, MotionLimits, MotionPeaks
from powder_codesign.sim.particles import ParticleSystem
from powder_codesign.sim.simulator import PowderSim, StepResult

__all__ = ["FIDELITIES", "Material", "MotionConfig", "MotionLimitError", "MotionLimits", "MotionPeaks",
           "ParticleParams", "ParticleSystem", "PowderSim", "SimConfig", "StepResult", "fidelity_config",
           "get_material", "load_library"]
