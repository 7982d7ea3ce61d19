"""The ``activepolicy`` command: run an experiment, redraw its figures, compare runs, replay.

Usage::

    activepolicy run CONFIG [--out DIR] [--seed S] [--trials K] [--jobs J] [--resume] [--force]
    activepolicy benchmark SUITE [--out DIR] [--seed S] [--trials K] [--jobs J] [--resume]
                                 [--force] [--backend B [--scheduler A | --address A]]
    activepolicy plot DIR
    activepolicy compare DIR [DIR ...] [--out PREFIX]
    activepolicy figures reference DIR [--trials N] [--jobs J] [--configs CONFIGS] [--force]
    activepolicy replay DIR [--web] [--save PATH] [--rebuild] [--lifetime SECONDS] [--port PORT]

Bad input (a config with an unknown key, a wrong type, a value out of range; a missing or
unparsable file; a run directory that holds another config's results or cannot be made; a bad
option) ends with exit status 2 and one line on standard error, ``activepolicy: error: ...``,
that names the problem, without a traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from activepolicy.exceptions import CLIError, MissingExtraError
from activepolicy.runs import records

# The config module pulls in the optimiser (scipy, scikit-learn): it is imported only by the
# commands that need it, so that --help and usage errors answer at once.

__all__ = ["main", "build_parser"]

EXIT_USAGE = 2
EXIT_FAILURE = 1


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr like every other error of the command.

    argparse would print the usage block and then ``PROG SUBCOMMAND: error: ...``; the contract
    is a single ``activepolicy: error: ...`` line with exit status 2. Subparsers inherit the
    class, so this covers ``run --seed x`` as well as a missing command.
    """

    def error(self, message: str) -> None:  # type: ignore[override]
        command = self.prog.removeprefix("activepolicy").strip()
        where = f"{command}: " if command else ""
        hint = f"see activepolicy {command + ' ' if command else ''}--help"
        self.exit(EXIT_USAGE, f"activepolicy: error: {where}{message} ({hint})\n")


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {value}")
    return value


def _non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {value}")
    return value


