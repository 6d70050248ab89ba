"""Grid coverage planners. :func:`plan` is the entry point the rest of the code calls."""

from __future__ import annotations

from typing import Callable

#: Planning modes: "fast" (default; same decisions, see planner/fast.py) and "faithful" (one full
#: network update per move, as in the paper; for study and the paper's figures).
MODES = ("fast", "faithful")
#: How the fast mode runs: "c" (the compiled kernels of planner/fast.py in C: gbnn_mission/native,
#: built at install time), "numba" (the same kernels compiled by numba), "numpy" (the faithful
#: planner's numpy network) or "auto". All three make the same moves (tests/planner/test_fast.py,
#: tests/planner/test_ckernels.py). "auto" takes C whenever the library is built: it loads in a
#: millisecond and plans a 30x30 map in about one; without it, numpy on maps of at most
#: :data:`NUMPY_CELLS` cells (where loading numba and its kernels costs more than the whole plan)
#: and numba above. The faithful mode always runs on numpy.
ENGINES = ("auto", "c", "numba", "numpy")
#: Without the C library, "auto" plans maps of at most this many cells (width x height) on numpy
#: (docs/cli.md, Start-up).
NUMPY_CELLS = 1_600


def auto_engine(cells: int) -> str:
    """The engine "auto" picks for a map of ``cells`` cells (see :data:`ENGINES`)."""
    from gbnn_mission.native import library
    if library() is not None:
        return "c"
    return "numpy" if cells <= NUMPY_CELLS else "numba"


def make_planner(grid, *, start=None, mode: str = "fast", params=None, covered=None,
                 heading=None, advance: int | None = None, use_templates: bool = True,
                 sweep: str = "paper", engine: str = "auto"):
    """A steppable GBNN planner for ``grid`` (``step``/``run``/``add_obstacles``/
    ``remove_obstacles``/``result``). ``engine``: see :data:`ENGINES`. Raises ParameterError for
    an unknown ``mode`` or ``engine``, or the faithful mode asked to run on numba."""
    from gbnn_mission.errors import ParameterError
    if engine not in ENGINES:
        raise ParameterError(f"planning engine {engine!r} is unknown; use one of {', '.join(ENGINES)}")
    if mode not in MODES:
        raise ParameterError(f"planning mode {mode!r} is unknown; use one of {', '.join(MODES)}")
    kw = dict(start=start, params=params, covered=covered, heading=heading, advance=advance,
              use_templates=use_templates, sweep=sweep)
    if mode == "faithful":
        if engine in ("c", "numba"):
            raise ParameterError(f"the faithful mode runs on numpy only, not {engine}; use engine 'auto' or 'numpy'")
        from gbnn_mission.planner.gbnn import GBNNPlanner
        return GBNNPlanner(grid, **kw)
    if engine == "auto":
        engine = auto_engine(grid.width * grid.height)
    if engine == "numpy":
        from gbnn_mission.planner.gbnn import NumpyFastPlanner
        return NumpyFastPlanner(grid, **kw)
    if engine == "c":
        from gbnn_mission.native import library, why_unavailable
        if library() is None:
            raise ParameterError(f"planning engine 'c' is not available: {why_unavailable()}; "
                                 "use engine 'auto' (numba or numpy instead)")
    from gbnn_mission.planner.fast import FastGBNNPlanner
    return FastGBNNPlanner(grid, engine=engine, **kw)


def plan(grid, *, start=None, mode: str = "fast", params=None, covered=None,
         heading=None, advance: int | None = None, use_templates: bool = True,
         progress: Callable[[int, int], None] | None = None, snapshot_step: int | None = None,
         sweep: str = "paper", engine: str = "auto"):
    """Plan complete coverage of ``grid`` with GBNN; returns a :class:`PlanResult`.

    Args:
        grid: the :class:`GridMap`; its start is used unless ``start`` (x, y) is given.
        mode: "fast" (default) or "faithful"; both make the same moves (tests/planner/test_fast.py).
        params: :class:`GBNNParams` (default: the paper's).
        covered: [y, x] bool mask of cells already covered (a replan).
        heading, advance: the vehicle's heading before the first move and the sweep's advance
            direction (+1 / -1 along x); defaults as in planner/base.py.
        progress: called now and then with (covered cells, reachable cells).
        snapshot_step: keep the landscape after that many moves in the result.
        sweep: "paper" (the paper's 8-neighbour rule) or "lanes" (survey-grade: sweeping moves
            along and across the lanes only; see planner/base.py SWEEPS).
        engine: how the fast mode runs, :data:`ENGINES` ("auto": numpy on small maps).

    >>> from gbnn_mission.grid.gridmap import GridMap
    >>> plan(GridMap.from_text("S..\\n.#.\\n...")).total_steps
    7
    """
    planner = make_planner(grid, start=start, mode=mode, params=params, covered=covered,
                           heading=heading, advance=advance, use_templates=use_templates,
                           sweep=sweep, engine=engine)
    return planner.run(progress=progress, snapshot_step=snapshot_step)
