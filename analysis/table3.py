"""Table 3 of Wang, Li & Lin (2013): the six methods on the mountain car (Example 2), 100 runs."""

from analysis.paper_table import Table

TABLE = Table(
    3,
    "mountain car, the six methods",
    "mountaincar",
    backward=False,
    paper={
        "q": {"LE": 298.405, "Std.": 56.638, "Cumulative": -108.614, "TLE": 118.804, "Success": 0.940, "Time": 7.896},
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
        "eql": {"LE": 158.093, "Std.": 81.426, "Cumulative": 40.442, "TLE": 97.068, "Success": 0.968, "Time": 6.388},
        "esl": {"LE": 140.908, "Std.": 33.479, "Cumulative": 58.933, "TLE": 102.125, "Success": 0.972, "Time": 5.344},
        "sa-q": {"LE": 157.765, "Std.": 30.010, "Cumulative": 41.165, "TLE": 116.138, "Success": 0.943, "Time": 3.889},
    },
)
