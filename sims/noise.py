"""The random numbers of the simulated journeys: one generator per sample, drawn in fixed chunks.

Every number a journey uses comes from here, drawn one way (:func:`draw_chunks`):

- :func:`sample_generators` -- sample i's generator, seeded by ``SeedSequence(seed,
  spawn_key=(i,))``, so that sample i sees the same noise whatever N is (common random numbers);
- :func:`draw_initial_truth` -- the n standard normals of each sample's true world, turned into
  x_0 ~ N(m, P) (the first draws of every generator);
- :class:`SampleNoise` -- the bank of all the per-step noise of N samples, drawn on demand in whole
  chunks of :data:`NOISE_CHUNK` steps and kept, so that a cost draws it once for every path;
  :class:`NoiseStreams` reads the same numbers from generators a caller already holds;
- :class:`MissPatterns` -- the detection patterns of the JML bound, M streams of uniforms of
  their own (``spawn_key=(PATTERN_STREAM, m)``, a key of another length than the samples').

Per chunk, sample i draws first the (chunk, 2 + 2L) odometry and sensor normals, then the
(chunk, L) detection uniforms: both drawn whether or not they are used, so two policies (or two
settings) see the same noise at the same step.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sims.checks import check_count, check_seed  # re-exported: their old home
from sims.geometry import wrap_angle
from sims.linalg import correlated, lower_factor
from sims.working import coupled_landmarks
from sims.world import Belief

__all__ = [
    "NOISE_CHUNK",
    "PATTERN_STREAM",
    "check_seed",
    "check_count",
    "sample_generators",
    "draw_chunks",
    "draw_initial_truth",
    "NoiseStreams",
    "SampleNoise",
    "MissPatterns",
]

#: Steps of noise drawn at a time from each sample's generator. A constant, so that the stream
#: of sample i is the same whatever N and max_steps are.
NOISE_CHUNK = 32

#: The miss patterns' streams: SeedSequence(seed, spawn_key=(PATTERN_STREAM, m)). The journeys'
#: noise uses spawn_key=(i,) (:func:`sample_generators`): a key of another length never meets it.
PATTERN_STREAM = 0x4A4D4C


def sample_generators(seed: int, n_samples: int) -> list[np.random.Generator]:
    """One generator per sample, sample i seeded by (seed, i).

    Generator i is ``SeedSequence(seed).spawn(...)[i]``, built directly with
    ``spawn_key=(i,)``, so it does not depend on ``n_samples`` (common random numbers).

    Parameters
    ----------
    seed : int >= 0
    n_samples : int >= 1

    Returns
    -------
    list of numpy.random.Generator, length n_samples
    """
    seed = check_seed(seed)
    n_samples = check_count("n_samples", n_samples)
    return [
        np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(i,))))
        for i in range(n_samples)
    ]


def draw_chunks(
    generators: list[np.random.Generator],
    normals: NDArray[np.float64],
    uniforms: NDArray[np.float64] | None,
    start: int,
    stop: int,
) -> None:
    """Fill steps ``start:stop`` (whole chunks) of each generator's rows, in the one draw order.

    Per chunk of :data:`NOISE_CHUNK` steps, generator i fills ``normals[i, c:c+chunk]`` with
    standard normals and then ``uniforms[i, c:c+chunk]`` with uniforms on [0, 1) (none when
    ``uniforms`` is None, the miss patterns' streams). Every stream of the package is drawn here.

    Parameters
    ----------
    generators : list of Generator, length N
    normals : ndarray of shape (N, S, k) or None
        Written in place; None draws no normals (a stream of uniforms alone).
    uniforms : ndarray of shape (N, S, L) or None
    start, stop : int
        Multiples of ``NOISE_CHUNK`` (``stop`` may be S when S is one).
    """
    for i, g in enumerate(generators):
        for c in range(start, stop, NOISE_CHUNK):
            if normals is not None:
                g.standard_normal(out=normals[i, c : c + NOISE_CHUNK])
            if uniforms is not None:
                g.random(out=uniforms[i, c : c + NOISE_CHUNK])


def draw_initial_truth(
    belief: Belief,
    generators: list[np.random.Generator],
    initial_truth: ArrayLike | None = None,
    normals: NDArray[np.float64] | None = None,
) -> NDArray[np.float64]:
    """Stage 1: the true initial state of each sample, x_0^(i) ~ N(m, P).

    The n standard normals are drawn from every generator even when ``initial_truth`` is given,
    so that the later noise of sample i does not depend on it.

    Parameters
    ----------
    belief : Belief
        (m, P), dimension n.
    generators : list of Generator, length N
    initial_truth : array_like of shape (N, n), optional
        Use these true states instead of drawing them.
    normals : ndarray of shape (N, n), optional
        The n standard normals of each sample, already drawn (:attr:`SampleNoise.initial`);
        ``generators`` are then not read.

    Returns
    -------
    ndarray of shape (N, n)
        Headings wrapped to (-pi, pi].
    """
    n = belief.n
    if normals is None:
        normals = np.stack([g.standard_normal(n) for g in generators])
    if initial_truth is None:
        x0 = correlated(belief.mean, lower_factor(belief.cov), normals)
    else:
        x0 = np.array(initial_truth, dtype=float)
        if x0.shape != (normals.shape[0], n) or not np.all(np.isfinite(x0)):
            raise ValueError(
                f"initial_truth must be a finite array of shape ({normals.shape[0]}, {n}), "
                f"got shape {x0.shape}"
            )
    x0[:, 2] = wrap_angle(x0[:, 2])
    return x0


def _split(normals: NDArray, uniforms: NDArray, L: int) -> tuple[NDArray, NDArray, NDArray]:
    """One step's (N, 2 + 2L) normals and (N, L) uniforms as odometry, sensor, detection."""
    return normals[:, :2], normals[:, 2:].reshape(normals.shape[0], L, 2), uniforms


class NoiseStreams:
    """Per-sample standard noise for each step, read chunk by chunk from generators one holds.

    The same numbers as :class:`SampleNoise` (both draw by :func:`draw_chunks`) for generators
    that have already drawn their initial normals (:func:`draw_initial_truth`), without keeping
    the steps already read. At step t sample i uses 2 odometry normals, L pairs of sensor
    normals and L uniforms for detection.

    Parameters
    ----------
    generators : list of Generator, length N
    n_landmarks : int
    """

    def __init__(self, generators: list[np.random.Generator], n_landmarks: int) -> None:
        self.generators = generators
        self.n_landmarks = n_landmarks
        N = len(generators)
        self._normals = np.empty((N, NOISE_CHUNK, 2 + 2 * n_landmarks))
        self._uniforms = np.empty((N, NOISE_CHUNK, n_landmarks))
        self._chunk = -1

    def step(self, t: int) -> tuple[NDArray, NDArray, NDArray]:
        """Noise of step t (t = 0, 1, ... in order).

        Returns
        -------
        odometry : ndarray of shape (N, 2)
            Standard normals for [v, omega].
        sensor : ndarray of shape (N, L, 2)
            Standard normals for [range, bearing].
        detection : ndarray of shape (N, L)
            Uniforms on [0, 1).
        """
        chunk, k = divmod(t, NOISE_CHUNK)
        if chunk != self._chunk:
            if chunk != self._chunk + 1:
                raise ValueError(f"t must be read in order, got t={t} after chunk {self._chunk}")
            draw_chunks(self.generators, self._normals, self._uniforms, 0, NOISE_CHUNK)
            self._chunk = chunk
        return _split(self._normals[:, k], self._uniforms[:, k], self.n_landmarks)


class SampleNoise:
    """All the standard noise of N samples, drawn once and kept, to be reused by every journey.

    The noise of a sample does not depend on the path, so a cost draws it once for all the
    paths it scores. Sample i reads, from ``SeedSequence(seed, spawn_key=(i,))``, exactly what
    :func:`draw_initial_truth` and :class:`NoiseStreams` read: n normals for its true world,
    then per chunk of ``NOISE_CHUNK`` steps the (chunk, 2 + 2L) odometry and sensor normals and
    the (chunk, L) detection uniforms. The steps are drawn on demand (:meth:`ensure`), in whole
    chunks, so a bank grown for a long path holds the same numbers as a fresh one.

    Parameters
    ----------
    seed : int >= 0
    n_samples : int >= 1
    n_landmarks : int >= 0

    Attributes
    ----------
    initial : ndarray of shape (N, n)
        The standard normals of each sample's true world.
    normals : ndarray of shape (N, S, 2 + 2L)
        Per step, 2 odometry normals then L pairs of sensor normals; S grows by chunks.
    uniforms : ndarray of shape (N, S, L)
        Per step, the detection uniforms.

    Examples
    --------
    A bank grown on demand holds the numbers of a bank drawn at once:

    >>> import numpy as np
    >>> from sims.noise import SampleNoise
    >>> grown, fresh = SampleNoise(0, 3, 2), SampleNoise(0, 3, 2)
    >>> _ = grown.step(5); grown.ensure(70); fresh.ensure(70)
    >>> grown.steps, bool(np.array_equal(grown.normals, fresh.normals))
    (96, True)
    """

    def __init__(self, seed: int, n_samples: int, n_landmarks: int) -> None:
        self.seed = check_seed(seed)
        self.n_samples = check_count("n_samples", n_samples)
        self.n_landmarks = check_count("n_landmarks", n_landmarks, minimum=0)
        self._generators = sample_generators(self.seed, self.n_samples)
        L = self.n_landmarks
        self.initial = np.stack([g.standard_normal(3 + 2 * L) for g in self._generators])
        self.normals = np.empty((self.n_samples, 0, 2 + 2 * L))
        self.uniforms = np.empty((self.n_samples, 0, L))
        self._belief: Belief | None = None
        self._truth: NDArray[np.float64] | None = None
        self._coupled: NDArray[np.bool_] | None = None

    def initial_truth(self, belief: Belief) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """The true worlds x_0 ~ N(m, P) of the samples, and :func:`coupled_landmarks` of P.

        :func:`draw_initial_truth` from :attr:`initial`, kept for the last belief asked for: a
        cost starts most journeys from the same (immutable) prior, and its Cholesky factor and
        the (N, n) product need not be recomputed for each path.

        Returns
        -------
        x0 : ndarray of shape (N, n)
            A fresh copy, which the caller may change.
        coupled : ndarray of bool, shape (L,)
        """
        if belief is not self._belief:
            self._truth = draw_initial_truth(belief, [], normals=self.initial)
            self._coupled = coupled_landmarks(belief.cov)
            self._belief = belief
        return self._truth.copy(), self._coupled.copy()

    @property
    def steps(self) -> int:
        """Steps of noise drawn so far (a multiple of ``NOISE_CHUNK``)."""
        return int(self.normals.shape[1])

    def ensure(self, steps: int) -> None:
        """Draw whole chunks until at least ``steps`` steps of noise are held."""
        chunks = -(-int(steps) // NOISE_CHUNK) - self.steps // NOISE_CHUNK
        if chunks <= 0:
            return
        if self._generators is None:
            raise ValueError(f"this subset of the noise holds {self.steps} steps, not {steps}")
        N, L, size = self.n_samples, self.n_landmarks, chunks * NOISE_CHUNK
        normals = np.empty((N, self.steps + size, 2 + 2 * L))
        uniforms = np.empty((N, self.steps + size, L))
        normals[:, : self.steps] = self.normals
        uniforms[:, : self.steps] = self.uniforms
        draw_chunks(self._generators, normals, uniforms, self.steps, self.steps + size)
        self.normals, self.uniforms = normals, uniforms

    def subset(self, rows: ArrayLike, steps: int) -> SampleNoise:
        """The noise of the samples ``rows`` alone, at least ``steps`` steps of it, as a bank.

        The bank is grown to ``steps`` first and the subset holds copies of its rows and no
        generators: it must not be asked for more steps than it holds (it raises).
        """
        self.ensure(steps)
        rows = np.asarray(rows, dtype=np.int64)
        sub = object.__new__(SampleNoise)
        sub.seed, sub.n_samples, sub.n_landmarks = self.seed, int(rows.size), self.n_landmarks
        sub._generators = None
        sub.initial = self.initial[rows]
        sub.normals, sub.uniforms = self.normals[rows], self.uniforms[rows]
        sub._belief = sub._truth = sub._coupled = None
        return sub

    def matches(self, seed: int, n_samples: int, n_landmarks: int) -> bool:
        """Whether this is the noise of (seed, n_samples) in a world of n_landmarks."""
        return (self.seed, self.n_samples, self.n_landmarks) == (seed, n_samples, n_landmarks)

    def step(self, t: int) -> tuple[NDArray, NDArray, NDArray]:
        """Noise of step t, as :meth:`NoiseStreams.step` (views, drawn on demand)."""
        self.ensure(t + 1)
        return _split(self.normals[:, t], self.uniforms[:, t], self.n_landmarks)


class MissPatterns:
    """The detection patterns delta of the JML bound: M streams of uniforms, drawn once, grown.

    Pattern m reads, from ``SeedSequence(seed, spawn_key=(PATTERN_STREAM, m))``, per chunk of
    ``NOISE_CHUNK`` steps a (chunk, L) block of uniforms u; landmark j is detected at step t
    (when in view) if u[t, j] < p_detect. The uniforms of a step do not depend on the path, its
    length or p_detect, so the same seed gives the same patterns to every path (common random
    numbers: the cost stays deterministic in theta) and a bank grown for a long path holds the
    same numbers as a fresh one.

    Parameters
    ----------
    seed : int >= 0
    n_patterns : int >= 1
    n_landmarks : int >= 0
    """

    def __init__(self, seed: int, n_patterns: int, n_landmarks: int) -> None:
        self.seed, self.n_patterns, self.n_landmarks = int(seed), int(n_patterns), int(n_landmarks)
        self._generators = [
            np.random.default_rng(np.random.SeedSequence(self.seed,
                                                         spawn_key=(PATTERN_STREAM, m)))
            for m in range(self.n_patterns)
        ]
        self._uniforms = np.empty((self.n_patterns, 0, self.n_landmarks))

    def uniforms(self, steps: int) -> NDArray[np.float64]:
        """The uniforms of steps 0..steps-1, array of shape (M, steps, L) (a read-only view)."""
        held = self._uniforms.shape[1]
        if steps > held:
            size = -(-int(steps) // NOISE_CHUNK) * NOISE_CHUNK
            grown = np.empty((self.n_patterns, size, self.n_landmarks))
            grown[:, :held] = self._uniforms
            draw_chunks(self._generators, None, grown, held, size)
            grown.setflags(write=False)
            self._uniforms = grown
        return self._uniforms[:, :steps]

    def detected(self, steps: int, p_detect: float) -> NDArray[np.bool_]:
        """delta: whether a landmark in view would be detected, array of shape (M, steps, L)."""
        return self.uniforms(steps) < p_detect
