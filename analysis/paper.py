"""The paper's numbers, as data: Tables 1-6 and Figs. 5 and 13 of Wang, Li & Lin (2013), and the one map
from our metrics to the paper's columns.

Nothing here computes or imports: ``paper_table`` makes the tables' writers of ``TABLES``, ``grid_figure``
the figures' of ``FIGURES``; the claims, the calibration and the confirmatory run read them from there.
"""

# our metric -> the paper's column ("Std." is the spread of LE in Tables 1-4 and of the trials in 5-6)
COLUMN = {
    "LE": "LE",
    "LE_std": "Std.",
    "cumulative": "Cumulative",
    "TS": "TS",
    "TLE": "TLE",
    "success": "Success",
    "P_steps": "P",
    "trials": "Trial",
    "trials_std": "Std.",
}

# number -> the table: its title, task, whether its rows are the backward-Q ones, and per method (in the
# paper's row order) its columns. "P" is the steps from the start cell P of Example 1's text, not the
# tables: for BQQ and BQSA at alpha_b 0.9 and BQESL at 0.3, not at Table 2's 0.5.
TABLES = {
    1: {  # Table 1: the six methods on the cliff walk (Example 1), 100 runs.
        "title": "cliff walking, the six methods",
        "task": "cliffwalk",
        "backward": False,
        "paper": {
            "q": {
                "LE": 35.767,
                "Std.": 10.868,
                "Cumulative": -35.492,
                "TS": 405.22,
                "Success": 1,
                "Time": 1.238,
                "P": 13.74,
            },
            "sarsa": {
                "LE": 31.029,
                "Std.": 6.826,
                "Cumulative": -26.491,
                "TS": 427.74,
                "Success": 1,
                "Time": 1.020,
                "P": 15.8,
            },
            "adaptive-q": {
                "LE": 34.448,
                "Std.": 0.924,
                "Cumulative": -26.782,
                "TS": 422.23,
                "Success": 0.978,
                "Time": 1.271,
            },
            "eql": {"LE": 27.549, "Std.": 1.800, "Cumulative": -18.310, "TS": 397.56, "Success": 1, "Time": 1.420},
            "esl": {
                "LE": 13.765,
                "Std.": 0.413,
                "Cumulative": -3.601,
                "TS": 405.97,
                "Success": 1,
                "Time": 0.732,
                "P": 13.8,
            },
            "sa-q": {"LE": 25.612, "Std.": 4.819, "Cumulative": -19.854, "TS": 405.72, "Success": 1, "Time": 0.849},
        },
    },
    2: {  # Table 2: the six methods with backward Q-learning on the cliff walk (alpha_b 0.5, gamma_b 0.95).
        "title": "cliff walking, with backward Q-learning",
        "task": "cliffwalk",
        "backward": True,
        "paper": {
            "q": {
                "LE": 31.096,
                "Std.": 10.412,
                "Cumulative": -28.567,
                "TS": 397.94,
                "Success": 1,
                "Time": 1.297,
                "P": 13,
            },
            "sarsa": {
                "LE": 27.802,
                "Std.": 5.891,
                "Cumulative": -22.794,
                "TS": 404.56,
                "Success": 1,
                "Time": 1.117,
                "P": 13.02,
            },
            "adaptive-q": {"LE": 33.166, "Std.": 0.741, "Cumulative": -25.500, "TS": 397, "Success": 1, "Time": 1.487},
            "eql": {"LE": 25.741, "Std.": 1.755, "Cumulative": -16.406, "TS": 397.02, "Success": 1, "Time": 1.452},
            "esl": {
                "LE": 12.365,
                "Std.": 0.345,
                "Cumulative": -2.185,
                "TS": 400.86,
                "Success": 1,
                "Time": 0.730,
                "P": 13.4,
            },
            "sa-q": {"LE": 23.144, "Std.": 4.885, "Cumulative": -16.216, "TS": 402.60, "Success": 1, "Time": 0.961},
        },
    },
    3: {  # Table 3: the six methods on the mountain car (Example 2), 100 runs.
        "title": "mountain car, the six methods",
        "task": "mountaincar",
        "backward": False,
        "paper": {
            "q": {
                "LE": 298.405,
                "Std.": 56.638,
                "Cumulative": -108.614,
                "TLE": 118.804,
                "Success": 0.940,
                "Time": 7.896,
            },
            "sarsa": {
                "LE": 255.612,
                "Std.": 54.600,
                "Cumulative": -62.746,
                "TLE": 119.384,
                "Success": 0.937,
                "Time": 6.133,
            },
            "adaptive-q": {
                "LE": 197.359,
                "Std.": 35.276,
                "Cumulative": 1.202,
                "TLE": 126.706,
                "Success": 0.861,
                "Time": 5.408,
            },
            "eql": {
                "LE": 158.093,
                "Std.": 81.426,
                "Cumulative": 40.442,
                "TLE": 97.068,
                "Success": 0.968,
                "Time": 6.388,
            },
            "esl": {
                "LE": 140.908,
                "Std.": 33.479,
                "Cumulative": 58.933,
                "TLE": 102.125,
                "Success": 0.972,
                "Time": 5.344,
            },
            "sa-q": {
                "LE": 157.765,
                "Std.": 30.010,
                "Cumulative": 41.165,
                "TLE": 116.138,
                "Success": 0.943,
                "Time": 3.889,
            },
        },
    },
    4: {  # Table 4: the six methods with backward Q-learning on the mountain car (alpha_b 0.05, gamma_b 0.99).
        "title": "mountain car, with backward Q-learning",
        "task": "mountaincar",
        "backward": True,
        "paper": {
            "q": {
                "LE": 267.300,
                "Std.": 37.850,
                "Cumulative": -75.975,
                "TLE": 112.567,
                "Success": 0.983,
                "Time": 8.272,
            },
            "sarsa": {
                "LE": 239.272,
                "Std.": 47.329,
                "Cumulative": -45.876,
                "TLE": 112.575,
                "Success": 0.969,
                "Time": 6.949,
            },
            "adaptive-q": {
                "LE": 192.604,
                "Std.": 33.462,
                "Cumulative": 6.500,
                "TLE": 121.156,
                "Success": 0.898,
                "Time": 6.123,
            },
            "eql": {
                "LE": 144.703,
                "Std.": 45.925,
                "Cumulative": 54.428,
                "TLE": 98.406,
                "Success": 0.983,
                "Time": 6.724,
            },
            "esl": {
                "LE": 132.844,
                "Std.": 30.283,
                "Cumulative": 67.178,
                "TLE": 98.295,
                "Success": 0.982,
                "Time": 5.852,
            },
            "sa-q": {
                "LE": 154.565,
                "Std.": 32.195,
                "Cumulative": 44.251,
                "TLE": 107.320,
                "Success": 0.978,
                "Time": 4.246,
            },
        },
    },
    5: {  # Table 5: Q-learning, Sarsa and SA-Q-learning on the cart-pole (Example 3), 50 runs.
        "title": "cart-pole, three methods",
        "task": "cartpole",
        "backward": False,
        "paper": {
            "q": {"Trial": 649.88, "Std.": 151.88, "Time": 48.83},
            "sarsa": {"Trial": 558.92, "Std.": 198.84, "Time": 40.21},
            "sa-q": {"Trial": 559.80, "Std.": 189.16, "Time": 33.09},
        },
    },
    6: {  # Table 6: the three methods with backward Q-learning on the cart-pole (alpha_b 0.01, gamma_b 0.99).
        "title": "cart-pole, with backward Q-learning",
        "task": "cartpole",
        "backward": True,
        "paper": {
            "q": {"Trial": 553.18, "Std.": 146.52, "Time": 46.46},
            "sarsa": {"Trial": 461.74, "Std.": 136.31, "Time": 39.68},
            "sa-q": {"Trial": 481.92, "Std.": 135.20, "Time": 33.48},
        },
    },
}

# figure -> the grid of BQSA runs it plots: the axes, its two metrics, the (alpha_b, gamma_b) the paper picks.
FIGURES = {
    5: {  # Fig. 5: BQSA on the cliff walk over alpha_b x gamma_b, (a) LE and (b) TS.
        "task": "cliffwalk",
        "alpha_b": (0.1, 0.3, 0.5, 0.7, 0.9),
        "gamma_b": (0.15, 0.35, 0.55, 0.75, 0.95),
        "metrics": ("LE", "TS"),
        "paper_choice": (0.5, 0.95),
    },
    13: {  # Fig. 13: BQSA on the mountain car over alpha_b x gamma_b, (a) LE and (b) success rate.
        "task": "mountaincar",
        "alpha_b": (0.01, 0.03, 0.05, 0.07, 0.09),
        "gamma_b": (0.19, 0.39, 0.59, 0.79, 0.99),
        "metrics": ("LE", "success"),
        "paper_choice": (0.05, 0.99),
    },
}
