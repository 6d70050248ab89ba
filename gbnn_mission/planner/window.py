"""The faithful landscape at time t on a window, rebuilt from the log of input changes.

The faithful planner updates the whole network once per move (Eq. 1-4). Its activities at move
t depend only on the inputs I (Eq. 4) of the moves before, and the update forgets: a covered
cell's activity is beta * sum_j W_ij x_j^+ (gain beta * sum(W) ~ 0.43 < 1 per update), so what
happened T moves ago weighs at most 0.43^T, and what lies R cells away about 0.16^R (Table 1).
So the activities on a window at time t are recomputed by running Eq. 1-2 on the window alone
over the last T moves, starting from the saturated values of Eq. 4 (1 uncovered, -1 obstacle,
0 covered) T moves back, with the inputs replayed from the log. With T reaching back to the
first move and the window covering the map the result is the faithful landscape bit for bit.
"""

from __future__ import annotations

import numpy as np

from gbnn_mission.planner import kernels
from gbnn_mission.planner.params import GBNNParams

#: Eq. 4 input code of each cell state (uncovered, covered, obstacle, unreachable): +E, 0, -E, 0.
CODE = np.array([1, 0, -1, 0], dtype=np.int8)
#: The saturated activity that starts a replay, by code index (code + 1): -1, 0, 1.
GUESS = np.array([-1.0, 0.0, 1.0])


class WindowLandscape:
    """Replays the network on windows of a planner's map.

    Args:
        params: the GBNN parameters (weights, beta, E).
    """

    def __init__(self, params: GBNNParams):
        self.params = params
        offs = params.weights()
        self.r = params.radius
        self.ox = np.array([o[0] for o in offs], dtype=np.int64)
        self.oy = np.array([o[1] for o in offs], dtype=np.int64)
        self.ow = np.array([o[2] for o in offs], dtype=np.float64)

    def activity(self, state: np.ndarray, log: np.ndarray, nlog: int, box, t: int, history: int):
        """Activities x(t) on ``box = (y0, y1, x0, x1)`` replaying ``history`` moves (all if t <
        history). ``log[:, :nlog]`` columns are (time, flat index, old code, new code), in time
        order.

        Returns ``(x, ival)``: the activities padded by the weight radius, and the window's input
        as it is now (with changes logged after t applied), ready for further updates.
        """
        y0, y1, x0, x1 = box
        h, w = state.shape
        r, E = self.r, self.params.E
        codes = CODE[state[y0:y1, x0:x1]]
        t0 = max(-1, t - history)
        ev = log[:, np.searchsorted(log[0, :nlog], np.int32(t0), side="right"):nlog].T
        fy, fx = ev[:, 1] // w, ev[:, 1] % w
        sel = (fy >= y0) & (fy < y1) & (fx >= x0) & (fx < x1)
        ev, fy, fx = ev[sel], fy[sel] - y0, fx[sel] - x0
        if len(ev):  # undo: each cell's code before its first change after t0
            _, first = np.unique(ev[:, 1], return_index=True)
            codes[fy[first], fx[first]] = ev[first, 2]
        x = np.zeros((y1 - y0 + 2 * r, x1 - x0 + 2 * r))
        # the pad: no neuron off the map; inside the map, the saturated guess of the state now
        py0, py1, px0, px1 = max(y0 - r, 0), min(y1 + r, h), max(x0 - r, 0), min(x1 + r, w)
        x[py0 - y0 + r:py1 - y0 + r, px0 - x0 + r:px1 - x0 + r] = \
            np.maximum(GUESS[CODE[state[py0:py1, px0:px1]] + 1], 0.0)
        if t0 >= 0:
            x[r:r + y1 - y0, r:r + x1 - x0] = GUESS[codes + 1]
        else:
            x[r:r + y1 - y0, r:r + x1 - x0] = 0.0
        ival = np.where(codes > 0, E, np.where(codes < 0, -E, 0.0))
        ev_t = np.ascontiguousarray(ev[:, 0], dtype=np.int64)
        ev_c = np.ascontiguousarray(ev[:, 3], dtype=np.int8)
        x = kernels.simulate(x, ival, codes, ev_t, fy.astype(np.int64), fx.astype(np.int64), ev_c,
                             t0, t, r, self.ox, self.oy, self.ow, self.params.beta, E)
        late = ev_t > t
        if late.any():  # changes after t (a map change not yet seen by an update)
            ival[fy[late], fx[late]] = np.where(ev_c[late] > 0, E, np.where(ev_c[late] < 0, -E, 0.0))
        return x, ival
