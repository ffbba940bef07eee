"""The lidar-esc command line: simulate, co-simulate, reproduce, sweep and export the loop."""

from __future__ import annotations

import argparse
import csv
import functools
import json
import re
import sys
import time
from pathlib import Path

from cosim.errors import ConfigError, printable

CHECKS_FAILED = 3  # the command ran, and what it checks does not hold (README, exit codes)
# Defaults that name the repository's own files work from any working folder.
REPO = Path(__file__).resolve().parents[1]


def _cmd_collect(args: argparse.Namespace) -> int:
    from models.collect import COLUMNS, collect

    rows = collect(args.od, args.target, seed=args.seed)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({**r, "valid": int(r["valid"])})
    print(f"{len(rows)} scans written to {out}")
    return 0


def _cmd_offline(args: argparse.Namespace) -> int:
    from lidar_esc.offline_report import offline_table

    table = offline_table(args.models, args.cost, args.r_min, args.r_max, seed=args.seed)
    if args.json:
        print(json.dumps(table, indent=2))
        return 0
    print(f"R_hat* from {args.models} models, cost {args.cost}, R in "
          f"[{table['r_min_m']}, {table['r_max_m']}] m")
    print(f"{'OD':>4} {'EI':>3} {'R_hat* (m)':>11} {'Table 5.4':>10} {'diff':>7}")
    for od, row in table["rows"].items():
        print(f"{od:>4} {row['ei']:>3} {row['R_hat_m']:>11.3f} {row['thesis_m']:>10.2f} "
              f"{row['R_hat_m'] - row['thesis_m']:>+7.3f}")
    print(f"{'EI':>4} {'R_hat* (m)':>15} {'Table 5.4':>10} {'diff':>7}")
    for ei, row in table["per_ei"].items():
        print(f"{ei:>4} {row['R_hat_m']:>15.3f} {row['thesis_m']:>10.2f} "
              f"{row['R_hat_m'] - row['thesis_m']:>+7.3f}")
    return 0


def _cmd_train_ei(args: argparse.Namespace) -> int:
    from models.ei_classifier import MLPWeights, export_weights
    from models.ei_training import TRAINING_TARGETS, collect_dataset, train, vote_accuracy

    Path(args.out).parent.mkdir(parents=True, exist_ok=True)  # before the 30 s of training
    scaler, mlp, data = train(seed=args.seed)
    about = (f"EI classifier of lidar-esc: StandardScaler + MLP (100 ReLU), trained with "
             f"scikit-learn on {len(data.y)} simulated scans of {', '.join(TRAINING_TARGETS)} "
             f"at the seven thesis ODs; regenerate with `lidar-esc train-ei --seed {args.seed}`.")
    export_weights(scaler, mlp, args.out, about)
    held_out = collect_dataset(seeds=(7,))
    acc, cm, per_od = vote_accuracy(MLPWeights.load(args.out).predict, held_out)
    print(f"weights written to {args.out}; held-out 3-scan-vote accuracy {acc:.4f}")
    print("confusion matrix (rows true EI1..4, columns predicted):")
    print(cm)
    print("accuracy per OD:", {k: round(v, 4) for k, v in per_od.items()})
    return 0


def _cmd_check_sensor(args: argparse.Namespace) -> int:
    from models.calibration import check_od
    from models.thesis_tables import THESIS_ODS

    print(f"{'OD':>4} {'Power2 vs T5.1 (RMS)':>21} {'where T5.1 monotone':>20} "
          f"{'PN vs T5.2 (RMS)':>17} {'thesis EI net':>14}")
    for od in THESIS_ODS:
        c = check_od(od, seed=args.seed)
        print(f"{od:>4} {c.power2_rms_rel:>20.2%} {c.power2_rms_rel_monotone:>20.2%} "
              f"{c.pn_rms:>17.2f} {c.thesis_ei_accuracy:>14.1%}")
    return 0


