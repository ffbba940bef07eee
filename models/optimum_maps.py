"""The optimum maps ``improved`` looks up, computed once and kept in ``data/optimum_maps.json``.

``offline.optimum_map`` takes about 2.5 s of CPU (161 bounded searches), which every fresh
process that runs ``improved`` paid: every sweep worker, every FMU host. The file holds its
values for each named cost at the ESC's range limits, exactly (JSON keeps a float's shortest
round-trip form), so a map read from it equals the computed one bit for bit; any other cost or
range is computed as before. ``python -m models.optimum_maps`` writes the file again, and a
test checks that it equals what ``optimum_map`` computes.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from models.cost import COST_PRESETS, Cost
from models.esc import NewtonESCParams
from models.offline import DEFAULT_ODS, OptimumMap, optimum_map

PATH = Path(__file__).with_name("data") / "optimum_maps.json"
FORMAT = 1
#: The ESC range limits the file holds maps for: improved's own (NewtonESCParams).
LIMITS = ((NewtonESCParams.r_min, NewtonESCParams.r_max),)


def _key(name: str, r_min: float, r_max: float) -> str:
    return f"{name} {r_min!r} {r_max!r}"


def _name_of(cost: Cost) -> str | None:
    return next((name for name, preset in COST_PRESETS.items() if preset == cost), None)


def committed_map(cost: Cost, r_min: float, r_max: float, path: Path = PATH
                  ) -> OptimumMap | None:
    """The map kept in the file for this cost and range, or None (not kept, or no file)."""
    name = _name_of(cost)
    if name is None or not path.is_file():
        return None
    doc = json.loads(path.read_text())
    ranges = doc.get("maps", {}).get(_key(name, r_min, r_max))
    if doc.get("format") != FORMAT or ranges is None or doc.get("ods") != DEFAULT_ODS.tolist():
        return None
    return OptimumMap(DEFAULT_ODS.copy(), np.array(ranges, dtype=float))


def computed_maps() -> dict:
    """What the file holds, computed afresh."""
    maps = {_key(name, lo, hi): optimum_map(cost, lo, hi).ranges.tolist()
            for name, cost in COST_PRESETS.items() for lo, hi in LIMITS}
    return {"format": FORMAT, "ods": DEFAULT_ODS.tolist(), "maps": maps}


def main() -> None:
    PATH.write_text(json.dumps(computed_maps(), indent=1) + "\n")
    print(PATH)


if __name__ == "__main__":
    main()
