"""Views of finished runs, made from their records alone (never from live objects).

- :mod:`activepolicy.views.figures`: the PNG figures of a run directory;
- :mod:`activepolicy.views.replay`: its rerun recording; :mod:`activepolicy.views.viewer`
  opens it;
- :mod:`activepolicy.views.compare`: a table and a figure across runs;
- :mod:`activepolicy.views.reference`: the reference's Fig. 6 and Fig. 7 from their runs.

The run layer calls :func:`draw_run` at the end of a run and :func:`draw_comparison` after
its variants; nothing else of the views is imported by the layers below.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from pathlib import Path

__all__ = ["draw_run", "draw_comparison", "draw_reference"]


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


def draw_reference(out: str | Path, dim: int | None = None) -> list[Path]:
    """``OUT/fig6.png`` and ``OUT/fig7.png`` from the reference's runs in ``OUT``.

    The runs are made by :func:`activepolicy.runs.reference.run_reference`; see
    :mod:`activepolicy.views.reference`.
    """
    from activepolicy.views import reference

    return reference.draw_reference(out, dim=dim)