def _cmd_build_fmus(args: argparse.Namespace) -> int:
    from fmus.build import BuildError, build_fmu, build_fmus

    out = args.out or ("build/fmus3" if args.fmi_version == 3 else "build/fmus")
    if args.wrapper:
        if not Path(args.wrapper).is_file():
            raise ConfigError(f"{args.wrapper}: no such wrapper file")
        try:
            built = {Path(args.wrapper).stem: build_fmu(args.wrapper, out,
                                                        fmi_version=args.fmi_version)}
        except BuildError as exc:
            raise ConfigError(str(exc)) from None
    else:
        built = build_fmus(out, fmi_version=args.fmi_version)
    for name, path in built.items():
        print(f"{name}: {path}")
    return 0


def fresh_out(scenario: str) -> Path:
    """runs/<scenario>-<UTC time>[-n]: a folder no earlier run holds, so a default --out never
    traps anyone."""
    stem = Path(scenario).stem or "run"
    base = Path("runs") / f"{stem}-{time.strftime('%Y%m%d-%H%M%S', time.gmtime())}"
    out, n = base, 1
    while out.exists():
        n += 1
        out = base.with_name(f"{base.name}-{n}")
    return out


def _run_options(args: argparse.Namespace) -> dict:
    """The run options (``cosim.options``) the command was given, as the library takes them."""
    from cosim.options import OPTIONS

    out = {}
    for o in OPTIONS:
        if o.flag is not None and hasattr(args, o.name):
            value = getattr(args, o.name)
            out[o.name] = o.from_cli(value) if o.from_cli is not None else value
    return out


def _cmd_run(args: argparse.Namespace) -> int:
    from cosim.run import run_scenario

    out = Path(args.out) if args.out else fresh_out(args.scenario)
    summary = run_scenario(args.scenario, out, overwrite=args.overwrite, plot=not args.no_plot,
                           **_run_options(args))
    return _report(summary, out)


def _not_imported(system, command: str) -> str | None:
    """The line saying which python: components a looking command did not import, or None."""
    names = [f"{c.name} ({c.label})" for c in system.components.values() if not c.imported]
    if not names:
        return None
    return (f"{command}: not checked: {', '.join(names)}: a python: component is imported only "
            f"with --import (importing runs its module's code)")


def _cmd_check(args: argparse.Namespace) -> int:
    from cosim.execution import Execution
    from cosim.run import prepared
    from cosim.scenario import algorithm_of

    options = _run_options(args)
    algorithm = options.pop("algorithm")
    scenario = prepared(args.scenario, import_python=args.import_python, **options)
    hidden = _not_imported(scenario.system, f"{args.scenario}: nothing was initialized")
    if hidden:
        print(printable(f"lidar-esc: {hidden}"), file=sys.stderr)
        return CHECKS_FAILED
    with Execution(scenario, algorithm_of(scenario, algorithm)) as execution:
        execution.initialize()
    for line in scenario.system.warnings:
        print(printable(f"warning: {line}"), file=sys.stderr)
    print(f"{args.scenario}: every check passes ({len(scenario.system.components)} components "
          f"initialized, {len(scenario.system.connections)} connections, "
          f"{scenario.n_steps} steps of {scenario.step:g} s); nothing was written")
    return 0


def _cmd_info(args: argparse.Namespace) -> int:
    from cosim.describe import info_lines

    print("\n".join(printable(line) for line in info_lines(args.target, args.import_python)))
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from lidar_esc.replot import replot

    print(f"plot: {replot(Path(args.run), args.vars, args.out, args.overwrite)}")
    return 0


def _cmd_live(args: argparse.Namespace) -> int:
    from cosim.live.run import live
    from cosim.live.session import FILE

    told = []

    def say(url: str) -> None:
        print(f"live page: {url}", flush=True)
        if not told:
            told.append(url)
            print("(the run starts when the page connects; Ctrl-C or closing the page stops "
                  "it; nothing is opened for you)", flush=True)

    out = Path(args.out) if args.out else fresh_out(args.scenario)
    summary = live(args.scenario, out, overwrite=args.overwrite, host=args.host,
                   port=args.port, pace=args.pace, paused=args.paused, view=args.view, say=say,
                   **_run_options(args))
    code = _report(summary, out)
    print(f"session: {out / FILE} (replay: lidar-esc run {out / FILE} --out DIR)")
    return code


