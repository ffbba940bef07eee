"""Regenerate the experiment scenario and reproduction sweep files (python scenarios/generate.py).

The files are data a user reads and edits; this script only saves typing them out, from the
one list of ODs (models.thesis_tables) and the one map of speed laws (models.model_guided).
``tests/test_scenarios.py`` checks that the committed files equal what it writes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from models import identification as idf
from models.identification import Interval
from models.model_guided import EI_WEIGHTS_OF, SPEED_LAW_OF
from models.thesis_tables import TABLE_5_5_ODS, THESIS_ODS

HERE = Path(__file__).resolve().parent
TARGET_X = 10.0
# One start of Experiment I's scenario files: every method starts 1.0 m from the target, below
# every look-up value (1.56 to 4.7 m) by more than delta0 = 0.4 m and 0.3 m clear of the 0.7 m
# protection limit. The thesis gives no start: the reproduction's Tables 5.5 to 5.9 come from
# the band sweep (bands.yaml), over the start range of models.identification.
START_M = 1.0
ODS = THESIS_ODS
# The scenario label of each ESC preset; its speed law is the one it ran with (SPEED_LAW_OF).
PRESET_OF = {"model-guided": "thesis-deployed", "esc-only": "esc-only",
             "esc-only-measured": "esc-only-measured", "no-lookup": "no-lookup",
             "thesis-0.5s": "thesis-0.5s", "algorithm1": "algorithm1", "improved": "improved"}
# (ESC preset, its speed law, its EI network) per scenario label.
METHODS = {label: (preset, SPEED_LAW_OF[preset], EI_WEIGHTS_OF[preset])
           for label, preset in PRESET_OF.items()}
# Experiment II's corridor (thesis 5.3.2, Fig. 5.15: white wall, the matte metal bin, the smooth
# metal door bottom, then wood board and white wall). The thesis gives no dimensions: the bin
# (0.5 m wide, 0.4 m proud of the wall) and a 0.9 m door are typical sizes. The bin's position
# was chosen (issue 12) from an outcome sentence: it starts where the carrier, moving at the
# robot's 0.15 m/s once its ESC has settled, first sees it near 45 s, the middle of the thesis's
# "40 s to 50 s"; the sensitivity sweep moves it by a metre either way.
CORRIDOR = ("-100:6.4:white_wall@10", "6.4:6.9:matte_metal@9.6", "6.9:8:white_wall@10",
            "8:8.9:smooth_metal@10", "8.9:100:wood_wall_mix@10")
LATERAL_SPEED = 0.15  # m/s: the robot's twist.py, `self.twist.linear.y = 0#-0.15`


# The corridor's sensitivity cases (experiment2_sensitivity.yaml): each value that was chosen
# from an outcome sentence, or that a source only brackets, moved to its alternatives. The
# name*k form scales a material's returned power (models/materials.py).
SENSITIVITY = {
    "wall-65%": {"white_wall": "white_wall*0.8125"},  # 65 % of SICK's white: the old choice
    "wall-100%": {"white_wall": "white_wall*1.25"},  # SICK's white plaster
    "bin-40%": {"matte_metal": "matte_metal*3.333"},  # the old 40 % (SICK's wood)
    "smooth-metal-x0.2": {"smooth_metal": "smooth_metal*0.2"},  # haze 5 % (and its lobe)
    "smooth-metal-x2": {"smooth_metal": "smooth_metal*2"},
    "bin-1m-earlier": {"shift": -1.0},
    "bin-1m-later": {"shift": 1.0},
}


def layout(case: dict | None = None) -> str:
    """The corridor layout string; ``case`` swaps materials or moves the bin (SENSITIVITY)."""
    case = case or {}
    parts = []
    for seg in _corridor(case.get("shift", 0.0)):
        y_min, y_max, rest = seg.split(":")
        material, x = rest.split("@")
        parts.append(f"{x}:{case.get(material, material)}:{y_min}:{y_max}")
    return ";".join(parts)


def _corridor(shift: float) -> tuple[str, ...]:
    """CORRIDOR with the bin (and the wall around it) moved by ``shift`` metres along y."""
    if not shift:
        return CORRIDOR
    lo, hi = 6.4 + shift, 6.9 + shift
    return (f"-100:{lo:g}:white_wall@10", f"{lo:g}:{hi:g}:matte_metal@9.6",
            f"{hi:g}:8:white_wall@10") + CORRIDOR[3:]


def experiment1(method: str, target: str, od: float) -> str:
    esc, pid, weights = METHODS[method]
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
  carrier.x0: {TARGET_X - START_M}  # {START_M} m from the target (the thesis gives no start)
  ei.weights: {weights}
  esc.method: {esc}
  esc.cost: deployed
  pid.controller: {pid}
seed: 1
metrics: lidar-esc
"""


