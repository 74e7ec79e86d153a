#!/usr/bin/env bash
# Whole MuJoCo runs timed in two checkouts, alternating, each in a process of its own (its own
# kernel cache), three times: the same runs (seed 0, runs 0..K-1 of bqlmj q under the default
# preset) on the cart-pole and the mountain car, physics mujoco and mujoco-native, in seconds per
# run. The runs' results are printed too: they must agree between trees whose results are
# bit-identical.
#   git worktree add /tmp/old <commit>; analysis/bench/trees.sh /tmp/old .
set -euo pipefail
K=${K:-3}
for i in 1 2 3; do
  for tree in "$@"; do
    tree=$(cd "$tree" && pwd)
    (cd "$tree" && PYTHONPATH="$tree" BQLMJ_CACHE_DIR="${TMPDIR:-/tmp}/bqlmj-kernels-$(basename "$tree")" python -c "
import hashlib, json, time
from bqlmj.config import default_config
from bqlmj.learner import make_task, run, task_key
out = []
for task in ('cartpole', 'mountaincar'):
    for ph in ('mujoco', 'mujoco-native'):
        cfg = default_config(task, 'q', physics=ph)
        t = make_task(*task_key(cfg))
        run(cfg.replace(episodes=1, max_steps=2), 0, 0, t)  # compile or load the kernel
        rows, t0 = [], time.perf_counter()
        for k in range($K):
            r = run(cfg, k, 0, t)
            r.pop('time_s')
            rows.append(r)
        wall = (time.perf_counter() - t0) / $K
        out.append(f'{task} {ph} {wall:.3f} s/run ({hashlib.sha256(json.dumps(rows).encode()).hexdigest()[:8]})')
print('$tree:', '; '.join(out), flush=True)
" 2>&1 | tail -1)
  done
done