def _cmd_check_system(args: argparse.Namespace) -> int:
    from cosim.describe import contract_report
    from cosim.options import swaps_of
    from cosim.system import load_system

    system = load_system(args.system, swaps_of(args.swap), check_contracts=False,
                         import_python=args.import_python)
    lines, failing = contract_report(system)
    print("\n".join(printable(line) for line in lines))  # FMUs' own text, escaped
    hidden = _not_imported(system, str(args.system))
    if hidden:
        print(printable(f"lidar-esc: {hidden}"), file=sys.stderr)
        return CHECKS_FAILED
    if failing:
        print(f"{failing} component(s) do not fulfil their slot", file=sys.stderr)
    return CHECKS_FAILED if failing else 0


def _cmd_resume(args: argparse.Namespace) -> int:
    from cosim.run import resume_run

    summary = resume_run(args.dir)
    if summary.get("resumed") is False:
        print(f"{args.dir}: the run already {summary['status']}; nothing to resume, nothing "
              "changed")
        return 0
    return _report(summary, Path(args.dir))


def _report(summary: dict, out: Path) -> int:
    wall = summary["wall_time_s"]
    if summary["status"] in ("terminated", "stopped"):
        f = summary["failure"]
        who = (f"component {f['component']}" if "component" in f else
               f"observer {f['observer']}")
        print(printable(f"{summary['status']} at t={f['time_s']:g} s: {who} {f['reason']}; "
                        f"{wall:.2f} s wall time"))
        print(f"results: {out / 'results.csv'}\nsummary: {out / 'summary.json'}")
        return 0
    if summary["status"] != "completed":
        f = summary["failure"] or {}
        reason = f" ({f.get('component')} at t={f.get('time_s')} s: {f.get('reason')})" if f else ""
        print(printable(f"lidar-esc: run {summary['status']}{reason}; results so far in {out}"),
              file=sys.stderr)
        return 130 if summary["status"] == "interrupted" else 1
    print(f"completed {summary['scenario']['stop_time']:g} s in {wall:.2f} s wall time")
    print(f"results: {out / 'results.csv'}\nsummary: {out / 'summary.json'}")
    if (out / "plot.png").exists():
        print(f"plot:    {out / 'plot.png'}")
    return 0


def _workers(value: int | None, flag: str = "--workers") -> int | None:
    """``--workers``: at least 1, at most twice the cores this process may use (more only
    compete for the same cores, and each holds its own FMU instances in memory)."""
    import os

    if value is None:
        return None
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else \
        (os.cpu_count() or 1)
    if not 1 <= value <= 2 * cores:
        raise ConfigError(f"{flag} must be 1 to {2 * cores} (twice the {cores} usable cores), "
                          f"got {value}")
    return value


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from lidar_esc.reproduce.report import reproduce
    from lidar_esc.reproduce.runs import ODS, TARGETS, check_selection, seeds_available

    ods = tuple(args.od) if args.od else ODS
    targets = tuple(args.target) if args.target else TARGETS
    workers = _workers(args.workers)
    check_selection(ods, targets)
    available = seeds_available()
    if not 1 <= args.seeds <= len(available):
        raise ConfigError(f"--seeds {args.seeds}: the reproduction's sweep files list "
                          f"{len(available)} seeds; choose 1 to {len(available)}")
    seeds = tuple(available[: args.seeds])
    _, ok = reproduce(Path(args.out), seeds=seeds, ods=ods, targets=targets,
                      workers=workers, overwrite=args.overwrite)
    print("all acceptance checks pass" if ok else "some acceptance checks FAIL (see the report)")
    return 0 if ok else CHECKS_FAILED


