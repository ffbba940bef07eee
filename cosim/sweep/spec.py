"""Sweep files: a base scenario and the axes to vary.

::

    description: robustness of the three methods
    base: ../experiment1/model-guided_wooden_door_od0.yaml   # relative to this file
    stop_time: 300                 # optional: overrides the base scenario's
    algorithm: jacobi              # optional: a registered algorithm (default gauss-seidel)
    grid:                          # every combination of the listed values
      sensor.od: [0, 0.6, 1.3]     # an axis named by the variable it sets
      method:                      # a named axis: each value sets several variables
        model-guided: {esc.method: thesis-deployed, pid.controller: thesis-deployed}
        improved: {esc.method: improved, pid.controller: pid}
      seed: [1, 2, 3]              # the run's seed
    random:                        # drawn reproducibly for every grid point
      seed: 2026
      samples: 1                   # draws per grid point
      per: [seed]                  # optional: draw once per value of these grid axes, so
                                   # every other combination gets the same draw
      axes:
        carrier.x0: {uniform: [6.0, 9.0]}   # also loguniform, normal [mean, sd], integers
                                            # [low, high), choice [values]
    report: {x: sensor.od, group: method, metrics: [settling_time_s, final_mean_cost]}

Each run's identity is its values: ``run_id`` is a readable slug plus a hash of the values, so
re-running an edited sweep reuses exactly the runs whose values did not change.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cosim.errors import ConfigError, brief, suggest
from cosim.options import check_seed
from cosim.scenario import Scenario, assignments, check_size, load_scenario
from cosim.yamlfile import check_keys, file_value, load_yaml

KEYS = {"description", "base", "stop_time", "algorithm", "grid", "random", "report"}
MAX_RUNS = 100_000  # runs of one sweep, counted before the grid is expanded
RANDOM_KEYS = {"seed", "samples", "per", "axes"}
REPORT_KEYS = {"x", "group", "metrics"}
DISTRIBUTIONS = {"uniform", "loguniform", "normal", "integers", "choice"}


@dataclass(frozen=True)
class RunPlan:
    """One run of a sweep: its axis values and the parameters and seed they set."""

    run_id: str
    axes: dict[str, object]  # axis name -> value (the label for a named axis)
    parameters: dict[str, object]  # 'instance.variable' -> value
    seed: int | None


@dataclass
class Sweep:
    path: Path
    base: Path
    stop_time: float | None
    axes: list[str]
    runs: list[RunPlan]
    report: dict = field(default_factory=dict)
    description: str = ""
    horizon: float = 0.0  # the runs' simulated duration (s)
    algorithm: str = "gauss-seidel"  # every run's co-simulation algorithm


def _is_variable(name: str) -> bool:
    return "." in name


def _grid_axis(name: str, values, where: str) -> list[tuple[object, dict, int | None]]:
    """(label, parameters, seed) for every value of one grid axis."""
    if name == "seed":
        if not isinstance(values, list) or not values or not all(
                isinstance(v, int) and not isinstance(v, bool) and 0 <= v < 2**32
                for v in values):
            raise ConfigError(f"{where}: grid.seed must be a list of integers in [0, 2^32), "
                              f"got {str(values)[:60]}")
        return [(v, {}, v) for v in values]
    if isinstance(values, dict):  # a named axis: label -> {variable: value}
        out = []
        for label, sets in values.items():
            if not isinstance(sets, dict) or not sets or not all(map(_is_variable, sets)):
                raise ConfigError(f"{where}: grid.{name}.{label} must map 'instance.variable' "
                                  f"to a value, got {brief(sets)}")
            out.append((label, dict(sets), None))
        return out
    if not _is_variable(name):
        raise ConfigError(f"{where}: grid.{name}: an axis is 'seed', 'instance.variable' with a "
                          "list of values, or a name mapping labels to {instance.variable: "
                          "value}")
    if not isinstance(values, list) or not values:
        raise ConfigError(f"{where}: grid.{name} must be a non-empty list of values, got "
                          f"{values!r}")
    return [(v, {name: v}, None) for v in values]


def _check_distribution(name: str, spec, where: str) -> tuple[str, list]:
    w = f"{where}: random.axes.{name}"
    if not isinstance(spec, dict) or len(spec) != 1:
        raise ConfigError(f"{w} must be one of {{{', '.join(sorted(DISTRIBUTIONS))}}}: [...], "
                          f"got {brief(spec)}")
    (kind, args), = spec.items()
    if kind not in DISTRIBUTIONS:
        raise ConfigError(f"{w}: unknown distribution {brief(kind)}" + suggest(kind, DISTRIBUTIONS))
    if not isinstance(args, list) or not args:
        raise ConfigError(f"{w}.{kind} must be a list, got {brief(args)}")
    if kind != "choice":
        if len(args) != 2 or not all(isinstance(a, int | float) and not isinstance(a, bool)
                                     for a in args):
            raise ConfigError(f"{w}.{kind} must be two numbers, got {brief(args)}")
        if not all(math.isfinite(a) for a in args):
            raise ConfigError(f"{w}.{kind} must be two finite numbers, got {brief(args)}")
        lo, hi = args
        if kind in ("uniform", "integers", "loguniform") and not lo < hi:
            raise ConfigError(f"{w}.{kind}: the low bound must be below the high one, got "
                              f"{args!r}")
        if kind == "loguniform" and lo <= 0:
            raise ConfigError(f"{w}.loguniform: bounds must be positive, got {brief(args)}")
        if kind == "normal" and hi < 0:
            raise ConfigError(f"{w}.normal: the standard deviation must be >= 0, got {brief(hi)}")
    if name == "seed" and kind not in ("integers", "choice"):
        raise ConfigError(f"{w}: a seed is drawn with integers: [low, high) or choice")
    if name == "seed" and kind == "integers" and not (0 <= args[0] and args[1] <= 2**32):
        raise ConfigError(f"{w}.integers: seeds lie in [0, 2^32), got {brief(args)}")
    if not (name == "seed" or _is_variable(name)):
        raise ConfigError(f"{w}: a random axis is 'seed' or 'instance.variable'")
    return kind, args


def _draw(rng: np.random.Generator, kind: str, args: list):
    if kind == "uniform":
        return float(rng.uniform(*args))
    if kind == "loguniform":
        return float(np.exp(rng.uniform(np.log(args[0]), np.log(args[1]))))
    if kind == "normal":
        return float(rng.normal(*args))
    if kind == "integers":
        return int(rng.integers(int(args[0]), int(args[1])))
    value = args[int(rng.integers(len(args)))]
    return value.item() if hasattr(value, "item") else value


def _slug(value) -> str:
    text = f"{value:.6g}" if isinstance(value, float) else str(value)
    return re.sub(r"[^A-Za-z0-9.+-]+", "-", text).strip("-") or "x"


def run_id(axes: dict, parameters: dict, seed: int | None, context: str = "") -> str:
    """``context`` identifies what every run shares (the base scenario's text, stop time)."""
    digest = hashlib.sha1(json.dumps([parameters, seed, context], sort_keys=True, default=str)
                          .encode()).hexdigest()[:8]
    slug = "_".join(_slug(v) for v in axes.values())[:80]
    return f"{slug}-{digest}" if slug else digest


def _random_plan(doc, where: str, grid_names: list[str]):
    if doc is None:
        return None
    if not isinstance(doc, dict):
        raise ConfigError(f"{where}: 'random' must be a mapping with seed, samples, per, axes")
    check_keys(doc, RANDOM_KEYS, f"{where}: random")
    seed = doc.get("seed", 0)
    samples = doc.get("samples", 1)
    for key, value in (("seed", seed), ("samples", samples)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ConfigError(f"{where}: random.{key} must be a non-negative integer, got "
                              f"{value!r}")
    if samples < 1:
        raise ConfigError(f"{where}: random.samples must be at least 1")
    per = doc.get("per", grid_names)
    per = [per] if isinstance(per, str) else per
    for name in per:
        if name not in grid_names:
            raise ConfigError(f"{where}: random.per names {brief(name)}, which is not a grid axis"
                              + suggest(name, grid_names, "grid axes"))
    axes = doc.get("axes") or {}
    if not isinstance(axes, dict) or not axes:
        raise ConfigError(f"{where}: random.axes must map axis names to distributions")
    dists = {name: _check_distribution(name, spec, where) for name, spec in axes.items()}
    for name in dists:
        if name in grid_names:
            raise ConfigError(f"{where}: random.axes.{name} is also a grid axis; vary it in one "
                              "place")
    return seed, samples, per, dists


def _label_key(labels: list) -> int:
    """A seed word from axis labels: the same values give the same draw wherever they sit."""
    return int.from_bytes(hashlib.sha1(json.dumps(labels, default=str).encode()).digest()[:8],
                          "little")


def _expand(doc: dict, where: str, context: str = "") -> tuple[list[str], list[RunPlan]]:
    grid = doc.get("grid") or {}
    if not isinstance(grid, dict):
        raise ConfigError(f"{where}: 'grid' must map axis names to values")
    names = list(grid)
    for name in names:
        if isinstance(grid[name], list | dict) and len(grid[name]) > MAX_RUNS:
            raise ConfigError(f"{where}: grid.{brief(name)} has {len(grid[name])} values; a "
                              f"sweep holds at most {MAX_RUNS} runs")
    options = [_grid_axis(n, grid[n], where) for n in names]
    random = _random_plan(doc.get("random"), where, names)
    if not options and random is None:
        raise ConfigError(f"{where}: a sweep needs a 'grid' or 'random' section")
    total = math.prod(len(o) for o in options) * (random[1] if random else 1)
    if total > MAX_RUNS:
        sizes = " x ".join([str(len(o)) for o in options]
                           + ([f"{random[1]} samples"] if random else []))
        raise ConfigError(f"{where}: {sizes} = {total:.3g} runs; a sweep holds at most "
                          f"{MAX_RUNS} runs; split it, or use fewer values")
    axes_names = names + (list(random[3]) if random else [])
    runs, seen = [], set()
    for choice in itertools.product(*[range(len(o)) for o in options]):
        axes, params, seed = {}, {}, None
        for name, opts, i in zip(names, options, choice, strict=True):
            label, sets, s = opts[i]
            axes[name] = label
            params.update(sets)
            seed = s if s is not None else seed
        draws = [()]
        if random:
            rseed, samples, per, dists = random
            key = _label_key([axes[n] for n in per])
            draws = []
            for j in range(samples):
                rng = np.random.default_rng([rseed, key, j])
                draws.append(tuple((n, _draw(rng, *d)) for n, d in dists.items()))
        for drawn in draws:
            a, p, s = dict(axes), dict(params), seed
            for name, value in drawn:
                a[name] = value
                if name == "seed":
                    s = value
                else:
                    p[name] = value
            rid = run_id(a, p, s, context)
            if rid in seen:
                if drawn:
                    raise ConfigError(f"{where}: random draws repeat ({dict(drawn)}); widen "
                                      "the random axes' ranges or lower random.samples")
                raise ConfigError(f"{where}: two runs have the same values {a}; remove the "
                                  "duplicate axis value")
            seen.add(rid)
            runs.append(RunPlan(rid, a, p, s))
    return axes_names, runs


def _check_values(runs: list[RunPlan], base: Scenario, where: str) -> None:
    """Every (variable, value) pair the sweep sets must be settable on the base system, and
    every seed must fit the variables it goes to."""
    for seed in sorted({p.seed for p in runs if p.seed is not None}):
        check_seed(base.system, seed, f"{where}: seed {seed}")
    checked = set()
    for plan in runs:
        for ref, value in plan.parameters.items():
            if (ref, repr(value)) in checked:
                continue
            assignments({ref: value}, f"{where}: {ref}", base.system, initial=True)
            checked.add((ref, repr(value)))


def load_sweep(path: str | Path, allow_large: bool = False) -> Sweep:
    """Read and check a sweep file, and expand it into its runs (nothing runs yet); a run
    above the size limits of ``cosim.scenario.check_size`` needs ``allow_large``."""
    path = Path(path)
    doc = load_yaml(path)
    where = str(path)
    check_keys(doc, KEYS, where)
    if not isinstance(doc.get("base"), str):
        raise ConfigError(f"{where}: 'base' (the base scenario file) is required")
    base_path = (path.parent / file_value(doc["base"], f"{where}: base")).resolve()
    if not base_path.exists():
        raise ConfigError(f"{where}: base: {doc['base']} does not exist (relative to the sweep "
                          "file)")
    stop = doc.get("stop_time")
    if stop is not None and (isinstance(stop, bool) or not isinstance(stop, int | float)
                             or not math.isfinite(stop) or stop <= 0):
        raise ConfigError(f"{where}: 'stop_time' must be a positive finite number, got "
                          f"{stop!r}")
    base = load_scenario(base_path)
    if stop is not None:
        try:
            base = load_scenario(base_path, stop_time=stop)
        except ConfigError as exc:  # the base is fine alone: the sweep's stop_time is at fault
            raise ConfigError(f"{where}: stop_time {stop:g} does not suit base {doc['base']}: "
                              f"{str(exc).removeprefix(str(base_path) + ': ')}") from None
    check_size(base, allow_large)
    from cosim.algorithms import ALGORITHMS

    algorithm = doc.get("algorithm", "gauss-seidel")
    if algorithm not in ALGORITHMS:
        raise ConfigError(f"{where}: algorithm: unknown {brief(algorithm)}"
                          + suggest(str(algorithm), ALGORITHMS))
    # A run's id covers what it shares with the others, so editing the base scenario, the
    # stop time or the algorithm runs everything again instead of reusing other results.
    context = hashlib.sha1(base_path.read_bytes()).hexdigest() + f"|{stop}"
    context += "" if algorithm == "gauss-seidel" else f"|{algorithm}"
    axes, runs = _expand(doc, where, context)
    if not runs:
        raise ConfigError(f"{where}: the grid expands to no runs (an axis has no values); "
                          "give every axis at least one value")
    _check_values(runs, base, where)
    report = doc.get("report") or {}
    if not isinstance(report, dict):
        raise ConfigError(f"{where}: 'report' must be a mapping with x, group, metrics")
    check_keys(report, REPORT_KEYS, f"{where}: report")
    for key in ("x", "group"):
        if key in report and report[key] not in axes:
            raise ConfigError(f"{where}: report.{key} names {brief(report[key])}, which is not an "
                              "axis" + suggest(str(report[key]), axes, "axes"))
    return Sweep(path, base_path, None if stop is None else float(stop), axes, runs, report,
                 str(doc.get("description", "")), base.stop_time - base.start_time, algorithm)
