"""bqlmj's tests, a folder per unit of the package (see CONTRIBUTING.md)."""

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent  # the checkout
