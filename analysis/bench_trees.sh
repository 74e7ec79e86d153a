#!/usr/bin/env bash
# Alternate bqlmj q's MuJoCo rates against raw mj_step between two checkouts, each in a
# process of its own (its own kernel cache), three times:
#   git worktree add /tmp/old <commit>; analysis/bench_trees.sh /tmp/old .
set -euo pipefail
for i in 1 2 3; do
  for tree in "$@"; do
    tree=$(cd "$tree" && pwd)
    (cd "$tree" && PYTHONPATH="$tree" BQLMJ_CACHE_DIR="${TMPDIR:-/tmp}/bqlmj-kernels-$(basename "$tree")" python -c "
import sys; sys.path.insert(0, 'analysis'); sys.argv = ['bench']
import bench
raw = bench.raw_mj_step_rate(3.0)
out = [f'raw mj_step {raw / 1e6:.3f} M']
for ph in ('mujoco', 'mujoco-native'):
    r = bench.bqlmj_rate('q', 3.0, physics=ph)
    out.append(f'{ph} {r / 1e6:.3f} M ({r / raw:.2f}x)')
print('$tree:', ', '.join(out), flush=True)
" 2>&1 | tail -1)
  done
done