def _directory(text: str) -> Path:
    """A directory argument: an empty one would mean the current directory, so it is refused."""
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a directory, got an empty string")
    if "\0" in text:
        raise argparse.ArgumentTypeError(f"expected a directory, got {text!r} (a NUL)")
    return Path(text)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="activepolicy",
        description="Simulation-based active policy search for robot exploration: EKF-SLAM "
        "costs, Bayesian optimisation of way-point policies, OLC and OLFC planning.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = sub.add_parser("run", help="run the experiment a TOML config describes",
                         description="Run the experiment a TOML config describes and write "
                         "config.toml, evaluations.jsonl, summary.json, figures and replay.rrd "
                         "to the output directory.")
    run.add_argument("config", type=Path, help="the TOML config file")
    run.add_argument("--out", type=_directory, default=None,
                     help="the run directory (default: runs/NAME, NAME from the config)")
    run.add_argument("--seed", type=_non_negative_int, default=None,
                     help="override the config's seed")
    run.add_argument("--trials", type=_positive_int, default=None,
                     help="override the config's number of trials")
    run.add_argument("--jobs", type=_positive_int, default=1,
                     help="worker processes for the trials (default 1); results do not "
                     "depend on it")
    run.add_argument("--backend", choices=("loky", "dask", "ray"), default="loky",
                     help="joblib backend (dask and ray need their extras installed)")
    run.add_argument("--scheduler", default=None,
                     help="address of the Dask scheduler, with --backend dask")
    run.add_argument("--address", default=None,
                     help="address of the Ray cluster, with --backend ray")
    run.add_argument("--resume", action="store_true",
                     help="continue an interrupted run in --out from its evaluation log")
    run.add_argument("--force", action="store_true",
                     help="replace whatever results --out holds")
    shown = run.add_mutually_exclusive_group()
    shown.add_argument("--no-progress", action="store_true",
                       help="no progress bar or lines while it runs (the outcome is printed)")
    shown.add_argument("--quiet", action="store_true",
                       help="print only the run directory at the end (and any error)")
    shown.add_argument("--verbose", action="store_true",
                       help="a line for every cost evaluation while it runs")

    bench = sub.add_parser("benchmark", help="run planners x scenarios and write a leaderboard",
                           description="Run every planner of a suite on every scenario, each "
                           "cell a run directory DIR/SCENARIO/PLANNER, and write "
                           "DIR/leaderboard.md, .png and .json: final squared error and "
                           "landmarks seen with 95% intervals, paired differences against the "
                           "best baseline, wall time per plan.")
    bench.add_argument("suite", type=Path, help="the TOML suite file")
    bench.add_argument("--out", type=_directory, default=None,
                       help="the benchmark directory (default: runs/NAME, NAME from the suite)")
    bench.add_argument("--seed", type=_non_negative_int, default=None,
                       help="override the suite's seed")
    bench.add_argument("--trials", type=_positive_int, default=None,
                       help="override the suite's number of trials")
    bench.add_argument("--jobs", type=_positive_int, default=1,
                       help="trials at a time, every cell's in one pool (default 1); results "
                       "do not depend on it")
    bench.add_argument("--backend", choices=("loky", "dask", "ray"), default="loky",
                       help="joblib backend (dask and ray need their extras installed)")
    bench.add_argument("--scheduler", default=None,
                       help="address of the Dask scheduler, with --backend dask")
    bench.add_argument("--address", default=None,
                       help="address of the Ray cluster, with --backend ray")
    bench.add_argument("--resume", action="store_true",
                       help="continue an interrupted benchmark in --out")
    bench.add_argument("--force", action="store_true",
                       help="replace whatever benchmark results --out holds")
    bench_shown = bench.add_mutually_exclusive_group()
    bench_shown.add_argument("--no-progress", action="store_true",
                             help="no progress while it runs (the leaderboard is printed)")
    bench_shown.add_argument("--quiet", action="store_true",
                             help="print only the benchmark directory at the end")

    plot = sub.add_parser("plot", help="redraw a run's figures from its files",
                          description="Redraw cost.png, world.png and uncertainty.png of a run "
                          "directory from its records alone.")
    plot.add_argument("run_dir", type=Path, help="a run directory")

    compare = sub.add_parser("compare", help="tabulate and plot several runs side by side",
                             description="Write a Markdown table of the final uncertainty of "
                             "several runs (mean and spread over trials, time per plan) and a "
                             "figure of their uncertainty against steps.")
    compare.add_argument("run_dirs", type=Path, nargs="+", help="run directories")
    compare.add_argument("--out", type=Path, default=None,
                         help="prefix of the outputs PREFIX.md and PREFIX.png "
                         "(default: comparison in the current directory)")

    _add_figures(sub)

    replay = sub.add_parser("replay", help="open a run's rerun recording",
                            description="Open DIR/replay.rrd in the rerun viewer.")
    replay.add_argument("run_dir", type=Path, help="a run directory")
    replay.add_argument("--web", action="store_true", help="serve the web viewer instead")
    replay.add_argument("--save", type=Path, default=None,
                        help="write a copy of the recording to PATH and exit")
    replay.add_argument("--rebuild", action="store_true",
                        help="re-record replay.rrd from the run's files first")
    replay.add_argument("--lifetime", type=float, default=None,
                        help="with --web: stop serving after this many seconds")
    replay.add_argument("--port", type=int, default=None,
                        help="with --web: the web viewer's port (default 9090; 0 picks a free one)")
    return parser


def _add_figures(sub: argparse._SubParsersAction) -> None:
    figures = sub.add_parser("figures", help="run and draw the reference's figures",
                             description="Figures of the reference paper, from runs made for "
                             "them.")
    which = figures.add_subparsers(dest="figures_command", required=True, metavar="FIGURES")
    ref = which.add_parser(
        "reference", help="Fig. 6 and Fig. 7 of the reference",
        description="Run (or resume) configs/fixed_horizon.toml and the exploration_olc1, "
        "olc3 and olfc3 configs into DIR/NAME, then draw DIR/fig6.png (one fixed-horizon "
        "optimisation: three paths, the cost against evaluation, a slice of the refitted GP) "
        "and DIR/fig7.png (OLC1, OLC3 and OLFC3 on the same map, and their uncertainty "
        "against steps). Repeating the command resumes the runs it finds.")
    ref.add_argument("out", type=_directory, metavar="DIR", help="the folder of the runs")
    ref.add_argument("--trials", type=_positive_int, default=None,
                     help="trials (maps) of each exploration run (default 5)")
    ref.add_argument("--jobs", type=_positive_int, default=1,
                     help="worker processes of each run (default 1)")
    ref.add_argument("--configs", type=_directory, default=Path("configs"),
                     help="the folder of the four configs (default: configs)")
    ref.add_argument("--dim", type=_non_negative_int, default=None,
                     help="the parameter of Fig. 6's GP slice (default: the one of shortest "
                     "fitted length scale)")
    ref.add_argument("--force", action="store_true",
                     help="replace runs in DIR made from other configs (say, another --trials)")


