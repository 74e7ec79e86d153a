"""Table 6 of Wang, Li & Lin (2013): the three methods with backward Q-learning
on the cart-pole (alpha_b 0.01, gamma_b 0.99)."""

from analysis.paper_table import Table

TABLE = Table(
    6,
    "cart-pole, with backward Q-learning",
    "cartpole",
    backward=True,
    paper={
        "q": {"Trial": 553.18, "Std.": 146.52, "Time": 46.46},
        "sarsa": {"Trial": 461.74, "Std.": 136.31, "Time": 39.68},
        "sa-q": {"Trial": 481.92, "Std.": 135.20, "Time": 33.48},
    },
)
