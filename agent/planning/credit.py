"""The credit (trust) mechanism of the improved contract net: bid (6) and update (7)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CreditParams:
    """Parameters of formulas (6) and (7); section 4.1 / Table 2 defaults.

    The instance and fleet files carry the same four numbers (their ``credit`` section);
    the adapters that read them build this object, which checks them once here.
    """

    alpha: float = 0.3  # credit weight in the bid (6)
    beta: float = 10.0  # credit upper limit
    xi: float = 2.0  # reward per completed task (7)
    initial: float = 5.0  # initial credit per robot and task kind

    def __post_init__(self) -> None:
        if not 0.0 <= self.alpha <= 1.0:
            raise ValueError(f"credit alpha = {self.alpha} not understood: must be within [0, 1].")
        if not self.beta > 0.0:
            raise ValueError(f"credit beta = {self.beta} not understood: must be > 0.")
        if self.xi < 0.0:
            raise ValueError(f"credit xi = {self.xi} not understood: must be >= 0.")
        if self.initial < 0.0:
            raise ValueError(f"credit initial = {self.initial} not understood: must be >= 0.")

    def normalised(self, credit: float) -> float:
        """CrV* = CrV / beta."""
        return credit / self.beta


def normalised_credit(credit: np.ndarray | float, beta: float) -> np.ndarray | float:
    """CrV*(i, j) = CrV(i, j) / beta, the right-hand part of formula (6)."""
    return np.asarray(credit, dtype=np.float64) / beta


def credit_bid(travel_cost: np.ndarray | float, credit: np.ndarray | float, alpha: float, beta: float) -> np.ndarray:
    """Formula (6): Bid(i, j) = C(t_j) * (1 - alpha * CrV(i, j) / beta); lowest bid wins."""
    return np.asarray(travel_cost, dtype=np.float64) * (1.0 - alpha * normalised_credit(credit, beta))


def update_credit(credit: float, completed: bool, xi: float, beta: float) -> float:
    """Formula (7): CrV + xi on completion, CrV / 2 on failure; kept within [0, beta]."""
    new = credit + xi if completed else credit / 2.0
    return float(min(max(new, 0.0), beta))


class CreditTable:
    """CrV(i, k) per robot i and task kind k, with the update rule (7).

    Kinds are strings (``move``, ``load`` ...); a kind never seen starts at ``initial``.
    """

    def __init__(self, n_robots: int, initial: float, xi: float, beta: float) -> None:
        self.initial, self.xi, self.beta = float(initial), float(xi), float(beta)
        self.n_robots = n_robots
        self._table: dict[str, np.ndarray] = {}

    def column(self, kind: str) -> np.ndarray:
        col = self._table.get(kind)
        if col is None:
            col = self._table[kind] = np.full(self.n_robots, min(self.initial, self.beta))
        return col

    def of(self, robot: int, kind: str) -> float:
        return float(self.column(kind)[robot])

    def normalised(self, kinds: list[str]) -> np.ndarray:
        """CrV* (n_robots, len(kinds)) for a list of task kinds."""
        if not kinds:
            return np.zeros((self.n_robots, 0))
        return np.stack([self.column(k) for k in kinds], axis=1) / self.beta

    def record(self, robot: int, kind: str, completed: bool) -> float:
        col = self.column(kind)
        col[robot] = update_credit(float(col[robot]), completed, self.xi, self.beta)
        return float(col[robot])

    def as_dict(self, robot_ids: list[str]) -> dict[str, dict[str, float]]:
        return {rid: {k: float(v[i]) for k, v in sorted(self._table.items())} for i, rid in enumerate(robot_ids)}
