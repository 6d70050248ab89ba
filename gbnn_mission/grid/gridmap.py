"""Grid maps: the planner's world, and their plain-text format.

The text format (shared with ``../shared/scenarios/README.md``): lines starting with ``;`` are
comments; every other line is one row of cells, the first row being the top (highest y).
``.`` free, ``#`` obstacle, ``S`` the start cell (free). Cell ``(x, y)``: x is the column from the
left, y the row from the bottom, both from 0.

Arrays are indexed ``[y, x]`` with row 0 at the bottom, so ``free[y, x]`` is cell (x, y).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gbnn_mission.errors import MapError

Cell = tuple[int, int]

_FREE, _OBSTACLE, _START = ".", "#", "S"


@dataclass(frozen=True)
class GridMap:
    """An occupancy grid: ``free[y, x]`` is True where the vehicle may go.

    Attributes:
        free: boolean array of shape (height, width), row 0 at the bottom.
        start: the start cell (x, y), or None when the map names none.
        name: where the map came from, for messages and reports.
    """

    free: np.ndarray
    start: Cell | None = None
    name: str = "<grid>"
    _hash: int = field(default=0, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        free = np.ascontiguousarray(self.free, dtype=bool)
        if free.ndim != 2 or free.shape[0] == 0 or free.shape[1] == 0:
            raise MapError(f"{self.name}: a grid map needs at least one row and one column")
        free.setflags(write=False)
        object.__setattr__(self, "free", free)
        if self.start is not None:
            self.check_start(self.start)

    @property
    def width(self) -> int:
        return int(self.free.shape[1])

    @property
    def height(self) -> int:
        return int(self.free.shape[0])

    def inside(self, cell: Cell) -> bool:
        x, y = cell
        return 0 <= x < self.width and 0 <= y < self.height

    def is_free(self, cell: Cell) -> bool:
        return self.inside(cell) and bool(self.free[cell[1], cell[0]])

    def check_start(self, cell: Cell) -> Cell:
        """Return ``cell`` if it is a valid start, else raise :class:`MapError` saying why."""
        x, y = int(cell[0]), int(cell[1])
        if not self.inside((x, y)):
            raise MapError(
                f"{self.name}: start ({x}, {y}) is outside the {self.width}x{self.height} map; "
                f"x must be in 0..{self.width - 1} and y in 0..{self.height - 1}"
            )
        if not self.free[y, x]:
            raise MapError(f"{self.name}: start ({x}, {y}) is on an obstacle; choose a free cell")
        return (x, y)

    def with_start(self, cell: Cell) -> "GridMap":
        return GridMap(self.free, start=self.check_start(cell), name=self.name)

    # -- text format -------------------------------------------------------------------------

    @classmethod
    def from_text(cls, text: str, *, name: str = "<text>") -> "GridMap":
        """Parse the text format. Raises :class:`MapError` naming the line that is wrong.

        >>> g = GridMap.from_text("S.#\\n...")
        >>> g.start, g.width, g.height, bool(g.free[1, 2])
        ((0, 1), 3, 2, False)
        """
        rows: list[tuple[int, str]] = []
        for lineno, raw in enumerate(text.splitlines(), start=1):
            line = raw.rstrip("\r\n").rstrip()
            if not line or line.startswith(";"):
                continue
            bad = set(line) - {_FREE, _OBSTACLE, _START}
            if bad:
                ch = sorted(bad)[0]
                raise MapError(
                    f"{name}, line {lineno}: unexpected character {ch!r} at column "
                    f"{line.index(ch) + 1}; use '.' free, '#' obstacle, 'S' start"
                )
            rows.append((lineno, line))
        if not rows:
            raise MapError(f"{name}: no map rows found (only comments or blank lines)")
        width = len(rows[0][1])
        for lineno, line in rows:
            if len(line) != width:
                raise MapError(
                    f"{name}, line {lineno}: row has {len(line)} cells but the first row has "
                    f"{width}; every row must be the same width"
                )
        height = len(rows)
        free = np.zeros((height, width), dtype=bool)
        starts: list[Cell] = []
        for i, (lineno, line) in enumerate(rows):
            y = height - 1 - i
            chars = np.frombuffer(line.encode("ascii"), dtype=np.uint8)
            free[y] = chars != ord(_OBSTACLE)
            starts.extend((int(x), y) for x in np.flatnonzero(chars == ord(_START)))
        if len(starts) > 1:
            raise MapError(f"{name}: {len(starts)} start cells 'S' found; mark exactly one")
        return cls(free, start=starts[0] if starts else None, name=name)

    @classmethod
    def from_file(cls, path: str | Path) -> "GridMap":
        """Read a map file. Raises :class:`MapError` if it cannot be read or parsed."""
        path = Path(path)
        try:
            text = path.read_text(encoding="ascii")
        except FileNotFoundError as err:
            raise MapError(f"{path}: no such map file") from err
        except UnicodeDecodeError as err:
            raise MapError(f"{path}: not a text map (non-ASCII byte at offset {err.start})") from err
        except OSError as err:
            raise MapError(f"{path}: cannot read map file ({err.strerror})") from err
        return cls.from_text(text, name=str(path))

    def to_text(self) -> str:
        """The map in the text format (round-trips through :meth:`from_text`)."""
        lines = []
        for y in range(self.height - 1, -1, -1):
            row = [(_FREE if f else _OBSTACLE) for f in self.free[y]]
            if self.start is not None and self.start[1] == y:
                row[self.start[0]] = _START
            lines.append("".join(row))
        return "\n".join(lines) + "\n"
