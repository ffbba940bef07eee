"""`improved`'s goal, one cell at a time: within 0.1 m of the true optimum in <= 20 s and a
final cost no higher than model-guided's. Where the true cost is flat (the ranges within one
resolvable cost step of J*, ``models.optimum.plateau``, reach beyond 0.1 m of the optimum)
every range of that plateau counts as the optimum. A final cost counts as higher only by
more than the larger of that step (``models.optimum.cost_resolution``: one driver step of 100
on one of the 20 beams, the least difference of J a scan resolves) and 1 % of model-guided's
cost (the issue's example tolerance): both are medians of noisy means, and where the optimum
lies against the 4.8 m protection limit model-guided's unprojected ESC rides that limit."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lidar_esc.reproduce import analysis as an
from lidar_esc.reproduce.checks import Check
from models.cost import cost_preset
from models.optimum import cost_resolution

GOAL_S = 20.0  # median seconds to stay within 0.1 m of the true optimum (or on its plateau)
COST_TOL = cost_resolution(cost_preset("deployed"))
COST_SHARE = 0.01  # of model-guided's final cost


@dataclass(frozen=True)
class Cell:
    """One cell's medians over seeds."""

    time_s: float  # time to stay within 0.1 m, or on the plateau
    cost: float  # improved's final mean cost
    cost_mg: float  # model-guided's
    optimum: float  # the true optimum (m)
    plateau: tuple[float, float]  # the ranges within COST_TOL of J* (m)

    @property
    def flat(self) -> bool:
        lo, hi = self.plateau
        return lo < self.optimum - 0.1 or hi > self.optimum + 0.1

    @property
    def tolerance(self) -> float:
        share = COST_SHARE * abs(self.cost_mg) if np.isfinite(self.cost_mg) else 0.0
        return max(COST_TOL, share)

    @property
    def cost_ok(self) -> bool:
        return self.cost <= self.cost_mg + self.tolerance

    @property
    def time_ok(self) -> bool:
        return self.time_s <= GOAL_S

    def where(self) -> str:
        lo, hi = self.plateau
        return (f"optimum {self.optimum:.2f} m, flat from {lo:.2f} to {hi:.2f} m (J within "
                f"{COST_TOL:g} of J*)" if self.flat else f"optimum {self.optimum:.2f} m")


def cell(values, values_mg) -> Cell:
    """``values(name)``: improved's values of a metric over seeds; ``values_mg``: the same of
    model-guided."""
    lo = [v for v in values("plateau_lo_m") if np.isfinite(v)]
    hi = [v for v in values("plateau_hi_m") if np.isfinite(v)]
    opt = an.median(values("true_optimal_range_m"))
    return Cell(an.median(values("time_to_plateau_s")), an.median(values("final_mean_cost")),
                an.median(values_mg("final_mean_cost")), opt,
                (min(lo) if lo else opt, max(hi) if hi else opt))


def checks(c: Cell, where: str) -> list[Check]:
    """The two checks of one cell (Experiment I)."""
    tol = f" + {c.tolerance:.3g}"
    return [Check.of(f"improved within 0.1 m of the optimum, or on its plateau, in <= "
                     f"{GOAL_S:g} s, {where}", f"median {an.fmt(c.time_s)} s", c.time_ok,
                     c.where()),
            Check.of(f"improved final mean cost <= model-guided{tol}, {where}",
                     f"{c.cost:.2f} vs {c.cost_mg:.2f}", c.cost_ok,
                     f"{c.cost:.3f} against {c.cost_mg:.3f}; {c.where()}")]
