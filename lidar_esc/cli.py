"""The lidar-esc command line: simulate, co-simulate, reproduce, sweep and export the loop."""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path

from cosim.errors import ConfigError, printable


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


def _write_run(folder, res: dict, summary: dict) -> None:
    import io

    import numpy as np

    from lidar_esc.plotting import plot_run

    cols = list(res)
    with folder.create("results.csv") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(cols)
        w.writerows(np.column_stack([res[c] for c in cols]).tolist())
    folder.write_atomic("summary.json", json.dumps(summary, indent=2) + "\n")
    png = io.BytesIO()
    plot_run(res["time"], res["R"], res["R_ref"], res["J"], res["EI"], png,
             title=f"{summary['scenario']['method']} on {summary['scenario']['target']}")
    folder.write_atomic("plot.png", png.getvalue())


def _cmd_simulate(args: argparse.Namespace) -> int:
    import math
    from dataclasses import asdict

    from cosim.outdir import OutDir, check_fresh, mark_run
    from cosim.scenario import LARGE_STEPS, MAX_STEPS
    from lidar_esc.loop_scenario import load_loop_scenario
    from models.closed_loop import ClosedLoop
    from models.run_metrics import final_window

    out = Path(args.out)
    if args.stop_time is not None and not math.isfinite(args.stop_time):
        raise ConfigError(f"--stop-time must be a finite number of seconds, got "
                          f"{args.stop_time}")
    check_fresh(out, args.overwrite)
    overrides = {"seed": args.seed, "duration_s": args.stop_time, "method": args.method,
                 "od": args.od, "target": args.target, "cost": args.cost}
    cfg = load_loop_scenario(args.scenario, overrides)
    steps = cfg.duration_s / cfg.dt
    limit = MAX_STEPS if args.allow_large else LARGE_STEPS
    if steps > limit:
        fix = "" if args.allow_large else " (add --allow-large to go up to " \
            f"{MAX_STEPS:.0e})"
        raise ConfigError(f"--stop-time {cfg.duration_s:g}: {steps:.3g} steps of {cfg.dt:g} s, "
                          f"more than {limit:.0e}{fix}")
    start = time.perf_counter()
    res = ClosedLoop(cfg).run()
    wall = time.perf_counter() - start
    valid = res["valid"] > 0
    summary = {
        "status": "completed", "seed": cfg.seed, "wall_time_s": wall,
        "scenario": {k: v for k, v in asdict(cfg).items() if k != "segments"},
        "metrics": {"final_mean_range_m": float(final_window(res["R"][valid]).mean())
                    if valid.any() else None,
                    "final_mean_cost": float(final_window(res["J"]).mean())},
    }
    with OutDir(out).claim(args.overwrite) as claimed:
        mark_run(claimed.folder, {"simulate": str(Path(args.scenario).resolve()),
                                  **{k: v for k, v in overrides.items()}})
        _write_run(claimed.folder, res, summary)
    print(f"simulated {cfg.duration_s:g} s in {wall:.2f} s wall time")
    print(f"results: {out / 'results.csv'}\nsummary: {out / 'summary.json'}\n"
          f"plot:    {out / 'plot.png'}")
    return 0


def _cmd_build_fmus(args: argparse.Namespace) -> int:
    from fmus.build import build_fmus

    out = args.out or ("build/fmus3" if args.fmi_version == 3 else "build/fmus")
    for name, path in build_fmus(out, fmi_version=args.fmi_version).items():
        print(f"{name}: {path}")
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from cosim.run import run_scenario

    summary = run_scenario(args.scenario, args.out, sets=args.set, seed=args.seed,
                           stop_time=args.stop_time, algorithm=args.algorithm,
                           checkpoint_every=args.checkpoint_every, overwrite=args.overwrite,
                           allow_large=args.allow_large)
    return _report(summary, Path(args.out))


def _cmd_resume(args: argparse.Namespace) -> int:
    from cosim.run import resume_run

    return _report(resume_run(args.dir), Path(args.dir))


def _report(summary: dict, out: Path) -> int:
    wall = summary["wall_time_s"]
    if summary["status"] == "terminated":
        f = summary["failure"]
        print(printable(f"terminated at t={f['time_s']:g} s: component {f['component']} "
                        f"{f['reason']}; {wall:.2f} s wall time"))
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
    return 0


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


