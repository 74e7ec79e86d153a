"""A setting: one named value of a configuration, declared by the unit that reads it.

A method declares its hyperparameters (``Method.settings``), backward Q-learning its own
(``methods.backward.SETTINGS``), a task its protocol settings (``TaskSpec.settings``, beside
its ``defaults``). ``bqlmj.config`` composes them into a ``Config``, and the command line, the
presets, ``train --help`` and ``summary.json`` read these declarations; none of them lists a
setting by hand.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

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
    choices: tuple | None = None
    within: str = ""

    @property
    def kind(self) -> type:
        return type(self.default)

    def describe(self) -> str:
        """The help line as ``train --help`` prints it."""
        return self.help + (f" ({self.equation})" if self.equation else "")

    def check(self, value) -> None:
        """ValueError naming the setting unless ``value`` is of its kind and range."""
        kind = self.kind
        ok = isinstance(value, bool) if kind is bool else isinstance(value, (int, float) if kind is float else kind)
        if not ok or (kind is not bool and isinstance(value, bool)):
            raise ValueError(f"{self.name} must be {KINDS[kind]}, got {value!r}")
        if self.choices is not None and value not in self.choices:
            raise ValueError(f"{self.name} must be one of {', '.join(map(str, self.choices))}, got {value!r}")
        try:
            inside = not self.within or _inside(self.within)(value)
        except OverflowError:  # an integer beyond any float
            inside = False
        if not inside:
            raise ValueError(f"{self.name} must be {_say(self.within)}, got {value!r}")


def _say(within: str) -> str:
    if within == "finite":
        return "finite"
    if ".." in within:
        low, high = within.split("..")
        return f"an integer in {int(low):,}..{int(high):,}" if int(low) >= 1 else f"in {int(low):,}..{int(high):,}"
    if within.endswith("inf)"):
        return f"{'>' if within[0] == '(' else '>='} {within[1:].split(',')[0].strip()} and finite"
    return f"in {within}"


def _inside(within: str) -> Callable[[Any], bool]:
    """The test of an interval written as in ``Setting.within``."""
    if within == "finite":
        return math.isfinite
    if ".." in within:
        low, high = (int(x) for x in within.split(".."))
        return lambda v: low <= v <= high
    low, high = (float(x) for x in within[1:-1].split(","))
    above = (lambda v: v > low) if within[0] == "(" else (lambda v: v >= low)
    below = (lambda v: v < high) if within[-1] == ")" else (lambda v: v <= high)
    return lambda v: math.isfinite(v) and above(v) and below(v)


def union(groups, where: str = "") -> dict[str, Setting]:
    """One ``name -> Setting`` from groups of declarations, in order; a name declared twice must
    be declared alike (one setting read by two units)."""
    out: dict[str, Setting] = {}
    for s in (s for group in groups for s in group):
        if out.setdefault(s.name, s) != s:
            raise ValueError(f"setting {s.name!r} is declared twice, differently{where}")
    return out