def _cmd_sweep(args: argparse.Namespace) -> int:
    from cosim.sweep.runner import run_sweep
    from cosim.sweep.scheduler import Scheduler

    workers = _workers(args.workers)
    scheduler = None
    if args.scheduler:
        scheduler = Scheduler(args.scheduler, args.tls_ca_file, args.tls_cert, args.tls_key,
                              args.trust_scheduler)
    elif any((args.tls_ca_file, args.tls_cert, args.tls_key, args.trust_scheduler)):
        raise ConfigError("--tls-ca-file, --tls-cert, --tls-key and --trust-scheduler are for "
                          "--scheduler")
    result = run_sweep(args.sweep, args.out, workers=workers, scheduler=scheduler,
                       progress=not args.quiet, plot=not args.no_plot,
                       overwrite=args.overwrite, allow_large=args.allow_large)
    total = len(result.outcomes)
    failed = total - result.ended() - result.count("not run")
    print(f"{total} runs ({result.ran} run now, {len(result.skipped)} complete already), "
          f"{failed} failed, {result.wall_time_s:.1f} s on {result.workers} workers; "
          f"{result.out / 'summary.csv'}, {result.out / 'report.md'}")
    if result.interrupted:
        print(f"interrupted: {result.count('not run')} runs did not run; the same command "
              "resumes them", file=sys.stderr)
        return 130
    return 1 if failed else 0


def _cmd_export(args: argparse.Namespace) -> int:
    from lidar_esc.export import export

    written = export(args.scenario, args.out, container=args.container,
                     fmi_version=args.fmi_version, overwrite=args.overwrite)
    for name, path in written.items():
        print(f"{name}: {path}")
    print(f"how to run it: {Path(args.out) / 'README.md'}")
    return 0


def _add_run_options(p: argparse.ArgumentParser, run: bool = False) -> None:
    """The run options' flags (``cosim.options``; ``run``: also those of `run` only)."""
    from cosim.options import OPTIONS

    for o in OPTIONS:
        if o.flag is None or (o.run_only and not run):
            continue
        how: dict = {"action": "store_true"} if o.type is bool else {"type": o.type}
        if o.many == "append":
            how.update(action="append", default=[])
        elif o.many:
            how["nargs"] = o.many
        if o.choices is not None:
            how["choices"] = o.choices()
        if o.metavar and o.type is not bool:
            how["metavar"] = o.metavar
        p.add_argument(o.flag, dest=o.name, help=o.help, **how)


