"""powder-codesign: co-design of a powder-dispensing tool and the policy that uses it."""

from powder_codesign.env import register_envs
from powder_codesign.morphology import ToolDesign, similarity, similarity_matrix

register_envs()

__version__ = "0.1.0"
__all__ = ["ToolDesign", "__version__", "similarity", "similarity_matrix"]
