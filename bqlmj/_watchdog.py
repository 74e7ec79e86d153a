"""``python -m bqlmj._watchdog PID``: kill PID's descendants when PID dies, however it dies.

Ray's local instance (raylet, GCS, workers, the dashboard and runtime-env agents) outlives a
driver killed with ``kill -9``. The driver starts this watchdog with a pipe on its stdin; the
watchdog notes PID's descendants every 0.2 s, and when the pipe closes without the word
``done`` (the driver died: the kernel closed its end) it sends SIGKILL to every one it saw
that still runs (the same process: its start time is checked, a reused pid is left alone),
and to their process groups but the driver's and its own: Ray's agents are in the raylet's
group, and an agent reparented before the last look (the kill and a look under load race)
goes down with it. Linux only (it reads /proc); elsewhere it exits at once.
"""

from __future__ import annotations

import os
import select
import signal
import sys


def descendants(root: int) -> set[int]:
    children: dict[int, list[int]] = {}
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        try:
            with open(f"/proc/{name}/stat") as fh:
                ppid = int(fh.read().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue
        children.setdefault(ppid, []).append(int(name))
    out, todo = set(), [root]
    while todo:
        for c in children.get(todo.pop(), []):
            if c not in out:
                out.add(c)
                todo.append(c)
    return out


def _stat(pid: int) -> tuple[str, int, str] | None:
    """(state, process group, start time) of ``pid``, or None if it is gone."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        return fields[0], int(fields[2]), fields[19]
    except (OSError, IndexError, ValueError):
        return None


def running(pids) -> set[int]:
    """Those of ``pids`` that are still running (not gone, not zombies)."""
    return {p for p in pids if (st := _stat(p)) is not None and st[0] != "Z"}


def wait_gone(pids, seconds: float) -> set[int]:
    """Wait up to ``seconds`` for ``pids`` to end; those still running."""
    import time

    end = time.monotonic() + seconds
    while running(pids) and time.monotonic() < end:
        time.sleep(0.05)
    return running(pids)


def main(pid: int) -> int:
    if not os.path.isdir("/proc"):
        return 0
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the driver's Ctrl-C is the driver's
    me, spared = os.getpid(), {os.getpgrp()}
    try:
        spared.add(os.getpgid(pid))  # the driver's group: its shell's or test runner's too
    except ProcessLookupError:
        return 0
    seen: dict[int, str] = {}  # every descendant seen while the driver lived -> its start time
    while True:
        for p in descendants(pid) - {me} - seen.keys():  # each process's start time read once
            st = _stat(p)
            if st is not None:
                seen.setdefault(p, st[2])
        ready, _, _ = select.select([sys.stdin], [], [], 0.2)
        if ready:
            line = sys.stdin.readline()
            if line.strip() == "done":
                return 0
            if line == "":  # EOF: the driver is gone
                break
    groups = set()
    for p, start in seen.items():
        st = _stat(p)
        if st is None or st[2] != start:  # gone, or its pid is another process's now
            continue
        groups.add(st[1])
        try:
            os.kill(p, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
    for g in groups - spared:
        try:
            os.killpg(g, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
    return 0


if __name__ == "__main__":
    sys.exit(main(int(sys.argv[1])))
