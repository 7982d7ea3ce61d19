"""Run and draw: the run layer's runs with the views' drawing as their finish step.

The run layer (:mod:`activepolicy.runs`) writes records and knows nothing of figures; the views
(:mod:`activepolicy.views`) draw from records and reach no live object. These functions join
them, as the command line does: each runs its records with the run layer, and hands it the
views' drawing to run inside the directory's lock, so that the figures, the recording, a
comparison or a leaderboard are listed in the manifest like the records.
:func:`activepolicy.run` is :func:`run`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from activepolicy.runs import benchmark as benchmark_module
from activepolicy.runs import experiment, records
from activepolicy.runs import reference as reference_module
from activepolicy.runs.config import RunConfig
from activepolicy.runs.experiment import RunResult
from activepolicy.views import ComparisonDrawing, LeaderboardDrawing, RunDrawing

__all__ = ["run", "run_variants", "run_benchmark", "run_reference", "draw_reference"]


def run(
    cfg: RunConfig | Mapping[str, Any],
    out: str | Path | None = None,
    jobs: int = 1,
    backend: str = "loky",
    address: str | None = None,
    resume: bool = False,
    force: bool = False,
    progress: bool | str = False,
    figures: bool | None = None,
) -> RunResult:
    """Run every trial of a config, write the run directory, and draw its figures.

    The run is :func:`activepolicy.runs.experiment.run`; its finish step is the views'
    drawing (:class:`activepolicy.views.RunDrawing`): the figures when ``figures`` (default:
    the config's ``output.figures``) and the recording when ``output.replay``.

    Parameters
    ----------
    cfg : RunConfig or mapping
        A config (:func:`activepolicy.runs.config.resolve` or ``load``); it is checked again,
        and a raw mapping is resolved first.
    out : path, optional
        The run directory. Without it nothing is written and the records stay in memory.
    jobs : int
        Worker processes for the trials (1: in this process).
    backend : {"loky", "threading", "dask", "ray"}
        joblib's backend; ``address`` names the Dask scheduler or Ray cluster.
    resume : bool
        Continue the run in ``out`` from its evaluation log.
    force : bool
        Replace whatever results ``out`` holds.
    progress : bool or {"auto", "bar", "lines", "verbose", "quiet"}
        What to show while it runs (:mod:`activepolicy.runs.progress`): True is ``"auto"``, a
        bar on a terminal and plain lines elsewhere; False is ``"quiet"``.
    figures : bool, optional
        Draw the figures (default: the config's ``output.figures``).

    Returns
    -------
    RunResult
        Its ``trials`` are typed records (``result.trials[0].first_plan.ratio_to_straight``);
        ``summary`` is ``summary.json`` as a dict.

    Examples
    --------
    Without ``out`` nothing is written and the records stay in memory:

    >>> import activepolicy as ap
    >>> result = ap.run({"cost": {"n_samples": 5},
    ...                  "optimizer": {"n_calls": 3, "n_init": 3, "final_candidates": 0}})
    >>> result.out is None, result.summary["trials"][0]["landmarks_seen"] <= 5
    (True, True)
    """
    return experiment.run(cfg, out=out, jobs=jobs, backend=backend, address=address,
                          resume=resume, force=force, progress=progress,
                          finish=RunDrawing(figures))


def run_variants(variants: list[tuple[str, RunConfig]], out: str | Path,
                 figures: bool | None = None, **kwargs: Any) -> list[RunResult]:
    """Run each variant of a config into ``OUT/NAME``, drawn, then compare them.

    As :func:`activepolicy.runs.experiment.run_variants`, with each run drawn as by
    :func:`run` and ``OUT/comparison.md`` and ``OUT/comparison.png`` written beside them
    (:class:`activepolicy.views.ComparisonDrawing`).

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from activepolicy.runs import config
    >>> raw = {"cost": {"n_samples": 4}, "output": {"figures": False, "replay": False},
    ...        "optimizer": {"n_calls": 3, "n_init": 3, "final_candidates": 0},
    ...        "variants": [{"name": "a"}, {"name": "b", "seed": 1}]}
    >>> out = Path(tempfile.mkdtemp())
    >>> results = run_variants(config.split_variants(raw), out)
    >>> sorted(p.name for p in out.glob("comparison.*"))
    ['comparison.md', 'comparison.png']
    """
    return experiment.run_variants(variants, out, compare=ComparisonDrawing(),
                                   finish=RunDrawing(figures), **kwargs)


def run_benchmark(suite: benchmark_module.Suite, out: str | Path, jobs: int = 1,
                  backend: str = "loky", address: str | None = None, resume: bool = False,
                  force: bool = False, progress: bool | str = False,
                  on_cell: Callable[[int, int, benchmark_module.Cell], None] | None = None
                  ) -> dict[str, Any]:
    """Run every cell of a suite into ``out`` and write and draw the leaderboard.

    As :func:`activepolicy.runs.benchmark.run_benchmark`, each cell drawn as its config's
    ``output`` says (the suite's ``figures`` and ``replay``) and the leaderboard's table and
    figures drawn from ``leaderboard.json`` (:class:`activepolicy.views.LeaderboardDrawing`).

    Returns
    -------
    dict
        The leaderboard, also written to ``out/leaderboard.json``.

    Examples
    --------
    See ``docs/examples/plot_4_tiny_benchmark.py``; the command is ``activepolicy benchmark``.

    >>> callable(run_benchmark)
    True
    """
    return benchmark_module.run_benchmark(suite, out, jobs=jobs, backend=backend,
                                          address=address, resume=resume, force=force,
                                          progress=progress, on_cell=on_cell,
                                          finish=RunDrawing(), report=LeaderboardDrawing())


def run_reference(out: str | Path, **kwargs: Any) -> dict[str, Path]:
    """Run (or resume) the reference's four runs into ``out/NAME``, each drawn as by :func:`run`.

    The arguments are those of :func:`activepolicy.runs.reference.run_reference`.

    Examples
    --------
    >>> from activepolicy.runs import reference
    >>> sorted(reference.REFERENCE_CONFIGS)
    ['fixed_horizon', 'olc1', 'olc3', 'olfc3']
    """
    return reference_module.run_reference(out, finish=RunDrawing(), **kwargs)


def draw_reference(out: str | Path, dim: int | None = None, trial: int = 0) -> list[Path]:
    """Draw ``out/fig6.png`` and ``out/fig7.png`` from the reference's runs in ``out``.

    The GP slice of Fig. 6 is refitted on the fixed-horizon run's logged evaluations
    (:func:`activepolicy.analysis.gp_slice`), then both figures are drawn
    (:func:`activepolicy.views.reference.draw_reference`).

    Parameters
    ----------
    out : path
        The reference folder of :func:`run_reference`.
    dim : int, optional
        The parameter of Fig. 6's GP slice (default: the one of shortest length scale).
    trial : int
        The trial drawn.

    Returns
    -------
    list of Path
        ``[fig6.png, fig7.png]``.

    Raises
    ------
    RecordsError
        If a run is missing from ``out``, saying how to make it.

    Examples
    --------
    >>> import tempfile
    >>> draw_reference(tempfile.mkdtemp())  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    activepolicy.runs.records.RecordsError: .../fixed_horizon: no run there; make it with: ...
    """
    from activepolicy import analysis
    from activepolicy.views import reference as reference_view

    out = Path(out)
    fixed_name, exploration = reference_module.FIXED_HORIZON, reference_module.EXPLORATION
    for name in (fixed_name, *exploration):
        if not (out / name / records.CONFIG_FILE).is_file():
            raise records.RecordsError(f"{out / name}: no run there; make it with: activepolicy "
                                       f"figures reference {out}")
    fixed = out / fixed_name
    slice_ = analysis.gp_slice(fixed, trial=trial, plan=0, dim=dim)
    return reference_view.draw_reference(out, slice_, fixed,
                                         {name: out / name for name in exploration}, trial)
