"""Table 5 of Wang, Li & Lin (2013): Q-learning, Sarsa and SA-Q-learning on the cart-pole (Example 3), 50 runs."""

from analysis.paper_table import Table

TABLE = Table(
    5,
    "cart-pole, three methods",
    "cartpole",
    backward=False,
    paper={
        "q": {"Trial": 649.88, "Std.": 151.88, "Time": 48.83},
        "sarsa": {"Trial": 558.92, "Std.": 198.84, "Time": 40.21},
        "sa-q": {"Trial": 559.80, "Std.": 189.16, "Time": 33.09},
    },
)
