"""``python -m bqlmj.variants``: write every task's variant models under models/variants/ (or,
with ``--check``, list the stale ones). The command line of ``bqlmj.variants``, above the
task registry it reads (the variants themselves are data of their tasks, below it)."""

import argparse
import sys

from bqlmj import tasks
from bqlmj.physics import model_path
from bqlmj.variants import model_text


def write_all(check_only: bool = False) -> list[str]:
    """Write every task's variant models under models/variants/ (or, ``check_only``, list
    those that are missing or differ from what their edits make)."""
    stale = []
    for name in tasks.names():
        spec = tasks.get(name)
        for v in spec.physics.variants.values():
            if not v.edits:
                continue
            path, text = model_path(v.file(name)), model_text(spec, v)
            if not path.is_file() or path.read_text() != text:
                stale.append(str(path))
                if not check_only:
                    path.parent.mkdir(parents=True, exist_ok=True)
                    path.write_text(text)
    return stale


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bqlmj.variants", description=(write_all.__doc__ or "").split("\n")[0])
    ap.add_argument("--check", action="store_true", help="only list the files that are stale; exit 1 if any")
    args = ap.parse_args(argv)
    try:
        stale = write_all(args.check)
    except OSError as e:
        print(f"bqlmj.variants: error: {e.filename}: {e.strerror}", file=sys.stderr)
        return 2
    for s in stale:
        print(("stale: " if args.check else "wrote: ") + s)
    return 1 if args.check and stale else 0


if __name__ == "__main__":
    sys.exit(main())
