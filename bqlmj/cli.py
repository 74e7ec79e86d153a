"""The ``bqlmj`` console script: ``bqlmj train cartpole`` is ``python -m bqlmj.train cartpole``;
``bqlmj --version`` prints the version."""

from __future__ import annotations

import sys

COMMANDS = {"train": "bqlmj.train", "variants": "bqlmj.variants.__main__"}
USAGE = "usage: bqlmj {train,variants} ... | bqlmj --version | bqlmj --help"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] in ("-h", "--help"):
        print(
            USAGE + "\n\n  train     learn a task under the paper's protocol (python -m bqlmj.train)\n"
            "  variants  write the physics variants' models (python -m bqlmj.variants)"
        )
        return 0 if argv else 2
    if argv[0] == "--version":
        from bqlmj import __version__

        print(f"bqlmj {__version__}")
        return 0
    if argv[0] not in COMMANDS:
        print(f"bqlmj: error: unknown command {argv[0]!r}; {USAGE}", file=sys.stderr)
        return 2
    import importlib

    module = importlib.import_module(COMMANDS[argv[0]])
    sys.argv = [f"bqlmj {argv[0]}", *argv[1:]]
    return module.main(argv[1:])


if __name__ == "__main__":
    sys.exit(main())
