"""A setting: one named value of a configuration, declared by the unit that reads it.

A method declares its hyperparameters (``Method.settings``), backward Q-learning its own
(``methods.backward.SETTINGS``), a task its protocol settings (``Protocol.settings``, beside
its ``defaults``). ``bqlmj.config`` composes them into a ``Config``, and the command line, the
presets, ``train --help`` and ``summary.json`` read these declarations; none of them lists a
setting by hand.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, Callable, Iterable

KINDS = {bool: "a boolean", int: "an integer", float: "a number", str: "a string"}


@dataclass(frozen=True)
class Setting:
    """``name`` with its ``default``, one line of ``help``, the ``equation`` it belongs to (if
    any) and what it may be: one of ``choices``, or a number ``within`` an interval written as
    in mathematics: ``"(0, 1]"``, ``"[0, 1]"``, ``"(0, inf)"``, ``"1..10000000"`` (integers),
    ``"finite"``. Its type is its default's."""

    name: str
    default: Any
    help: str
    equation: str = ""
    choices: tuple[Any, ...] | None = None
    within: str = ""

    @property
    def kind(self) -> type:
        return type(self.default)

    def describe(self) -> str:
        """The help line as ``train --help`` prints it."""
        return self.help + (f" ({self.equation})" if self.equation else "")

    def check(self, value: Any) -> None:
        """ValueError naming the setting unless ``value`` is of its kind and range."""
        kind = self.kind
        ok = isinstance(value, bool) if kind is bool else isinstance(value, (int, float) if kind is float else kind)
        if not ok or (kind is not bool and isinstance(value, bool)):
            raise ValueError(f"{self.name} must be {KINDS[kind]}, got {value!r}")
        if self.choices is not None and value not in self.choices:
            raise ValueError(f"{self.name} must be one of {', '.join(map(str, self.choices))}, got {value!r}")
        if not self.within:
            return
        inside, words = _interval(self.within)
        try:
            ok = inside(value)
        except OverflowError:  # an integer beyond any float
            ok = False
        if not ok:
            raise ValueError(f"{self.name} must be {words}, got {value!r}")


@functools.cache
def _interval(within: str) -> tuple[Callable[[Any], bool], str]:
    """The test of an interval written as in ``Setting.within``, and its words for an error
    ("in (0, 1]", "> 0 and finite", "an integer in 1..10,000,000"), read once per interval."""
    if within == "finite":
        return math.isfinite, "finite"
    if ".." in within:
        low, high = (int(x) for x in within.split(".."))
        words = f"{'an integer in' if low >= 1 else 'in'} {low:,}..{high:,}"
        return (lambda v: low <= v <= high), words
    left, right = (x.strip() for x in within[1:-1].split(","))
    lo, hi = float(left), float(right)
    above = (lambda v: v > lo) if within[0] == "(" else (lambda v: v >= lo)
    below = (lambda v: v < hi) if within[-1] == ")" else (lambda v: v <= hi)
    words = f"{'>' if within[0] == '(' else '>='} {left} and finite" if right == "inf" else f"in {within}"
    return (lambda v: math.isfinite(v) and above(v) and below(v)), words


def union(groups: Iterable[Iterable[Setting]], where: str = "") -> dict[str, Setting]:
    """One ``name -> Setting`` from groups of declarations, in order; a name declared twice must
    be declared alike (one setting read by two units)."""
    out: dict[str, Setting] = {}
    for s in (s for group in groups for s in group):
        if out.setdefault(s.name, s) != s:
            raise ValueError(f"setting {s.name!r} is declared twice, differently{where}")
    return out
