"""The compiled kernels in one name space: the twins of geometry, ekf, rollout and pcrb.

The kernels live in modules that mirror their numpy references: :mod:`sims.compiled._geometry`
(:mod:`sims.geometry`, :mod:`sims.walls`), :mod:`sims.compiled._ekf` (:mod:`sims.ekf`,
:mod:`sims.working`), :mod:`sims.compiled._rollout` (:mod:`sims.rollout`) and
:mod:`sims.compiled._pcrb` (:mod:`sims.costs.pcrb`), reading the settings by the named positions
of :mod:`sims.compiled._params`. Every kernel works on one sample at a time, on plain float
arrays, and the drivers (:mod:`sims.compiled.journeys`) loop over the samples: a sample's
numbers never depend on the others, nor on N. This module gathers their names, as they were
when they shared one file.
"""

from __future__ import annotations

from sims.compiled._ekf import (  # noqa: F401
    _activate,
    _backward,
    _buffers,
    _cholesky,
    _forward,
    _gather_rows,
    _gram_downdate,
    _initialise,
    _innovation_matrix,
    _jacobian_rows,
    _joseph,
    _low_rank_downdate,
    _predict_block,
    _scatter,
    _start_working,
    _symmetrise_robot,
    _transition,
    _update,
)
from sims.compiled._geometry import _between, _nearby, crosses_wall, wrap  # noqa: F401
from sims.compiled._pcrb import (  # noqa: F401
    _add_information,
    _jml_sample,
    _predict_average,
    _whitened_rows,
    jml,
    landmark_information,
    miss_patterns,
    nl_model,
    nl_recursion,
)
from sims.compiled._rollout import _journey, freeze, journeys  # noqa: F401