def experiment2(method: str, od: float = 0.0) -> str:
    esc, pid, weights = METHODS[method]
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
  ei.weights: {weights}
  esc.method: {esc}
  esc.cost: deployed
  pid.controller: {pid}
seed: 1
metrics: lidar-esc
"""


def envchange(method: str) -> str:
    esc, pid, weights = METHODS[method]
    return f"""# Environment change: the ND filter steps OD 0 -> 1.3 -> 1.9 mid-run ({method}).
description: environment change, {method}, OD 0 -> 1.3 -> 1.9
system: ../systems/loop.yaml
stop_time: 180.0
step: 0.1
parameters:
  sensor.od: 0.0
  sensor.target: wooden_door
  carrier.x0: 7.5
  ei.weights: {weights}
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
    return "\n".join(f"    {m}: {{esc.method: {METHODS[m][0]}, pid.controller: {METHODS[m][1]}, "
                     f"ei.weights: {METHODS[m][2]}}}" for m in labels)


def _list(values) -> str:
    return "[" + ", ".join(f"{v}" for v in values) + "]"


BAND_SEEDS = (1, 2, 3)
BAND_STARTS = tuple(round(float(v), 3) for v in np.linspace(*idf.START_RANGE_M, 8))
# Strata of each gain prior (uniform): the ESC-only runs' identified interval, the model-guided
# runs' session prior (models.identification.model_guided_gain, leave-one-OD-out).
GAIN_STRATA = {"identified": (0.25, 0.75), "session": (0.125, 0.375, 0.625, 0.875)}
# Each band sweep: (its methods, its plant, its ODs, its seeds). esc-only-measured runs where
# the ESC-only start R_hat0 is not known: the 2 m snapshot saves to data/OD13/.
BANDS = {
    "bands.yaml": (("model-guided",), "session", TABLE_ODS, BAND_SEEDS),
    "bands_esc_only.yaml": (("esc-only",), "identified", TABLE_ODS, BAND_SEEDS),
    "bands_esc_only_measured.yaml": (("esc-only-measured",), "identified",
                                     tuple(od for od in TABLE_ODS if od != 1.3), BAND_SEEDS),
    "bands_calibrated.yaml": (("model-guided", "esc-only"), "calibrated", TABLE_ODS,
                              BAND_SEEDS[:1]),
}
BAND_HEAD = {
    "session": "the model-guided runs: the plant gain within\n# the identified gain times "
               "the session ratio that the other ODs' rows bound\n# "
               "(models.identification.model_guided_gain, four strata)",
    "identified": "the ESC-only runs: the plant gain within the\n# interval that the ESC-only "
                  "rows of Tables 5.7 to 5.9 identify (two strata)",
    "calibrated": "the runs of seed 1 again on the\n# calibrated plant (gain 1), with the same "
                  "draws of the other unknowns: the gain is the\n# only difference, so the "
                  "pairs measure what the plant changes",
}


def _gain(od: float, plant: str) -> Interval:
    return idf.model_guided_gain(od) if plant == "session" else idf.identified_gain(od)


