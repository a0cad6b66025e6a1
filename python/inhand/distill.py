"""``python -m inhand.distill`` (console script ``inhand-distill``): ``inhand distill`` on a Ray
cluster, with the options of :mod:`inhand.train`."""

from __future__ import annotations

import sys
from typing import Sequence

from .train import main as _main


def main(argv: Sequence[str] | None = None) -> int:
    return _main(argv, command="distill")


if __name__ == "__main__":
    sys.exit(main())