def _cmd_figures(args: argparse.Namespace) -> int:
    from activepolicy import api

    api.run_reference(args.out, trials=args.trials, jobs=args.jobs, config_dir=args.configs,
                      progress="auto", force=args.force, dim=args.dim)
    try:
        drawn = api.draw_reference(args.out, dim=args.dim)
    except records.RecordsError:
        raise
    except ValueError as err:  # a --dim the policy does not have
        raise CLIError(str(err)) from None
    for path in drawn:
        print(path)
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from activepolicy import api
    from activepolicy.runs import config as config_module
    from activepolicy.views.files import COMPARISON_FILES

    raw = _read_raw(args.config)
    if args.seed is not None:
        raw["seed"] = args.seed
    if args.trials is not None:
        raw["trials"] = args.trials
    backend = args.backend
    address = _cluster_address(args)
    progress = ("quiet" if args.quiet or args.no_progress else
                "verbose" if args.verbose else "auto")
    options = dict(jobs=args.jobs, backend=backend, address=address, resume=args.resume,
                   force=args.force, progress=progress)
    variants = config_module.split_variants(raw)
    if variants is not None:
        name = raw.get("name", args.config.stem)
        out = args.out if args.out is not None else Path("runs") / str(name)
        api.run_variants(variants, out, **options)
        table, figure = (out / name for name in COMPARISON_FILES)
        if args.quiet:
            print(out)
            return 0
        print(f"{len(variants)} variants written to {out}/{{{','.join(n for n, _ in variants)}}}")
        print(table.read_text(encoding="utf-8"))
        print(f"wrote {table} and {figure}")
        return 0
    cfg = config_module.resolve(raw)
    out = args.out if args.out is not None else Path("runs") / cfg.name
    result = api.run(cfg, out=out, **options)
    if args.quiet:
        print(out)
        return 0
    from activepolicy.views import terminal

    unit = "m²" if cfg.cost.heading_weight == 0 else ""
    print(terminal.run_report(result.summary, out, result.files, result.seconds, unit))
    return 0


def _cluster_address(args: argparse.Namespace) -> str | None:
    """The Dask scheduler or Ray cluster of --backend; a one-line error for a mismatch."""
    backend = args.backend
    if args.scheduler is not None and backend != "dask":
        raise CLIError(f"--scheduler is for --backend dask, not --backend {backend}")
    if args.address is not None and backend != "ray":
        raise CLIError(f"--address is for --backend ray, not --backend {backend}"
                       + ("; give a Dask scheduler with --scheduler" if backend == "dask" else ""))
    return args.scheduler if backend == "dask" else args.address


def _cmd_benchmark(args: argparse.Namespace) -> int:
    from activepolicy import api
    from activepolicy.runs import benchmark
    from activepolicy.views import files

    # Every cell is resolved before anything runs.
    suite = benchmark.load_suite(args.suite, seed=args.seed, trials=args.trials)
    out = args.out if args.out is not None else Path("runs") / suite.name
    quiet = args.quiet or args.no_progress
    address = _cluster_address(args)
    api.run_benchmark(suite, out, jobs=args.jobs, backend=args.backend, address=address,
                      resume=args.resume, force=args.force, progress="quiet" if quiet else "auto",
                      on_cell=None if quiet else benchmark.print_cell)
    if args.quiet:
        print(out)
        return 0
    print((out / files.LEADERBOARD_MD).read_text(encoding="utf-8"))
    print(f"wrote {out / files.LEADERBOARD_MD}, {out / files.LEADERBOARD_PNG} and "
          f"{out / files.LEADERBOARD_JSON}")
    return 0


def _read_raw(path: Path) -> dict:
    """Parse the TOML file (errors as ConfigError); resolution happens after overrides."""
    from activepolicy.runs import config as config_module

    return config_module.read_toml(path)