def build_parser() -> argparse.ArgumentParser:
    from lidar_esc import __version__

    p = _Parser(
        prog="lidar-esc", description=__doc__,
        epilog="Each command has its own --help. Bad input exits 2 with one line.")
    p.add_argument("--version", action="version", version=f"lidar-esc {__version__}")
    p.add_argument("--debug", action="store_true", help="show the traceback of a failure")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND",
                           parser_class=_Parser)
    costs = ("eq5.1", "deployed")

    c = sub.add_parser("collect", help="thesis 5.2 data collection: move out, record scans")
    c.add_argument("--od", type=float, required=True, help="ND filter optical density")
    c.add_argument("--target", default="wooden_door", help="target material (default: %(default)s)")
    c.add_argument("--seed", type=int, default=0, help="noise seed (default: %(default)s)")
    c.add_argument("--out", required=True, help="CSV file to write")
    c.set_defaults(func=_cmd_collect)

    o = sub.add_parser("offline", help="off-line optimal ranges R_hat* next to Table 5.4")
    o.add_argument("--models", choices=("thesis", "fitted"), default="thesis",
                   help="the thesis's Tables 5.1/5.2 or curves fitted to simulated scans")
    o.add_argument("--cost", choices=costs, default="deployed", help="cost preset")
    o.add_argument("--r-min", type=float, default=0.5, help="smallest range searched (m)")
    o.add_argument("--r-max", type=float, default=4.7, help="largest range searched (m)")
    o.add_argument("--seed", type=int, default=0, help="collect seed for --models fitted")
    o.add_argument("--json", action="store_true", help="print JSON instead of a table")
    o.set_defaults(func=_cmd_offline)

    t = sub.add_parser("train-ei", help="regenerate the EI classifier weights from a seed")
    t.add_argument("--seed", type=int, default=0, help="training seed (default: %(default)s)")
    t.add_argument("--out", default=str(Path("runs") / "ei_mlp.json"),
                   help="weights JSON to write (default: %(default)s; `make train-ei` "
                        "regenerates the committed models/data/ei_mlp.json)")
    t.set_defaults(func=_cmd_train_ei)

    k = sub.add_parser("check-sensor", help="simulated sensor vs Tables 5.1, 5.2, the EI net")
    k.add_argument("--seed", type=int, default=11, help="collect seed (default: %(default)s)")
    k.set_defaults(func=_cmd_check_sensor)

    b = sub.add_parser("build-fmus", help="build the five FMUs (pythonfmu or pythonfmu3)")
    b.add_argument("wrapper", nargs="?",
                   help="build only this module: a class derived from pythonfmu's Fmi2Slave "
                        "(Fmi3Slave with --fmi-version 3) is built as pythonfmu builds it, "
                        "one derived from fmus.lidar_esc_fmi.LidarEscSlave with its models, "
                        "e.g. examples/my_esc.py")
    b.add_argument("--out", help="folder for the FMUs (default: build/fmus, or build/fmus3)")
    b.add_argument("--fmi-version", type=int, choices=(2, 3), default=2,
                   help="FMI 2.0 (pythonfmu, the default) or FMI 3.0 (pythonfmu3)")
    b.set_defaults(func=_cmd_build_fmus)

    r = sub.add_parser("run", help="co-simulate a scenario with the fmpy master")
    r.add_argument("scenario", help="a scenario YAML file or an SSP archive")
    r.add_argument("--out", help="folder for results.csv, summary.json, plot.png (default: a "
                   "new runs/<scenario>-<time>, printed)")
    _add_run_options(r, run=True)
    r.add_argument("--overwrite", action="store_true",
                   help="replace an earlier run in --out (refused without it)")
    r.add_argument("--no-plot", action="store_true",
                   help="no plot.png (`lidar-esc plot` draws it later from the folder)")
    r.set_defaults(func=_cmd_run)

    lv = sub.add_parser("live", help="run a scenario while a local web page watches and "
                        "steers it")
    lv.add_argument("scenario", help="a scenario YAML file or an SSP archive")
    lv.add_argument("--out", help="folder for the run and its session.yaml (default: a new "
                    "runs/<scenario>-<time>, printed)")
    lv.add_argument("--port", type=_port, default=0,
                    help="port to listen on (default: any free one; the URL says which)")
    lv.add_argument("--host", default="127.0.0.1", type=_host,
                    help="IP address to listen on (default: %(default)s, this machine only; "
                         "any other prints a warning)")
    lv.add_argument("--pace", choices=("x1", "x10", "max"), default="x1",
                    help="simulated seconds per wall second at the start: x1, x10 or max "
                         "(as fast as it can); the page changes it (default: %(default)s)")
    lv.add_argument("--paused", action="store_true", help="start paused")
    lv.add_argument("--view", help="live-view plug-in (default: the scenario's metrics "
                    "plug-in's, if installed; none: plots from the outputs only)")
    _add_run_options(lv)
    lv.add_argument("--overwrite", action="store_true",
                    help="replace an earlier run in --out (refused without it)")
    lv.set_defaults(func=_cmd_live)

    ck = sub.add_parser("check", help="every check a run makes first, nothing written")
    ck.add_argument("scenario", help="a scenario YAML file or an SSP archive")
    _add_run_options(ck)
    _add_import(ck)
    ck.set_defaults(func=_cmd_check)

    inf = sub.add_parser("info", help="components, variables (causality, type, unit, start) "
                         "and connections of a system, scenario, FMU or SSP")
    inf.add_argument("target", help="a system or scenario YAML file, an FMU or an SSP")
    _add_import(inf)
    inf.set_defaults(func=_cmd_info)

    pl = sub.add_parser("plot", help="plot a finished run again from its folder")
    pl.add_argument("run", help="a run's folder (results.csv, summary.json)")
    pl.add_argument("--vars", nargs="+", metavar="INSTANCE.VARIABLE",
                    help="plot these columns against time instead of the run's own plot")
    pl.add_argument("--out", help="PNG to write (default: RUN/plot.png, or RUN/vars.png)")
    pl.add_argument("--overwrite", action="store_true",
                    help="replace an existing --out file (the run's own plots are replaced "
                    "anyway)")
    pl.set_defaults(func=_cmd_plot)

    cs = sub.add_parser("check-system", help="each component's variables, units and slot")
    cs.add_argument("system", help="a system file (scenarios/systems/...)")
    cs.add_argument("--swap", action="append", default=[], metavar="INSTANCE=SOURCE",
                    help="check with this component replaced, as run --swap does")
    _add_import(cs)
    cs.set_defaults(func=_cmd_check_system)

    rs = sub.add_parser("resume", help="continue a run killed after a checkpoint")
    rs.add_argument("dir", help="the run's --out folder, holding checkpoint.json")
    rs.set_defaults(func=_cmd_resume)

    ex = sub.add_parser("export", help="FMUs, an SSP of the system and a container FMU")
    ex.add_argument("--scenario", default=str(REPO / "scenarios" / "default.yaml"),
                    help="scenario whose system and parameters to export")
    ex.add_argument("--out", required=True, help="folder to write")
    ex.add_argument("--container", action="store_true", help="also the loop as one FMU")
    ex.add_argument("--fmi-version", type=int, choices=(2, 3), default=2,
                    help="our FMUs as FMI 2.0 (the default) or FMI 3.0")
    ex.add_argument("--overwrite", action="store_true",
                    help="replace an earlier export in --out (refused without it)")
    ex.set_defaults(func=_cmd_export)

    rp = sub.add_parser("reproduce", help="thesis chapter 5 in co-simulation: report.md")
    rp.add_argument("--out", default="reports/chapter5", help="folder for the report and runs")
    rp.add_argument("--seeds", type=int, default=10, help="seeds per cell (default: %(default)s)")
    rp.add_argument("--od", type=float, action="append", help="limit to these ODs (repeatable)")
    rp.add_argument("--target", action="append", help="limit to these targets (repeatable)")
    rp.add_argument("--workers", type=int, help="worker processes (default: one per core)")
    rp.add_argument("--overwrite", action="store_true",
                    help="start afresh over an earlier reproduction in --out (by default one "
                    "made by the same code resumes)")
    rp.set_defaults(func=_cmd_reproduce)

    sw = sub.add_parser("sweep", help="run a sweep of scenarios on Dask: summary.csv, report.md")
    sw.add_argument("sweep", help="the sweep file (see scenarios/sweeps/)")
    sw.add_argument("--out", required=True, help="folder for the runs and the reports")
    where = sw.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="local worker processes (default: one per "
                       "core)")
    where.add_argument("--scheduler", help="a running Dask scheduler, tls://HOST:PORT (or "
                       "tcp://HOST:PORT with --trust-scheduler)")
    sw.add_argument("--tls-ca-file", metavar="FILE", help="the CA that signed the scheduler's "
                    "certificate (tls://)")
    sw.add_argument("--tls-cert", metavar="FILE", help="this client's certificate (tls://)")
    sw.add_argument("--tls-key", metavar="FILE", help="this client's private key (tls://)")
    sw.add_argument("--trust-scheduler", action="store_true",
                    help="connect to a plain tcp:// scheduler: it can run code as you")
    sw.add_argument("--quiet", action="store_true", help="no progress bar")
    sw.add_argument("--no-plot", action="store_true", help="no figures in report.md")
    sw.add_argument("--overwrite", action="store_true",
                    help="start afresh over an earlier sweep in --out (by default it resumes)")
    sw.add_argument("--allow-large", action="store_true",
                    help="allow runs above 10^7 steps or about 4 GiB of results each")
    sw.set_defaults(func=_cmd_sweep)

    return p


