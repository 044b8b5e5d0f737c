"""Analysis and the run report (SPEC §6): error tables in both fidelities, the fidelity gap and rank
correlation, the anchor-based ranking, a kernel PCA of the designs, figures and a self-contained HTML page."""

from powder_codesign.analysis.build import report
from powder_codesign.analysis.kpca import Embedding, kpca
from powder_codesign.analysis.ranking import RankedDesign, anchor_ranking
from powder_codesign.analysis.runfolder import RunData, load_run

__all__ = ["Embedding", "RankedDesign", "RunData", "anchor_ranking", "kpca", "load_run", "report"]
