"""Regenerate the experiment scenario files (python scenarios/generate.py).

The files are data a user reads and edits; this script only saves typing them out.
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


def main() -> None:
    for od in TABLE_ODS:  # thesis-facts' reading of ESC-only: a second Table 5.5 baseline
        path = HERE / "experiment1" / f"no-lookup_wooden_door_od{od:g}.yaml"
        path.write_text(experiment1("no-lookup", "wooden_door", od))
    for od in TABLE_ODS:  # thesis-facts' reading of the deployed ESC: updates every 0.5 s
        path = HERE / "experiment1" / f"thesis-0.5s_wooden_door_od{od:g}.yaml"
        path.write_text(experiment1("thesis-0.5s", "wooden_door", od))
    for method in (m for m in METHODS if m not in ("no-lookup", "thesis-0.5s")):
        for target in ("wooden_door", "white_paper"):
            for od in ODS:
                path = HERE / "experiment1" / f"{method}_{target}_od{od:g}.yaml"
                path.parent.mkdir(exist_ok=True)
                path.write_text(experiment1(method, target, od))
        path = HERE / "experiment2" / f"{method}_corridor.yaml"
        path.parent.mkdir(exist_ok=True)
        path.write_text(experiment2(method))
        (HERE / "envchange" / f"{method}.yaml").write_text(envchange(method))


if __name__ == "__main__":
    main()
