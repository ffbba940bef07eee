"""Regenerate the experiment scenario and reproduction sweep files (python scenarios/generate.py).

The files are data a user reads and edits; this script only saves typing them out, from the
one list of ODs (models.thesis_tables) and the one map of speed laws (models.model_guided).
``tests/test_scenarios.py`` checks that the committed files equal what it writes.
"""

from __future__ import annotations

from pathlib import Path

from models.model_guided import SPEED_LAW_OF
from models.thesis_tables import TABLE_5_5_ODS, THESIS_ODS

HERE = Path(__file__).resolve().parent
TARGET_X = 10.0
# Experiment I's documented start: every method starts 1.0 m from the target, below every
# look-up value (1.56 to 4.7 m) by more than delta0 = 0.4 m, outside the 10 % settling band of
# every final range and 0.3 m clear of the 0.7 m protection limit. The start-range study is
# scenarios/sweeps/start_range.yaml.
START_M = 1.0
ODS = THESIS_ODS
# The scenario label of each ESC preset; its speed law is the one it ran with (SPEED_LAW_OF).
PRESET_OF = {"model-guided": "thesis-deployed", "esc-only": "esc-only", "no-lookup": "no-lookup",
             "thesis-0.5s": "thesis-0.5s", "improved": "improved"}
METHODS = {label: (preset, SPEED_LAW_OF[preset]) for label, preset in PRESET_OF.items()}
# Experiment II's corridor (thesis 5.3.2, Fig. 5.15: white wall, the matte metal bin, the smooth
# metal door bottom, then wood board and white wall). The thesis gives no dimensions: the bin
# (0.5 m wide, 0.4 m proud of the wall) and a 0.9 m door are typical sizes, and the bin starts
# where the carrier, moving at the robot's 0.15 m/s once its ESC has settled, first sees it
# near 45 s, the middle of the thesis's "40 s to 50 s".
CORRIDOR = ("-100:6.4:white_wall@10", "6.4:6.9:matte_metal@9.6", "6.9:8:white_wall@10",
            "8:8.9:smooth_metal@10", "8.9:100:wood_wall_mix@10")
LATERAL_SPEED = 0.15  # m/s: the robot's twist.py, `self.twist.linear.y = 0#-0.15`


def layout() -> str:
    parts = []
    for seg in CORRIDOR:
        y_min, y_max, rest = seg.split(":")
        material, x = rest.split("@")
        parts.append(f"{x}:{material}:{y_min}:{y_max}")
    return ";".join(parts)


def experiment1(method: str, target: str, od: float) -> str:
    esc, pid = METHODS[method]
    name = target.replace("_", " ")
    return f"""# Experiment I (thesis 5.3.1): {method} on the {name} at OD {od:g}.
description: experiment I, {method}, {target}, OD {od:g}
system: ../systems/loop.yaml
stop_time: 300.0
step: 0.1
parameters:
  sensor.od: {od}
  sensor.target: {target}
  sensor.target_x: 10.0
  carrier.x0: {TARGET_X - START_M}  # Experiment I's documented start, {START_M} m from the target
  esc.method: {esc}
  esc.cost: deployed
  pid.controller: {pid}
seed: 1
metrics: lidar-esc
"""


def experiment2(method: str, od: float = 0.0) -> str:
    esc, pid = METHODS[method]
    return f"""# Experiment II (thesis 5.3.2): {method} along a corridor of white wall, a matte
# metal bin, the smooth metal bottom of a door and a wood/white-wall mix. As on the robot, the
# carrier moves in y at {LATERAL_SPEED} m/s once 3 cost messages in a row are below 30 in ESC
# mode, and stops after 3 above 40, in protection and on reaching its look-up range.
description: experiment II corridor, {method}, OD {od:g}
system: ../systems/loop.yaml
stop_time: 150.0
step: 0.1
parameters:
  sensor.od: {od}
  sensor.layout: "{layout()}"
  carrier.x0: 7.0
  pid.lateral_speed: {LATERAL_SPEED}
  esc.method: {esc}
  esc.cost: deployed
  pid.controller: {pid}
seed: 1
metrics: lidar-esc
"""


def envchange(method: str) -> str:
    esc, pid = METHODS[method]
    return f"""# Environment change: the ND filter steps OD 0 -> 1.3 -> 1.9 mid-run ({method}).
description: environment change, {method}, OD 0 -> 1.3 -> 1.9
system: ../systems/loop.yaml
stop_time: 180.0
step: 0.1
parameters:
  sensor.od: 0.0
  sensor.target: wooden_door
  carrier.x0: 7.5
  esc.method: {esc}
  esc.cost: deployed
  pid.controller: {pid}
events:
  - {{t: 60, set: {{sensor.od: 1.3}}}}
  - {{t: 120, set: {{sensor.od: 1.9}}}}
seed: 1
metrics: lidar-esc
"""


