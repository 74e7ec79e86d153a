"""How far the cart-pole's finer integrations drift from the paper's Euler:
``python -m analysis.drift``.

Per step, from random states within the failure bounds and a random action: |delta theta| and
|delta x| after one 0.02 s control step, against the paper's explicit Euler (Eqs. 13-16) and
against a reference (Eqs. 14, 16 as an ODE, classical RK4 in 200 sub-steps). Per trial, from the
same start with the same random actions: the share of trials that fail at another step than the
paper's Euler's and the reference's. The integrations: the paper's Euler, MuJoCo's semi-implicit
step (the base) and the ``substeps-10`` and ``rk4`` variants. The variant study
(``analysis.robustness``) writes the same table into its report as ``drift.csv``; on its own
this prints it, and ``--out DIR`` writes ``DIR/drift.csv``. ``--quick``: 200 states, 20 trials.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from numba import njit

from analysis.campaign import guarded_main
from analysis.common import fmt, write_csv
from bqlmj.tasks import cartpole


@njit(cache=True)
def ode_step(state, action, p, n):
    """The reference: Eqs. (14), (16) as an ODE, integrated by classical RK4 in n sub-steps
    of the 0.02 s control step (``cartpole.accelerations``, the force held)."""
    h = p.dt / n
    force = p.forces[action]
    s = state.copy()
    k = np.empty((4, 4))
    for _ in range(n):
        for j in range(4):
            y = s.copy()
            if j > 0:
                w = 0.5 * h if j < 3 else h
                for i in range(4):
                    y[i] = s[i] + w * k[j - 1, i]
            xa, ta = cartpole.accelerations(y[2], y[3], force, p)
            k[j, 0], k[j, 1], k[j, 2], k[j, 3] = y[1], xa, y[3], ta
        for i in range(4):
            s[i] += h / 6.0 * (k[0, i] + 2.0 * k[1, i] + 2.0 * k[2, i] + k[3, i])
    state[:] = s
    return cartpole.reward_of(cartpole.failure_code(state, p), p)


def integrators() -> dict:
    """name -> (step(state, action) -> terminated), for the drift table."""
    from bqlmj.tasks import backend

    p = cartpole.CartPoleParams().constants()

    def native(variant: str):
        b = backend("cartpole", "mujoco-native", cartpole.CartPoleParams(), integrator="semi-implicit", variant=variant)
        return lambda s, a: b.step_fn(s, a, b.p)[1]

    return {
        "explicit Euler (Eqs. 13-16, the paper)": lambda s, a: cartpole.step(s, a, p)[1],
        "semi-implicit Euler (mj_step, the base)": native(""),
        "substeps-10": native("substeps-10"),
        "rk4": native("rk4"),
        "reference: RK4, 200 sub-steps": lambda s, a: ode_step(s, a, p, 200)[1],
    }


def drift(quick: bool, seed: int = 0) -> list[dict]:
    """Per step: |delta theta| and |delta x| after one control step from random states within
    the failure bounds, against the paper's Euler and against the RK4 reference. Per trial:
    from the same start with the same random actions (at most 1000 steps), the step each
    integration fails at: the share of trials that fail at another step than the paper's
    Euler's and the reference's, and the mean failure step."""
    rng = np.random.default_rng(seed)
    n_states, n_trials = (200, 20) if quick else (5000, 500)
    lim = cartpole.CartPoleParams()
    states = np.c_[
        rng.uniform(-lim.x_limit, lim.x_limit, n_states),
        rng.uniform(-2, 2, n_states),
        rng.uniform(-lim.theta_limit, lim.theta_limit, n_states),
        rng.uniform(-2, 2, n_states),
    ]
    actions = rng.integers(0, cartpole.N_ACTIONS, n_states)
    steps = integrators()
    after = {}
    for name, step in steps.items():
        out = states.copy()
        for i in range(n_states):
            step(out[i], int(actions[i]))
        after[name] = out
    paper, ref = next(iter(steps)), list(steps)[-1]
    starts = np.zeros((n_trials, 4))
    for s in starts:
        cartpole.reset(rng, s)
    plans = rng.integers(0, cartpole.N_ACTIONS, (n_trials, 1000))
    fails = {}
    for name, step in steps.items():
        fails[name] = np.full(n_trials, 1000)
        for k in range(n_trials):
            s = starts[k].copy()
            for t in range(1000):
                if step(s, int(plans[k, t])):
                    fails[name][k] = t
                    break
    rows = []
    for name in steps:
        row = {"integration": name}
        for other in (paper, ref):
            d = np.abs(after[name] - after[other])
            tag = "paper" if other == paper else "ref"
            row[f"step_dtheta_{tag}_median"] = float(np.median(d[:, 2]))
            row[f"step_dtheta_{tag}_max"] = float(d[:, 2].max())
            row[f"step_dx_{tag}_max"] = float(d[:, 0].max())
        row["trial_fail_differs_from_ref"] = float(np.mean(fails[name] != fails[ref]))
        row["trial_fail_differs_from_paper"] = float(np.mean(fails[name] != fails[paper]))
        row["trial_mean_fail_step"] = float(fails[name].mean())
        rows.append(row)
    return rows


def drift_lines(drifts: list[dict]) -> list[str]:
    out = [
        "## How far the finer integrations drift from the paper's Euler (cart-pole)\n",
        "Per step: from random states within the failure bounds (|x| <= 2.4 m, |theta| <= 12 deg, velocities "
        "in [-2, 2]) and a random action, |delta theta| (rad) after one 0.02 s step against the paper's explicit "
        "Euler and against the reference (Eqs. 14, 16 as an ODE, RK4 with 200 sub-steps). Per trial: from "
        "the same start with the same random actions, the share of trials whose failure step differs. "
        "`drift.csv`.\n",
        "| integration | per step vs paper: median, max | per step vs reference: median, max | trials failing "
        "at another step than the paper's / the reference's | mean failure step |",
        "|---|---|---|---|---|",
    ]
    for r in drifts:
        out.append(
            f"| {r['integration']} | {fmt(r['step_dtheta_paper_median'], 3)}, {fmt(r['step_dtheta_paper_max'], 3)}"
            f" | {fmt(r['step_dtheta_ref_median'], 3)}, {fmt(r['step_dtheta_ref_max'], 3)} | "
            f"{fmt(r['trial_fail_differs_from_paper'], 3)} / {fmt(r['trial_fail_differs_from_ref'], 3)} | "
            f"{fmt(r['trial_mean_fail_step'], 4)} |"
        )
    return out + [""]


def main(argv=None) -> int:
    """The command line: the table on stdout (and ``--out``'s drift.csv); 0 done, 2 for a bad
    input, 1 if drift.csv cannot be written."""
    return guarded_main("analysis.drift", _main, argv, journal=False)


def _main(argv) -> int:
    ap = argparse.ArgumentParser(prog="python -m analysis.drift", description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="200 states and 20 trials (a smoke test)")
    ap.add_argument("--seed", type=int, default=0, help="the states', actions' and trials' seed (default: 0)")
    ap.add_argument("--out", type=Path, default=None, help="a folder for drift.csv (default: none, stdout only)")
    args = ap.parse_args(argv)
    if not 0 <= args.seed < 2**63:
        print(f"analysis.drift: error: --seed must be in 0..2**63-1, got {args.seed}", file=sys.stderr)
        return 2
    rows = drift(args.quick, args.seed)
    if args.out is not None:
        write_csv(args.out / "drift.csv", rows)  # atomically, its folder made
    print("\n".join(drift_lines(rows)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
