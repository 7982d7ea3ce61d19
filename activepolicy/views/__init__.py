"""Views of finished runs, made from their records alone (never from live objects).

- :mod:`activepolicy.views.figures`: the PNG figures of a run directory;
- :mod:`activepolicy.views.replay`: its rerun recording; :mod:`activepolicy.views.viewer`
  opens it;
- :mod:`activepolicy.views.compare`: a table and a figure across runs;
- :mod:`activepolicy.views.leaderboard`: a benchmark's table and figures;
- :mod:`activepolicy.views.reference`: the reference's Fig. 6 and Fig. 7 from their runs;
- :mod:`activepolicy.views.files`: the names of the files they write.

The run layer imports nothing of the views. The steps below are what a caller hands to it, as
the ``finish`` of a run (:mod:`activepolicy.runs.finish`): each declares the files it writes,
so that the run directory's manifest lists them before they are made, then draws them from the
records. :func:`activepolicy.run`, the command line and :func:`activepolicy.api.run_benchmark`
pass them.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from activepolicy.views.files import (
    COMPARISON,
    COMPARISON_FILES,
    COST_PNG,
    FIGURE_FILES,
    LEADERBOARD_MD,
    LEADERBOARD_PNG,
    RECORDING_FILE,
    SWEEP_PNG,
)

__all__ = ["draw_run", "draw_comparison", "draw_reference", "RunDrawing", "ComparisonDrawing",
           "LeaderboardDrawing"]


def draw_run(run_dir: str | Path, figures: bool = True, replay: bool = True) -> list[Path]:
    """Draw a run directory's figures and write its recording, from its files alone.

    A recording that cannot be written is reported with a warning, not an error: the results
    are already on disk, and ``activepolicy replay DIR --rebuild`` writes it later.

    Returns
    -------
    list of Path
        The files written.
    """
    run_dir = Path(run_dir)
    written: list[Path] = []
    if figures:
        from activepolicy.views import figures as figures_module

        written.extend(figures_module.make_figures(run_dir))
    if replay:
        try:
            from activepolicy.views import replay as replay_module

            written.append(replay_module.write_recording(run_dir))
        except Exception as err:  # the results are written; say what is missing and go on
            warnings.warn(f"{run_dir}: no replay.rrd ({type(err).__name__}: {err}); "
                          "write it with: activepolicy replay DIR --rebuild", stacklevel=3)
    return written


def draw_comparison(run_dirs: Sequence[str | Path], prefix: str | Path) -> tuple[Path, Path]:
    """``PREFIX.md`` and ``PREFIX.png`` comparing runs (:mod:`activepolicy.views.compare`)."""
    from activepolicy.views import compare

    return compare.write_comparison(run_dirs, prefix)


def draw_reference(out: str | Path, slice_: Any, fixed: str | Path,
                   exploration: Any, trial: int = 0) -> list[Path]:
    """``OUT/fig6.png`` and ``OUT/fig7.png`` from the reference's runs.

    ``slice_`` is Fig. 6's GP slice of run ``fixed`` (:func:`activepolicy.analysis.gp_slice`),
    ``exploration`` the runs of Fig. 7 by label; see :mod:`activepolicy.views.reference`, and
    :func:`activepolicy.api.draw_reference`, which finds the runs and refits the slice.
    """
    from activepolicy.views import reference

    return reference.draw_reference(out, slice_, fixed, exploration, trial=trial)


class RunDrawing:
    """The finish step of a run: its figures and recording, as its config's ``output`` says.

    Parameters
    ----------
    figures : bool, optional
        Draw the figures (default: the config's ``output.figures``); the recording is written
        when the config's ``output.replay`` is true.

    Examples
    --------
    >>> import activepolicy as ap
    >>> cfg = ap.resolve_config({"output": {"figures": True, "replay": False}})
    >>> RunDrawing().files(cfg), RunDrawing(figures=False).files(cfg)
    (['cost.png', 'world.png', 'uncertainty.png'], [])
    """

    def __init__(self, figures: bool | None = None) -> None:
        self.figures = figures

    def _draws(self, cfg: Any) -> tuple[bool, bool]:
        figures = cfg.output.figures if self.figures is None else bool(self.figures)
        return figures, bool(cfg.output.replay)

    def files(self, cfg: Any) -> list[str]:
        """The files drawn for a run of ``cfg``, relative to its directory."""
        figures, replay = self._draws(cfg)
        return [*(FIGURE_FILES if figures else ()), *((RECORDING_FILE,) if replay else ())]

    def __call__(self, out: Path, cfg: Any) -> list[Path]:
        """Draw them into run directory ``out`` from its records."""
        figures, replay = self._draws(cfg)
        return draw_run(out, figures=figures, replay=replay)


class ComparisonDrawing:
    """The finish step of a config's variants: ``comparison.md`` and ``comparison.png``.

    Its subject is the list of ``(name, config)`` of the variants, each run in ``OUT/name``.

    Examples
    --------
    >>> ComparisonDrawing().files([("a", None), ("b", None)])
    ['comparison.md', 'comparison.png']
    """

    def files(self, variants: Sequence[tuple[str, Any]]) -> list[str]:
        """The comparison's files, relative to the variants' folder."""
        return list(COMPARISON_FILES)

    def __call__(self, out: Path, variants: Sequence[tuple[str, Any]]) -> tuple[Path, Path]:
        """Compare the variants' runs in ``out``."""
        return draw_comparison([Path(out) / name for name, _ in variants], Path(out) / COMPARISON)


class LeaderboardDrawing:
    """The finish step of a benchmark: the leaderboard's table and figures from its JSON.

    Its subject is the resolved suite (a suite with ``[[sweep]]`` tables gets ``sweep.png``).

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> LeaderboardDrawing().files(SimpleNamespace(sweeps=()))
    ['leaderboard.md', 'leaderboard.png', 'cost_vs_error.png']
    """

    def files(self, suite: Any) -> list[str]:
        """The files drawn in the benchmark directory."""
        return [LEADERBOARD_MD, LEADERBOARD_PNG, COST_PNG, *((SWEEP_PNG,) if suite.sweeps else ())]

    def __call__(self, out: Path, suite: Any) -> tuple[Path, ...]:
        """Draw them from ``out/leaderboard.json``."""
        from activepolicy.views import leaderboard

        return leaderboard.write_leaderboard(out)
