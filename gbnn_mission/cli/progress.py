"""A progress bar for long plans: on a terminal only, silent with --quiet or --json."""

from __future__ import annotations

import sys
from contextlib import contextmanager

#: Plans with fewer cells finish too fast for a bar to help.
MIN_CELLS = 250_000


@contextmanager
def plan_progress(cells: int, *, quiet: bool = False):
    """Yield a ``progress(covered, reachable)`` callback drawing a tqdm bar on stderr, or None
    when the bar is not wanted (quiet, small map, or stderr not a terminal)."""
    if quiet or cells < MIN_CELLS or not sys.stderr.isatty():
        yield None
        return
    from tqdm import tqdm

    bar = tqdm(total=cells, unit="cell", unit_scale=True, desc="plan", file=sys.stderr, leave=False)

    def update(covered: int, reachable: int) -> None:
        bar.total = reachable
        bar.update(max(0, covered - bar.n))
    try:
        yield update
    finally:
        bar.close()
