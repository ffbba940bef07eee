"""``make bench``: speed figures, printed as ``BENCH <name> <value> <unit>``.

Ratios compare two measurements taken side by side in the same process.
"""

from __future__ import annotations

import time
from pathlib import Path

from cosim.execution import Execution
from cosim.observers import Collector
from cosim.scenario import load_scenario
from models.closed_loop import ClosedLoop, LoopConfig

REPO = Path(__file__).resolve().parents[1]
EXPERIMENT_I = REPO / "scenarios" / "experiment1" / "model-guided_wooden_door_od1.3.yaml"


def _best_of(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def bench(repeats: int = 3) -> dict[str, tuple[float, str]]:
    cfg = LoopConfig(od=1.3, target="wooden_door", start_range_m=2.5, duration_s=300.0,
                     method="thesis-deployed", seed=1)
    scenario = load_scenario(EXPERIMENT_I)
    # Both sides keep the rows in memory; neither writes files, computes metrics or plots.
    cosim = _best_of(lambda: Execution(scenario, observers=[Collector()]).run(), repeats)
    direct = _best_of(lambda: ClosedLoop(cfg).run(), repeats)
    return {"cosim_over_direct": (cosim / direct, "ratio"),
            "cosim_300s_wall": (cosim, "s"), "direct_300s_wall": (direct, "s"),
            "realtime_factor": (300.0 / cosim, "sim_s_per_wall_s")}


def main() -> None:
    for name, (value, unit) in bench().items():
        print(f"BENCH {name} {value:.4g} {unit}")


if __name__ == "__main__":
    main()