def _plant_axis(plant: str, ods) -> str:
    """Each OD with its gain strata, or with the calibrated plant."""
    lines = []
    for od in ods:
        if plant == "calibrated":
            lines.append(f"    od{od:g}-calibrated: {{sensor.od: {od}, sensor.gain: 1.0}}")
            continue
        g = _gain(od, plant)
        for k, q in enumerate(GAIN_STRATA[plant], 1):
            lines.append(f"    od{od:g}-{plant}{k}: {{sensor.od: {od}, "
                         f"sensor.gain: {g.lo + q * (g.hi - g.lo):.5f}}}")
    return "\n".join(lines)


def _bands(name: str) -> str:
    """One of the band sweeps (BANDS): Tables 5.5 to 5.9 over their unknowns."""
    methods, plant, ods, seeds = BANDS[name]
    lo, hi = idf.PSD_LIMIT_RANGE_M
    strata = 1 if plant == "calibrated" else len(GAIN_STRATA[plant])
    n = strata * len(ods) * len(BAND_STARTS) * len(methods) * len(seeds)
    return f"""\
# `lidar-esc reproduce`, Experiment I's Tables 5.5 to 5.9 as bands over what the thesis does not
# give (models/identification.py), {BAND_HEAD[plant]}.
# Every band sweep draws the same unknowns at each start and seed (random.per): the start
# ({idf.START_RANGE_M[0]:g} to {idf.START_RANGE_M[1]:g} m, {len(BAND_STARTS)} starts), the \
dither phase, the beam intensity noise
# (0 to {idf.INTENSITY_NOISE_MAX:g}) and the PSD limit ({lo:g} to {hi:g} m). {n} runs of 300 s.
description: Experiment I, Tables 5.5 to 5.9 over their unknowns ({", ".join(methods)}, \
{plant} plant).
base: ../../experiment1/model-guided_wooden_door_od0.yaml
grid:
  plant:
{_plant_axis(plant, ods)}
  carrier.x0: {_list(round(TARGET_X - v, 3) for v in BAND_STARTS)}
  method:
{_method_axis(methods)}
  seed: {_list(seeds)}
random:
  seed: 2024
  per: [carrier.x0, seed]
  axes:
    esc.dither_phase: {{uniform: [0.0, 6.283185]}}
    sensor.intensity_noise: {{uniform: [0.0, {idf.INTENSITY_NOISE_MAX:g}]}}
    sensor.psd_limit_m: {{uniform: [{lo:g}, {hi:g}]}}
report:
  x: plant
  group: method
  metrics: [settling_time_trend_s, final_mean_esc_cost, final_mean_range_m]
"""


def _sensitivity() -> str:
    cases = "\n".join(f'    {name}: {{sensor.layout: "{layout(case)}"}}'
                       for name, case in SENSITIVITY.items())
    n = len(SENSITIVITY) * len(TABLE_ODS)
    return f"""\
# `lidar-esc reproduce`, Experiment II's sensitivity: model-guided in the corridor with each
# value that was chosen from an outcome sentence, or that a source only brackets, moved (see
# SENSITIVITY in scenarios/generate.py), at the table ODs, seed 1: {n} runs of 150 s.
description: Experiment II, how each corridor verdict moves with each chosen value.
base: ../../experiment2/model-guided_corridor.yaml
grid:
  sensor.od: {_list(TABLE_ODS)}
  method:
{_method_axis(("model-guided",))}
  case:
{cases}
  seed: [1]
{PHASE}report:
  x: sensor.od
  group: case
  metrics: [final_mean_cost]
"""


# The canonical corridor (experiment2/model-guided_corridor.yaml) as a forecast: its draws, and
# the methods that can pass the smooth metal (esc-only's speed law never starts the lateral
# motion, so it passes in no draw by construction: not run).
FORECAST_DRAWS = 60  # a Wilson 95 % interval of a share over 60 is at most 0.25 wide
FORECAST_METHODS = ("model-guided", "improved")


