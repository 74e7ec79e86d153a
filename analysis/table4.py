"""Table 4 of Wang, Li & Lin (2013): the six methods with backward Q-learning
on the mountain car (alpha_b 0.05, gamma_b 0.99)."""

from analysis.paper_table import Table

TABLE = Table(
    4,
    "mountain car, with backward Q-learning",
    "mountaincar",
    backward=True,
    paper={
        "q": {"LE": 267.300, "Std.": 37.850, "Cumulative": -75.975, "TLE": 112.567, "Success": 0.983, "Time": 8.272},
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
        "eql": {"LE": 144.703, "Std.": 45.925, "Cumulative": 54.428, "TLE": 98.406, "Success": 0.983, "Time": 6.724},
        "esl": {"LE": 132.844, "Std.": 30.283, "Cumulative": 67.178, "TLE": 98.295, "Success": 0.982, "Time": 5.852},
        "sa-q": {"LE": 154.565, "Std.": 32.195, "Cumulative": 44.251, "TLE": 107.320, "Success": 0.978, "Time": 4.246},
    },
)