def _add_import(p: argparse.ArgumentParser) -> None:
    p.add_argument("--import", dest="import_python", action="store_true",
                   help="import the python: components' modules to read their variables "
                        "(that runs their code; without it none runs)")


def _host(text: str) -> str:
    from cosim.live.server import check_host

    try:
        return check_host(text, "")
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc).strip()) from None


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text[:20]!r} is not a port number") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"{port} is not a port (0 to 65535; 0: any free one)")
    return port


class _Parser(argparse.ArgumentParser):
    """Usage errors in one line, exit 2, like every other bad input."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _warn(message, category, filename, lineno, file=None, line=None) -> None:
    """A warning is one line on stderr, like an error; so is a note (``cosim.errors.Note``:
    what the master did as documented, such as a unit conversion or a dropped scenario
    value)."""
    from cosim.errors import Note

    what = "note" if isinstance(category, type) and issubclass(category, Note) else "warning"
    print(printable(f"lidar-esc: {what}: {' '.join(str(message).split())}"), file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """The one error boundary: bad input exits 2 and runtime failures 1, each with one line;
    Ctrl-C and SIGTERM exit 130; a traceback only with --debug."""
    import warnings

    argv = sys.argv[1:] if argv is None else list(argv)
    debug = "--debug" in argv
    warnings.showwarning = _warn
    try:
        with _sigterm_interrupts():
            try:
                args = build_parser().parse_args([a for a in argv if a != "--debug"])
            except SystemExit as exc:  # --help, --version, or a usage error already printed
                return exc.code if isinstance(exc.code, int) else 2
            return args.func(args)
    except KeyboardInterrupt:
        if debug:
            raise
        print("lidar-esc: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the boundary: one line, unless --debug
        if debug:
            raise
        code, line = _classify(exc)
        print(printable(f"lidar-esc: {line}"), file=sys.stderr)
        return code


def _sigterm_interrupts():
    """SIGTERM ends the command as Ctrl-C does (``Interrupted``, a KeyboardInterrupt: each
    command cleans up as for Ctrl-C, then exit 130); the previous handlers come back after."""
    import contextlib
    import signal
    import threading

    from cosim.errors import Interrupted

    if threading.current_thread() is not threading.main_thread():
        return contextlib.nullcontext()

    @contextlib.contextmanager
    def installed():
        def interrupt(signum, frame):
            raise Interrupted

        ignored = signal.getsignal(signal.SIGINT) == signal.SIG_IGN  # a background job's
        previous = {s: signal.signal(s, interrupt) for s in (signal.SIGINT, signal.SIGTERM)
                    if not (s == signal.SIGINT and ignored)}
        try:
            yield
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)

    return installed()


# The library names its arguments (run_scenario(stop_time=...)); the command line, its flags:
# the run options' (cosim.options), and these of the commands' own.
_OWN_WORDS = (
    (r"\bpass overwrite=True\b", "add --overwrite"), (r"\boverwrite=True\b", "--overwrite"),
    (r"\bout=", "--out "), (r"\banother out\b", "another --out"), (r"\bsets: ", "--set "),
    (r"\bscheduler=", "--scheduler "), (r"\bworkers=", "--workers "))


@functools.cache
def _cli_words() -> list:
    from cosim.options import OPTIONS

    words = [(rf"\b{o.name}=True\b", o.flag) if o.type is bool else (rf"\b{o.name}=", f"{o.flag} ")
             for o in OPTIONS if o.flag is not None]
    return [(re.compile(pattern), flag) for pattern, flag in (*words, *_OWN_WORDS)]


def cli_words(text: str) -> str:
    """A library message in the command line's words: its arguments become flags."""
    for pattern, flag in _cli_words():
        text = pattern.sub(lambda m, f=flag: f if m.group(0).endswith(("=", " ")) else
                           f.rstrip(), text)
    return text


def _classify(exc: Exception) -> tuple[int, str]:
    """(exit code, line): 2 bad input, 1 a runtime failure or an internal error. It imports
    nothing heavy: an error costs no more than --help."""
    from cosim.errors import OutputsLostError, PeerFailedError, RunsFailedError

    text = " ".join(str(exc).split()) or type(exc).__name__
    if isinstance(exc, ConfigError):
        return 2, f"error: {cli_words(text)}"
    if isinstance(exc, (OutputsLostError, RunsFailedError, PeerFailedError)):
        return 1, f"failed: {text}"
    if isinstance(exc, MemoryError):
        return 1, "failed: out of memory (a smaller run, or fewer recorded variables)"
    if isinstance(exc, FileNotFoundError):
        return 2, f"error: {exc.filename or text}: no such file"
    if isinstance(exc, OSError):
        where = f"{exc.filename}: " if exc.filename else ""
        return 1, f"failed: {where}{exc.strerror or text}"
    return 1, (f"internal error: {type(exc).__name__}: {text[:300]} (run again with --debug "
               "for the traceback, and report it)")


if __name__ == "__main__":
    sys.exit(main())
