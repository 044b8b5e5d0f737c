"""Tool morphology: the design space, named designs, geometry, collider, mesh and similarity."""

from powder_codesign.morphology.design import ToolDesign
from powder_codesign.morphology.similarity import similarity, similarity_matrix
from powder_codesign.morphology.space import configuration_space

__all__ = ["ToolDesign", "configuration_space", "similarity", "similarity_matrix"]
