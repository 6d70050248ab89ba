"""The five obstacle-edge path templates of the paper's Fig. 3 (Sec. 2.4).

The paper's sweep runs top-to-bottom lanes advancing left to right. Its neighbours are numbered
clockwise from the bottom-left: 1 bottom-left, 2 left, 3 top-left, 4 top, 5 top-right, 6 right,
7 bottom-right, 8 bottom. In the paper's frame:

a) heading up, obstacle above (4), 6 uncovered: go to 6; then, if 7 is uncovered, go there next.
b) heading down, obstacle below (8), 6 uncovered: go to 6; then, if 5 is uncovered, go there next.
c) heading up, obstacle bottom-left (1), 2 uncovered: go to 2.
d) heading down, obstacle top-left (3), 2 uncovered: go to 2.
e) heading right to left, obstacle bottom-right (7), 8 uncovered: go to 8.

"Obstacle" includes the map's edge (no neuron there), which is what turns lanes at the boundary.
For a sweep that advances right to left the templates are mirrored (``advance = (-1, 0)``); a
survey whose lanes run at another angle is gridded in a frame rotated to its lanes, so the lane
axis is always the grid's y axis.
"""

from __future__ import annotations

from dataclasses import dataclass

Vec = tuple[int, int]

UP, DOWN, LEFT, RIGHT = (0, 1), (0, -1), (-1, 0), (1, 0)
# Paper neighbour numbers as offsets in the paper's frame.
N = {1: (-1, -1), 2: (-1, 0), 3: (-1, 1), 4: (0, 1), 5: (1, 1), 6: (1, 0), 7: (1, -1), 8: (0, -1)}


@dataclass(frozen=True)
class Template:
    name: str
    heading: Vec   # previous heading that arms the template
    blocked: int   # neighbour that must be an obstacle (or off the map)
    target: int    # neighbour that must be uncovered: the move
    then: int | None = None  # neighbour of the *original* cell to take next, if uncovered


TEMPLATES: tuple[Template, ...] = (
    Template("a", UP, blocked=4, target=6, then=7),
    Template("b", DOWN, blocked=8, target=6, then=5),
    Template("c", UP, blocked=1, target=2),
    Template("d", DOWN, blocked=3, target=2),
    Template("e", LEFT, blocked=7, target=8),
)


#: Templates that end a lane (the cell ahead blocked: step across, then back along the next lane).
#: The survey-grade sweep ("lanes") fires them at covered cells too, so that it turns back in
#: lanes against water it has already swept instead of following its edge in a spiral.
LANE_END_TEMPLATES = frozenset({"a", "b"})


def to_grid(v: Vec, advance_x: int) -> Vec:
    """Paper-frame offset to grid offset; the sweep advances along +x (1) or -x (-1)."""
    return (v[0] * advance_x, v[1])


def match(cell, heading: Vec, advance_x: int, is_blocked, is_uncovered_target, *,
          lane_end=None):
    """The first template that fires at ``cell``, as (template, move, follow-up cell or None).

    ``is_blocked(c)`` tells whether cell c is an obstacle or off the map; ``is_uncovered_target(m)``
    whether the move m from ``cell`` is allowed and lands on an uncovered cell. ``lane_end(c)``
    (default ``is_blocked``) is the test for the cell ahead in a and b, the templates that end a
    lane: the survey-grade sweep also ends a lane at covered water (see LANE_END_TEMPLATES).
    """
    x, y = cell
    for t in TEMPLATES:
        if to_grid(t.heading, advance_x) != tuple(heading):
            continue
        b = to_grid(N[t.blocked], advance_x)
        test = lane_end if (lane_end is not None and t.name in LANE_END_TEMPLATES) else is_blocked
        if not test((x + b[0], y + b[1])):
            continue
        move = to_grid(N[t.target], advance_x)
        if not is_uncovered_target(move):
            continue
        follow = None
        if t.then is not None:
            f = to_grid(N[t.then], advance_x)
            follow = (x + f[0], y + f[1])
        return t, move, follow
    return None
