"""GBNN parameters (paper Sec. 3: beta = 0.7, alpha = 2, E = 100, c = 0.5, R = the 8 neighbours)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gbnn_mission.errors import ParameterError


@dataclass(frozen=True)
class GBNNParams:
    """Parameters of the Glasius bio-inspired neural network and of the next-cell rule.

    Attributes:
        beta: gain of the transfer function g (Eq. 2), in (0, 1].
        alpha: decay of the lateral weights W_ij = exp(-alpha |i-j|^2) (Eq. 3), > 0.
        E: magnitude of the external input (Eq. 4): +E uncovered, -E obstacle; >= 1 so that an
            uncovered cell saturates at activity 1.
        c: weight of the turning term y_k in the next-cell rule (Eq. 5), >= 0.
        radius: lateral connections reach this many rings of cells (Chebyshev). 1 is the
            8-neighbourhood, the spec's reading of the paper's "R = 2 ... the 8 neighbours".
    """

    beta: float = 0.7
    alpha: float = 2.0
    E: float = 100.0
    c: float = 0.5
    radius: int = 1

    def __post_init__(self) -> None:
        checks = [
            ("beta", self.beta, lambda v: 0.0 < v <= 1.0, "a gain in (0, 1]; the paper uses 0.7"),
            ("alpha", self.alpha, lambda v: v > 0.0, "a positive decay; the paper uses 2"),
            ("E", self.E, lambda v: v >= 1.0, "at least 1 so uncovered cells saturate; the paper uses 100"),
            ("c", self.c, lambda v: v >= 0.0, "a non-negative turn weight; the paper uses 0.5"),
        ]
        for name, value, ok, hint in checks:
            number = isinstance(value, (int, float)) and not isinstance(value, bool)
            if not number or not math.isfinite(value) or not ok(value):
                raise ParameterError(f"parameter {name}={value!r} is invalid: it must be {hint}")
        if not isinstance(self.radius, int) or isinstance(self.radius, bool) or not 1 <= self.radius <= 3:
            raise ParameterError(
                f"parameter radius={self.radius!r} is invalid: it must be 1 (the 8 neighbours), 2 or 3"
            )

    def weights(self) -> list[tuple[int, int, float]]:
        """The lateral connections (dx, dy, W) of Eq. 3, centre excluded."""
        r = self.radius
        return [
            (dx, dy, math.exp(-self.alpha * (dx * dx + dy * dy)))
            for dy in range(-r, r + 1)
            for dx in range(-r, r + 1)
            if (dx, dy) != (0, 0)
        ]

    def weight_sum(self) -> float:
        return float(sum(w for _, _, w in self.weights()))

    @property
    def covered_ceiling(self) -> float:
        """Upper bound on a covered cell's activity: beta * sum(W) (all neighbours at 1)."""
        return self.beta * self.weight_sum()

    @property
    def choice_is_local(self) -> bool:
        """True when an uncovered neighbour always beats a covered one in Eq. 5.

        Holds while ``c < 1 - beta * sum(W)`` (spec, "Choosing the next cell"); 0.5 < 0.542 at the
        paper's defaults.
        """
        return self.c < 1.0 - self.covered_ceiling

    def as_dict(self) -> dict:
        return {"beta": self.beta, "alpha": self.alpha, "E": self.E, "c": self.c, "radius": self.radius}


def weight_kernel(params: GBNNParams) -> np.ndarray:
    """The weights as a (2r+1, 2r+1) kernel indexed [dy + r, dx + r], centre 0."""
    r = params.radius
    k = np.zeros((2 * r + 1, 2 * r + 1))
    for dx, dy, w in params.weights():
        k[dy + r, dx + r] = w
    return k