TABLE_ODS = TABLE_5_5_ODS  # the ODs of thesis Tables 5.5 to 5.9


SEEDS = tuple(range(1, 11))
CORRIDOR_SEEDS = (1, 2, 3)
MAIN = ("model-guided", "esc-only", "improved")
PHASE = """random:
  seed: 2026
  per: [seed]
  axes:
    esc.dither_phase: {uniform: [0.0, 6.283185]}
"""


def _method_axis(labels) -> str:
    return "\n".join(f"    {m}: {{esc.method: {METHODS[m][0]}, pid.controller: {METHODS[m][1]}}}"
                     for m in labels)


def _list(values) -> str:
    return "[" + ", ".join(f"{v}" for v in values) + "]"


def sweeps() -> dict[str, str]:
    """The reproduction's sweep files (scenarios/sweeps/reproduce/)."""
    ods, table, seeds = _list(ODS), _list(TABLE_ODS), _list(SEEDS)
    return {
        "experiment1.yaml": f"""\
# `lidar-esc reproduce`, Experiment I (thesis 5.3.1): three methods x two targets x seven ODs
# x ten seeds = 420 runs of 300 s from the documented start of the base scenario ({START_M} m).
# Each seed draws a dither phase, the same in every sweep of the reproduction (the robot's
# dither ran on the ROS clock).
description: Experiment I, the three methods on both targets at every OD.
base: ../../experiment1/model-guided_wooden_door_od0.yaml
grid:
  sensor.od: {ods}
  sensor.target: [wooden_door, white_paper]
  method:
{_method_axis(MAIN)}
  seed: {seeds}
{PHASE}report:
  x: sensor.od
  group: method
  metrics: [settling_time_trend_s, time_to_optimum_s, final_mean_cost, final_mean_range_m]
""",
        "baselines.yaml": f"""\
# `lidar-esc reproduce`, the other readings of the thesis's baselines on the wooden door at the
# ODs of Tables 5.5 to 5.9: no-lookup (thesis-facts' ESC-only: the deployed loop without its
# look-up) and thesis-0.5s (the deployed ESC updating every 0.5 s), ten seeds = 80 runs.
description: Experiment I, the other readings of the baselines.
base: ../../experiment1/model-guided_wooden_door_od0.yaml
grid:
  sensor.od: {table}
  method:
{_method_axis(("no-lookup", "thesis-0.5s"))}
  seed: {seeds}
{PHASE}report:
  x: sensor.od
  group: method
  metrics: [settling_time_trend_s, final_mean_cost, final_mean_range_m]
""",
        "experiment2.yaml": f"""\
# `lidar-esc reproduce`, Experiment II (thesis 5.3.2): the corridor for the three methods at
# seven ODs, three seeds = 63 runs of 150 s.
description: Experiment II, the corridor.
base: ../../experiment2/model-guided_corridor.yaml
grid:
  sensor.od: {ods}
  method:
{_method_axis(MAIN)}
  seed: {_list(CORRIDOR_SEEDS)}
{PHASE}report:
  x: sensor.od
  group: method
  metrics: [final_mean_cost, valid_fraction]
""",
        "envchange.yaml": f"""\
# `lidar-esc reproduce`, the environment change (OD 0 -> 1.3 -> 1.9 mid-run): the three
# methods, ten seeds = 30 runs of 180 s.
description: The environment change, OD 0 -> 1.3 -> 1.9.
base: ../../envchange/model-guided.yaml
grid:
  method:
{_method_axis(MAIN)}
  seed: {seeds}
{PHASE}report:
  x: method
  group: method
  metrics: [final_mean_cost]
""",
    }


def files() -> dict[Path, str]:
    """Every file this script writes, by path."""
    out: dict[Path, str] = {}
    for od in TABLE_ODS:  # thesis-facts' reading of ESC-only: a second Table 5.5 baseline
        out[HERE / "experiment1" / f"no-lookup_wooden_door_od{od:g}.yaml"] = experiment1(
            "no-lookup", "wooden_door", od)
    for od in TABLE_ODS:  # thesis-facts' reading of the deployed ESC: updates every 0.5 s
        out[HERE / "experiment1" / f"thesis-0.5s_wooden_door_od{od:g}.yaml"] = experiment1(
            "thesis-0.5s", "wooden_door", od)
    for method in MAIN:
        for target in ("wooden_door", "white_paper"):
            for od in ODS:
                out[HERE / "experiment1" / f"{method}_{target}_od{od:g}.yaml"] = experiment1(
                    method, target, od)
        out[HERE / "experiment2" / f"{method}_corridor.yaml"] = experiment2(method)
        out[HERE / "envchange" / f"{method}.yaml"] = envchange(method)
    for name, text in sweeps().items():
        out[HERE / "sweeps" / "reproduce" / name] = text
    return out


def main() -> None:
    for path, text in files().items():
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)


if __name__ == "__main__":
    main()
