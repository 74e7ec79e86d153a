"""python -m analysis.drift: the cart-pole's integrations against the paper's Euler and an RK4 reference."""

import csv

from analysis.drift import main


def test_the_drift_table_orders_the_integrations_by_their_order_of_accuracy(tmp_path, capsys):
    """The paper's Euler is the paper (0 against itself); MuJoCo's RK4 is the reference's scheme at
    one sub-step, within 1e-7 rad of it in one step, far closer than 10 semi-implicit sub-steps,
    which are closer than one; and the table printed is the one written."""
    assert main(["--quick", "--out", str(tmp_path)]) == 0
    rows = {r["integration"]: r for r in csv.DictReader(open(tmp_path / "drift.csv"))}
    paper, base = rows["explicit Euler (Eqs. 13-16, the paper)"], rows["semi-implicit Euler (mj_step, the base)"]
    ref = {k: float(r["step_dtheta_ref_max"]) for k, r in rows.items()}
    assert float(paper["step_dtheta_paper_max"]) == 0.0 and float(paper["trial_fail_differs_from_paper"]) == 0.0
    assert ref["rk4"] < 1e-7 < ref["substeps-10"] < ref["semi-implicit Euler (mj_step, the base)"]
    assert float(base["step_dtheta_paper_max"]) > 0  # MuJoCo's step is not the paper's
    out = capsys.readouterr().out
    assert out.count("\n| ") == 1 + len(rows) and "| rk4 |" in out  # the header row, then one per integration


def test_a_bad_seed_is_one_line_and_exit_2(tmp_path, capsys):
    assert main(["--quick", "--seed", "-1", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["analysis.drift: error: --seed must be in 0..2**63-1, got -1"] and not (tmp_path / "o").exists()


def test_an_out_that_cannot_be_written_is_one_line_and_exit_1(tmp_path, capsys):
    """--out naming a file gave FileExistsError's traceback; the drift goes through the campaigns'
    guarded_main like every analysis tool: one line, exit 1."""
    (tmp_path / "a-file").write_text("")
    assert main(["--quick", "--out", str(tmp_path / "a-file")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("analysis.drift: error: ") and "a-file" in err[0], err
