"""The paper's reproduction (``scripts/reproduce.py``): figure captions, grids read from
``configs/experiment/<fig>.yaml``, and each figure's plot and table. Generic run loading and
seed bands are the package's (``robust_ac.run_dir``, ``robust_ac.report``); the Alg. 5 estimates are
``robust_ac.paper_eval``'s.

Not an installed package: ``scripts/reproduce.py`` imports it by path, next to itself.
"""

from .figures import CAPTIONS, Caption, FigureSpec, figure_spec, load_figures, sweep_params
from .report import final_rows, markdown_table, paper_targets, plot_figure

__all__ = ["CAPTIONS", "Caption", "FigureSpec", "figure_spec", "final_rows", "load_figures",
           "markdown_table", "paper_targets", "plot_figure", "sweep_params"]
