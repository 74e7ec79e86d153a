"""Fig. 13 of Wang, Li & Lin (2013): BQSA on the mountain car over alpha_b x gamma_b, (a) LE and (b) success rate."""

from analysis.grid_figure import Grid

FIGURE = Grid(
    13,
    "mountaincar",
    alpha_b=(0.01, 0.03, 0.05, 0.07, 0.09),
    gamma_b=(0.19, 0.39, 0.59, 0.79, 0.99),
    metrics=("LE", "success"),
    paper_choice=(0.05, 0.99),
)
