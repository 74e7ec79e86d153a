"""Table 2 of Wang, Li & Lin (2013): the six methods with backward Q-learning
on the cliff walk (alpha_b 0.5, gamma_b 0.95).

"P" is the paper's steps from the start cell P (Example 1's text), which it gives for
BQQ and BQSA at alpha_b 0.9 and for BQESL at alpha_b 0.3, not at this table's 0.5."""

from analysis.paper_table import Table

TABLE = Table(
    2,
    "cliff walking, with backward Q-learning",
    "cliffwalk",
    backward=True,
    paper={
        "q": {"LE": 31.096, "Std.": 10.412, "Cumulative": -28.567, "TS": 397.94, "Success": 1, "Time": 1.297, "P": 13},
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
)