def _check_run_dir(path: Path) -> None:
    if not path.is_dir():
        raise CLIError(f"{path}: not a run directory")
    if not (path / records.CONFIG_FILE).exists():
        raise CLIError(f"{path}: no {records.CONFIG_FILE}; not a run directory")


def _cmd_plot(args: argparse.Namespace) -> int:
    _check_run_dir(args.run_dir)
    from activepolicy.runs import rundir
    from activepolicy.views import figures
    from activepolicy.views.files import FIGURE_FILES

    # The run's lock: a live run may be writing these files, and its records are not complete.
    with rundir.locked(args.run_dir, hint=rundir.BUSY_HINT):
        rundir.claim(args.run_dir, FIGURE_FILES, "plot", create=False)
        missing = rundir.missing_log(args.run_dir, "the figures are drawn")
        drawn = figures.make_figures(args.run_dir)
    if missing:  # once they are drawn: an error would be the one line otherwise
        print(f"activepolicy: warning: {missing}", file=sys.stderr)
    for path in drawn:
        print(path)
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from activepolicy.views import compare

    for d in args.run_dirs:
        _check_run_dir(d)
    prefix = args.out if args.out is not None else Path("comparison")
    table, figure = compare.write_comparison(args.run_dirs, prefix)
    print(table.read_text(encoding="utf-8"))
    print(f"wrote {table} and {figure}")
    return 0


def _cmd_replay(args: argparse.Namespace) -> int:
    try:
        from activepolicy.views import viewer
    except ImportError as err:
        raise CLIError(f"replay is unavailable: {err}") from None
    _check_run_dir(args.run_dir)
    return viewer.main(args)


def _one_line(err: BaseException) -> str:
    return " ".join(str(err).split()) or type(err).__name__


COMMANDS = {"run": _cmd_run, "benchmark": _cmd_benchmark, "plot": _cmd_plot,
            "compare": _cmd_compare, "replay": _cmd_replay, "figures": _cmd_figures}


def _user_errors() -> tuple[type[BaseException], ...]:
    """The errors that mean bad input: reported on one line with exit status 2.

    Config and run-directory errors can only have been raised if their modules were imported,
    so they are looked up without importing them (which would cost the optimiser's imports).
    """
    errors: list[type[BaseException]] = [CLIError, records.RecordsError, OSError,
                                         MissingExtraError]
    config = sys.modules.get("activepolicy.runs.config")
    if config is not None:
        errors.append(config.ConfigError)
    rundir = sys.modules.get("activepolicy.runs.rundir")
    if rundir is not None:
        errors.append(rundir.RunDirectoryError)
    return tuple(errors)


def _end_workers() -> None:
    """Kill the worker processes of joblib's loky pool, if this process started one.

    An interrupted run's workers would otherwise finish the cost evaluation they are in (minutes,
    for a large one) before they notice. Only the pool already made is shut down: asking loky
    for one would start it.
    """
    reusable = sys.modules.get("joblib.externals.loky.reusable_executor")
    executor = getattr(reusable, "_executor", None) if reusable is not None else None
    if executor is not None:
        executor.shutdown(wait=False, kill_workers=True)


@contextlib.contextmanager
def _terminate_as_interrupt() -> Iterator[None]:
    """SIGTERM raises KeyboardInterrupt, as SIGINT does, so that a run ends through the same path.

    Python's default for SIGTERM ends the process at once, without its clean-up: the pool's
    workers were left running.
    """
    def interrupt(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGTERM, interrupt)
    except ValueError:  # not the main thread: leave the signal alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``activepolicy`` command; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        with _terminate_as_interrupt():
            return COMMANDS[args.command](args)
    except KeyboardInterrupt:
        _end_workers()
        print("activepolicy: interrupted; continue with --resume", file=sys.stderr)
        return 130
    except Exception as err:
        planning = sys.modules.get("activepolicy.planning")
        if planning is not None and isinstance(err, planning.PlanningError):
            # A cost failed with optimizer.on_error = "stop": what was evaluated is in the log.
            print(f"activepolicy: stopped: {_one_line(err)}; the evaluations made so far are "
                  "kept in evaluations.jsonl (continue with --resume)", file=sys.stderr)
            return EXIT_FAILURE
        # OSError among them: an --out that cannot be made or written, a file not readable.
        if not isinstance(err, _user_errors()):
            raise
        print(f"activepolicy: error: {_one_line(err)}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
