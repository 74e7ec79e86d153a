"""Table 1 of Wang, Li & Lin (2013): the six methods on the cliff walk (Example 1), 100 runs.

"P" is the paper's steps from the start cell P (Section 4, Example 1's text, not the table)."""

from analysis.paper_table import Table

TABLE = Table(
    1,
    "cliff walking, the six methods",
    "cliffwalk",
    backward=False,
    paper={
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
)
