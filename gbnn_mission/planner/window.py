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

    def __init__(self, params: GBNNParams, kernels=None):
        self.params = params
        self._kernels = kernels  # planner/kernels.py (numba, the default) or planner/ckernels.py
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

        The replay (kernels.replay, compiled): the window's codes now are undone to their values
        just after t - history, from the log; the window starts from their saturated values (GUESS;
        0 if the history reaches the first move), its pad from the saturated values of the state
        now (no neuron off the map); then Eq. 1-2 runs to t with the logged changes applied.
        """
        kernels = self._kernels
        if kernels is None:
            from gbnn_mission.planner import kernels  # numba: imported by the fast planner first
        y0, y1, x0, x1 = (int(v) for v in box)
        return kernels.replay(state, log, nlog, y0, y1, x0, x1, int(t), int(history), self.r,
                              self.ox, self.oy, self.ow, float(self.params.beta),
                              float(self.params.E))
