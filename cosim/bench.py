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


def _ssp_pair(repeats: int) -> tuple[float, float]:
    """The same 120 s exported SSP in our master (Jacobi, as libcosim) and in libcosim."""
    import tempfile

    from cosim.export import export
    from cosim.libcosim_run import run_ssp_in_libcosim
    from cosim.scenario import load_ssp_scenario

    with tempfile.TemporaryDirectory() as tmp:
        ssp = export(REPO / "scenarios" / "default.yaml", tmp)["ssp"]
        scenario = load_ssp_scenario(ssp, stop_time=120.0)
        recorded = [("sensor", "R"), ("esc", "R_ref"), ("carrier", "x")]
        scenario.record = recorded
        ours = _best_of(lambda: Execution(scenario, "jacobi", [Collector()]).run(), repeats)
        theirs = _best_of(lambda: run_ssp_in_libcosim(ssp, 120.0, 0.1, recorded), repeats)
    return ours, theirs


def bench(repeats: int = 3) -> dict[str, tuple[float, str]]:
    cfg = LoopConfig(od=1.3, target="wooden_door", start_range_m=2.5, duration_s=300.0,
                     method="thesis-deployed", seed=1)
    scenario = load_scenario(EXPERIMENT_I)
    # Both sides keep the rows in memory; neither writes files, computes metrics or plots.
    cosim = _best_of(lambda: Execution(scenario, observers=[Collector()]).run(), repeats)
    direct = _best_of(lambda: ClosedLoop(cfg).run(), repeats)
    ours_ssp, theirs_ssp = _ssp_pair(repeats)
    return {"cosim_over_direct": (cosim / direct, "ratio"),
            "cosim_over_libcosim": (ours_ssp / theirs_ssp, "ratio"),
            "ssp_120s_ours_wall": (ours_ssp, "s"), "ssp_120s_libcosim_wall": (theirs_ssp, "s"),
            "cosim_300s_wall": (cosim, "s"), "direct_300s_wall": (direct, "s"),
            "realtime_factor": (300.0 / cosim, "sim_s_per_wall_s")}


def main() -> None:
    for name, (value, unit) in bench().items():
        print(f"BENCH {name} {value:.4g} {unit}")


if __name__ == "__main__":
    main()