def build_parser() -> argparse.ArgumentParser:
    from cosim.algorithms import ALGORITHMS
    from lidar_esc import __version__
    from models.model_guided import ESC_PRESETS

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
    t.add_argument("--out", default="models/data/ei_mlp.json", help="weights JSON to write")
    t.set_defaults(func=_cmd_train_ei)

    k = sub.add_parser("check-sensor", help="simulated sensor vs Tables 5.1, 5.2, the EI net")
    k.add_argument("--seed", type=int, default=11, help="collect seed (default: %(default)s)")
    k.set_defaults(func=_cmd_check_sensor)

    b = sub.add_parser("build-fmus", help="build the five FMUs (pythonfmu or pythonfmu3)")
    b.add_argument("--out", help="folder for the FMUs (default: build/fmus, or build/fmus3)")
    b.add_argument("--fmi-version", type=int, choices=(2, 3), default=2,
                   help="FMI 2.0 (pythonfmu, the default) or FMI 3.0 (pythonfmu3)")
    b.set_defaults(func=_cmd_build_fmus)

    r = sub.add_parser("run", help="co-simulate a scenario with the fmpy master")
    r.add_argument("scenario", help="a scenario YAML file or an SSP archive")
    r.add_argument("--out", default="runs/latest",
                   help="folder for results.csv, summary.json, plot.png (default: %(default)s)")
    r.add_argument("--set", action="append", default=[], metavar="INSTANCE.VARIABLE=VALUE",
                   help="start a tunable parameter or an input at VALUE (repeatable)")
    r.add_argument("--seed", type=int, help="the run's seed, instead of the scenario's")
    r.add_argument("--stop-time", type=float, help="simulated seconds, instead of the scenario's")
    r.add_argument("--algorithm", choices=tuple(ALGORITHMS), default="gauss-seidel",
                   help="step algorithm (default: %(default)s)")
    r.add_argument("--checkpoint-every", type=float, metavar="T",
                   help="save a resumable checkpoint every T simulated seconds")
    r.add_argument("--overwrite", action="store_true",
                   help="replace an earlier run in --out (refused without it)")
    r.add_argument("--allow-large", action="store_true",
                   help="allow a run above 10^7 steps or about 4 GiB of results")
    r.set_defaults(func=_cmd_run)

    rs = sub.add_parser("resume", help="continue a run killed after a checkpoint")
    rs.add_argument("dir", help="the run's --out folder, holding checkpoint.json")
    rs.set_defaults(func=_cmd_resume)

    ex = sub.add_parser("export", help="FMUs, an SSP of the system and a container FMU")
    ex.add_argument("--scenario", default="scenarios/default.yaml",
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

    s = sub.add_parser("simulate", help="run the plain-Python closed loop from a scenario")
    s.add_argument("--scenario", default="scenarios/plain/default.yaml",
                   help="a plain-loop scenario (default: %(default)s)")
    s.add_argument("--out", default="runs/default", help="folder for results and plot")
    s.add_argument("--seed", type=int, help="noise seed, instead of the scenario's")
    s.add_argument("--stop-time", type=float, help="simulated seconds, instead of the scenario's")
    s.add_argument("--method", choices=tuple(ESC_PRESETS), help="ESC preset")
    s.add_argument("--od", type=float, help="ND filter optical density")
    s.add_argument("--target", help="target material")
    s.add_argument("--cost", choices=costs, help="cost preset")
    s.add_argument("--overwrite", action="store_true",
                   help="replace an earlier run in --out (refused without it)")
    s.add_argument("--allow-large", action="store_true",
                   help="allow a run above 10^7 steps")
    s.set_defaults(func=_cmd_simulate)
    return p


class _Parser(argparse.ArgumentParser):
    """Usage errors in one line, exit 2, like every other bad input."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def main(argv: list[str] | None = None) -> int:
    """The one error boundary: bad input exits 2 and runtime failures 1, each with one line;
    Ctrl-C and SIGTERM exit 130; a traceback only with --debug."""
    argv = sys.argv[1:] if argv is None else list(argv)
    debug = "--debug" in argv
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
    """SIGTERM ends the command as Ctrl-C does (KeyboardInterrupt: each command cleans up as
    for Ctrl-C, then exit 130); the previous handler comes back after."""
    import contextlib
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return contextlib.nullcontext()

    @contextlib.contextmanager
    def installed():
        def interrupt(signum, frame):
            raise KeyboardInterrupt

        previous = signal.signal(signal.SIGTERM, interrupt)
        try:
            yield
        finally:
            signal.signal(signal.SIGTERM, previous)

    return installed()


def _classify(exc: Exception) -> tuple[int, str]:
    from cosim.errors import OutputsLostError, PeerFailedError
    from lidar_esc.reproduce.runs import RunsFailedError

    text = " ".join(str(exc).split()) or type(exc).__name__
    if isinstance(exc, (ConfigError, RunsFailedError)):
        return 2, f"error: {text}"
    if isinstance(exc, OutputsLostError | PeerFailedError):
        return 1, f"failed: {text}"
    if isinstance(exc, MemoryError):
        return 1, "failed: out of memory (a smaller run, or fewer recorded variables)"
    if isinstance(exc, FileNotFoundError):
        return 2, f"error: {exc.filename or text}: no such file"
    if isinstance(exc, OSError):
        where = f"{exc.filename}: " if exc.filename else ""
        return 1, f"failed: {where}{exc.strerror or text}"
    if isinstance(exc, ValueError):
        return 2, f"error: {text[:600]}"
    return 1, (f"internal error: {type(exc).__name__}: {text[:300]} (run again with --debug "
               "for the traceback, and report it)")


if __name__ == "__main__":
    sys.exit(main())