def _forecast() -> str:
    lo, hi = idf.PSD_LIMIT_RANGE_M
    g = idf.model_guided_gain(0.0)
    n = FORECAST_DRAWS * len(FORECAST_METHODS)
    return f"""\
# `lidar-esc reproduce`, Experiment II: the canonical corridor (OD 0, its start) as a forecast
# over what the thesis does not give (models/identification.py): {FORECAST_DRAWS} draws for
# {" and ".join(FORECAST_METHODS)} = {n} runs of 150 s, all run whatever --seeds and --od \
select.
# Each draw (random.per: seed, so both methods meet it) is a noise seed and
# - the dither phase, 0 to 2 pi: the robot's sin(w t) ran on the ROS clock;
# - the PSD limit, {lo:g} to {hi:g} m: Table 5.2 keeps 20 points to 4.5 m (the outer beams \
reach
#   4.56 m), thesis 4.3.2 and 5.1: the LS02A "can reach 5 m";
# - the beam intensity noise, 0 to {idf.INTENSITY_NOISE_MAX:g}: the bound the scatter of the \
ESC-only rows gives;
# - the plant gain, {g.lo:.5f} to {g.hi:.5f}: the gain the ESC-only rows identify at OD 0 \
times a
#   session ratio within the difference the tables state between two experiments
#   (model_guided_gain): Experiment II ran in a session of its own, and no table is from it.
description: Experiment II, the canonical corridor over its unknowns.
base: ../../experiment2/model-guided_corridor.yaml
grid:
  sensor.od: [0.0]
  method:
{_method_axis(FORECAST_METHODS)}
  seed: {_list(range(1, FORECAST_DRAWS + 1))}
random:
  seed: 2036
  per: [seed]
  axes:
    esc.dither_phase: {{uniform: [0.0, 6.283185]}}
    sensor.psd_limit_m: {{uniform: [{lo:g}, {hi:g}]}}
    sensor.intensity_noise: {{uniform: [0.0, {idf.INTENSITY_NOISE_MAX:g}]}}
    sensor.gain: {{uniform: [{g.lo:.5f}, {g.hi:.5f}]}}
report:
  x: method
  group: method
  metrics: [smooth_metal_passed_s, final_mean_cost]
"""


def _canonical() -> str:
    return f"""\
# `lidar-esc reproduce`, Experiment II: the canonical corridor file as it is (its own values,
# seed 1), one draw of the unknowns corridor_forecast.yaml draws: 1 run of 150 s.
description: Experiment II, the canonical corridor as its file runs it.
base: ../../experiment2/model-guided_corridor.yaml
grid:
  sensor.od: [0.0]
  method:
{_method_axis(("model-guided",))}
  seed: [1]
report:
  x: method
  group: method
  metrics: [smooth_metal_passed_s, final_mean_cost]
"""


def sweeps() -> dict[str, str]:
    """The reproduction's sweep files (scenarios/sweeps/reproduce/)."""
    ods, table, seeds = _list(ODS), _list(TABLE_ODS), _list(SEEDS)
    return {
        **{name: _bands(name) for name in BANDS},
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
# `lidar-esc reproduce`, the other readings of the thesis's methods on the wooden door at the
# ODs of Tables 5.5 to 5.9: no-lookup (thesis-facts' ESC-only: the deployed loop without its
# look-up), thesis-0.5s (the deployed ESC updating every 0.5 s) and algorithm1 (the thesis
# text's switching, with its chosen delta_1), ten seeds = 120 runs.
description: Experiment I, the other readings of the baselines.
base: ../../experiment1/model-guided_wooden_door_od0.yaml
grid:
  sensor.od: {table}
  method:
{_method_axis(("no-lookup", "thesis-0.5s", "algorithm1"))}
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
        "experiment2_sensitivity.yaml": _sensitivity(),
        "corridor_forecast.yaml": _forecast(),
        "corridor_canonical.yaml": _canonical(),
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
