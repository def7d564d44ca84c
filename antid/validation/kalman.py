"""Steady-state Kalman state estimator for an ``antid.model/2`` model, and its noise covariances.

Model (discrete, the document's A, B, C, D) with process noise entering through G and white
measurement noise::

    x[k+1] = A x[k] + B u[k] + G w[k],     w ~ N(0, Q_w),  Q = G Q_w Gᵀ
    y[k]   = C x[k] + D u[k] + v[k],       v ~ N(0, R)

The default G is B: the disturbance is referred to the model's input (for a rate-command ->
encoder model that is rate noise, i.e. wind torque as seen by the velocity loop, which the
rigid-body integrator turns into a random walk of the encoder angle).

Filter (the same convention as ``filterpy.kalman.KalmanFilter``: predict, then update)::

    e[k]       = y[k] - C x̂[k|k-1] - D u[k]                 innovation,  Cov = S = C P Cᵀ + R
    x̂[k|k]     = x̂[k|k-1] + K e[k]                           K = P Cᵀ S⁻¹
    x̂[k+1|k]   = A x̂[k|k] + B u[k]

with P the steady-state prior covariance from the discrete algebraic Riccati equation
``P = A P Aᵀ - A P Cᵀ S⁻¹ C P Aᵀ + Q`` (``scipy.linalg.solve_discrete_are``). With K fixed,
the filter is a linear time-invariant system in (u, y) (the *predictor form*)::

    x̂[k+1|k] = A(I - K C) x̂[k|k-1] + (B - A K D) u[k] + A K y[k]

which ``antid.lti.simulate_discrete`` runs without a per-sample Python loop (the lifted,
chunked recursion).

Noise covariances are estimated from the data by autocovariance least squares (ALS,
Odelson, Rajamani & Rawlings, Automatica 42 (2006) 303-308) on the innovations of an initial
filter; see :func:`estimate_noise`. antenna-model.md has no equations for the estimator;
the numbers in the docstrings refer to the equations written there.
"""
from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from antid.errors import AntidError
from antid.lru import CacheInfo, LRUCache
from antid.lti import StateSpaceMatrices, simulate_discrete
from antid.records import lagged_products, map_by_length


def _as_2d(x: np.ndarray, name: str, batch: bool = False) -> np.ndarray:
    """x as samples × channels, or with ``batch`` also records × samples × channels (kept 3-D)."""
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2 and not (batch and x.ndim == 3):
        raise AntidError(f"{name} must be a 1-D or 2-D (samples x channels) array"
                         f"{' or 3-D (records x samples x channels)' if batch else ''}, got shape {x.shape}")
    return x


def free_response(F: np.ndarray, H: np.ndarray, n_samples: int) -> np.ndarray:
    """Free-response matrix O with O[k] = H F^k: out[k] = O[k] x0 when w = 0.

    Row i of O[k] is the state at k of x⁺ = Fᵀ x from x = H_iᵀ: a free response, simulated by
    ``antid.lti.simulate_discrete`` (no Python loop over k, and as exact as stepping H F^k,
    including for the non-normal F it steps directly).

    Parameters
    ----------
    F : numpy.ndarray
        n × n state matrix.
    H : numpy.ndarray
        p × n output matrix.
    n_samples : int
        N.

    Returns
    -------
    numpy.ndarray
        O, N × p × n.
    """
    p, n = H.shape
    free = simulate_discrete(F.T, np.zeros((n, 1)), np.eye(n), np.zeros((n, 1)), np.zeros((p, n_samples, 1)), H)
    return np.ascontiguousarray(np.swapaxes(free, 0, 1))


@dataclass
class InitialConditions:
    """What :func:`estimate_initial_conditions` fits besides the input's response: x0, d and c.

    Attributes
    ----------
    x0 : numpy.ndarray
        n: initial state.
    input_offset : numpy.ndarray
        m: constant d added to the input (zeros unless fitted).
    output_offset : numpy.ndarray
        p: constant c added to the output (zeros unless fitted).

    With a batch of records each has a leading records axis.
    """

    x0: np.ndarray
    input_offset: np.ndarray
    output_offset: np.ndarray


def estimate_initial_conditions(F: np.ndarray, G: np.ndarray, H: np.ndarray, J: np.ndarray,
                                w: np.ndarray, y: np.ndarray, *, offsets: bool = False,
                                max_samples: int = 200_000) -> InitialConditions:
    """Initial state (and, with ``offsets``, constant input and output offsets d, c) minimising
    Σ‖y[k] - out[k]‖² for x[k+1] = F x[k] + G (w[k] + d), out[k] = H x[k] + J (w[k] + d) + c.

    out = out_zero_state(w) + O x0 + S d + c is affine in (x0, d, c), with O[k] = H F^k the
    free response and S the zero-state response to a unit step of each input, so they are the
    linear least-squares solution (minimum norm where they are not separable, e.g. c and an
    integrator's state; the design is factorised once per system and length,
    :func:`initial_conditions_cache_info`), as MATLAB's
    ``compare(..., 'InitialCondition', 'e')`` — which fits x0 only — on the first
    ``max_samples`` samples (the cap bounds memory, N·p·(n + m + p)).
    Equal-length records at once: w and y of shape (records, samples, channels); the fields
    then have a leading records axis.

    Parameters
    ----------
    F, G, H, J : numpy.ndarray
        The system.
    w, y : numpy.ndarray
        Input and output, samples × channels (1-D: one channel), or records × samples × channels.
    offsets : bool
        Also fit d and c.
    max_samples : int
        Samples used from the start.

    Returns
    -------
    InitialConditions

    Raises
    ------
    AntidError
        For arrays of the wrong dimension.
    """
    w, y = _as_2d(w, "input", batch=True), _as_2d(y, "output", batch=True)
    batched = w.ndim == 3
    w, y = w[..., :max_samples, :], y[..., :max_samples, :]
    N, m, p, n = w.shape[-2], w.shape[-1], y.shape[-1], F.shape[0]
    resid = (y - simulate_discrete(F, G, H, J, w)).reshape(-1, N * p)
    if N * p * (n + m + p) > IC_DIRECT_MAX_ENTRIES:
        theta = _initial_conditions_by_blocks(F, G, H, J, resid, N, m, offsets)
    else:
        d = _initial_conditions_design(F, G, H, J, N, m, offsets)
        theta = ((resid @ d.U) * d.s_inv) @ d.Vt / d.scale     # one row per record
    if not batched:
        theta = theta[0]
    x0, d, c = theta[..., :n], theta[..., n:n + m], theta[..., n + m:]
    if not offsets:
        d, c = np.zeros(x0.shape[:-1] + (m,)), np.zeros(x0.shape[:-1] + (p,))
    return InitialConditions(x0, d, c)


#: Largest design (entries of N p × (n + m + p)) :func:`estimate_initial_conditions` factorises
#: whole; a longer record's normal equations are summed block by block
#: (:func:`_initial_conditions_by_blocks`), in memory bounded by IC_BLOCK samples
IC_DIRECT_MAX_ENTRIES = 8_000_000
IC_BLOCK = 50_000


def _initial_conditions_by_blocks(F, G, H, J, resid: np.ndarray, N: int, m: int, offsets: bool) -> np.ndarray:
    """The minimum-norm least squares of :func:`estimate_initial_conditions` for a long record,
    from its normal equations summed over blocks of IC_BLOCK samples: XᵀX and Xᵀr of the
    column-scaled design X = [O, S, 1] (O[k] = H F^k = (H F^{k₀}) F^{k − k₀} in the block from
    k₀), solved by the eigenvectors of XᵀX above a cut-off of 100 k eps λ_max (the rounding of
    a Gram's eigenvalues: directions below ~10⁻⁶ s₁ are dropped, where the direct SVD keeps
    those above eps max(X.shape) s₁; the fit they leave out is below that level). The memory
    is a block's, not the record's N p (n + m + p)."""
    F, G, H, J = (np.asarray(x, dtype=float) for x in (F, G, H, J))
    p, n = H.shape
    k = n + (m + p if offsets else 0)
    steps = ([simulate_discrete(F, G[:, [i]], H, J[:, [i]], np.ones((N, 1))) for i in range(m)]
             if offsets else [])
    XtX, XtR = np.zeros((k, k)), np.zeros((k, resid.shape[0]))
    Hk = H.copy()
    Fb = np.linalg.matrix_power(F, IC_BLOCK)
    for a in range(0, N, IC_BLOCK):
        b = min(N, a + IC_BLOCK)
        cols = [free_response(F, Hk, b - a).reshape(-1, n)]
        if offsets:
            cols.append(np.stack([st[a:b].reshape(-1) for st in steps], axis=1))
            cols.append(np.tile(np.eye(p), (b - a, 1)))
        X = np.hstack(cols)
        XtX += X.T @ X
        XtR += X.T @ resid[:, a * p:b * p].T
        Hk = Hk @ Fb
    scale = np.sqrt(np.diag(XtX))
    scale[scale == 0] = 1.0
    ev, V = np.linalg.eigh(XtX / np.outer(scale, scale))
    tol = 100 * k * np.finfo(float).eps * ev.max()
    inv = np.where(ev > tol, 1.0 / np.where(ev > tol, ev, 1.0), 0.0)
    return ((V * inv) @ (V.T @ (XtR / scale[:, None]))).T / scale


#: Designs of :func:`estimate_initial_conditions` kept (the equal-length blocks of one split
#: share one), and the largest kept (entries of the N p × (n + m + p) matrix).
IC_CACHE_SIZE = 4
IC_CACHE_MAX_ENTRIES = 2_000_000
_ic_cache: LRUCache[_Design] = LRUCache(IC_CACHE_SIZE)


def initial_conditions_cache_info() -> CacheInfo:
    """Hits and misses of the designs :func:`estimate_initial_conditions` keeps.

    Each call looks its design's factorisation up once, keyed on the bytes of the system's
    matrices, the record length and ``offsets``: records of one length of one system share it.

    Returns
    -------
    antid.lru.CacheInfo
    """
    return _ic_cache.info()


@dataclass
class _Design:
    """The SVD of a column-scaled design X/scale = U diag(s) Vᵀ, with 1/s (0 past the cut-off)."""

    U: np.ndarray
    s_inv: np.ndarray
    Vt: np.ndarray
    scale: np.ndarray


def _initial_conditions_design(F, G, H, J, N: int, m: int, offsets: bool) -> _Design:
    """SVD (U, 1/s, Vᵀ, column scale) of the design X = [O, S, 1] of
    :func:`estimate_initial_conditions`, which depends on the system and N only: the
    minimum-norm solution of ``numpy.linalg.lstsq`` (its cut-off, eps max(X.shape) s₁), and
    factorised once for records of the same length."""
    F, G, H, J = (np.asarray(x, dtype=float) for x in (F, G, H, J))
    key = (F.tobytes(), G.tobytes(), H.tobytes(), J.tobytes(), F.shape, G.shape, H.shape, N, m, offsets)
    hit = _ic_cache.get(key)
    if hit is not None:
        return hit
    p, n = H.shape
    cols = [free_response(F, H, N).reshape(-1, n)]
    if offsets:
        cols.append(np.stack([simulate_discrete(F, G[:, [i]], H, J[:, [i]], np.ones((N, 1))).reshape(-1)
                              for i in range(m)], axis=1))
        cols.append(np.tile(np.eye(p), (N, 1)))
    X = np.hstack(cols)
    scale = np.linalg.norm(X, axis=0)   # state, input and output units differ by decades
    scale[scale == 0] = 1.0
    U, sv, Vt = np.linalg.svd(X / scale, full_matrices=False)
    keep = sv > np.finfo(float).eps * max(X.shape) * (sv[0] if len(sv) else 0.0)
    design = _Design(U, np.where(keep, 1.0 / np.where(keep, sv, 1.0), 0.0), Vt, scale)
    if X.size <= IC_CACHE_MAX_ENTRIES:
        _ic_cache.put(key, design)
    return design


def estimate_initial_state(F: np.ndarray, G: np.ndarray, H: np.ndarray, J: np.ndarray,
                           w: np.ndarray, y: np.ndarray, max_samples: int = 20_000) -> np.ndarray:
    """Initial state minimising Σ‖y[k] - out[k]‖² for x[k+1] = F x[k] + G w[k], out[k] = H x[k] + J w[k].

    :func:`estimate_initial_conditions` without offsets, on the first ``max_samples`` samples
    (100 s at 200 Hz: the free response of a stable mode has long decayed).

    Parameters
    ----------
    F, G, H, J : numpy.ndarray
        The system.
    w, y : numpy.ndarray
        Input and output (as :func:`estimate_initial_conditions`).
    max_samples : int
        Samples used from the start.

    Returns
    -------
    numpy.ndarray
        x0 (records × n for a batch).
    """
    return estimate_initial_conditions(F, G, H, J, w, y, max_samples=max_samples).x0


@dataclass
class NoiseCovariance:
    """Process and measurement noise covariances Q = G Q_w Gᵀ and R of the model of this module's docstring.

    Attributes
    ----------
    G : numpy.ndarray
        n × g: where the process noise enters.
    Q_w : numpy.ndarray
        g × g (diagonal): process-noise covariance in w's units.
    R : numpy.ndarray
        p × p (diagonal): measurement-noise covariance.
    method : str
        How they were estimated.
    """

    G: np.ndarray
    Q_w: np.ndarray
    R: np.ndarray
    method: str

    @property
    def Q(self) -> np.ndarray:
        """Q = G Q_w Gᵀ, n × n."""
        return self.G @ self.Q_w @ self.G.T


@dataclass
class KalmanResult:
    """A filter run: e[k] = y[k] − ŷ[k|k−1], one row per sample (records × N × · for a batch).

    Attributes
    ----------
    innovations : numpy.ndarray
        N × p, e[k] = y[k] - ŷ[k|k-1].
    predicted : numpy.ndarray
        N × p, one-step-ahead prediction ŷ[k|k-1] = C x̂[k|k-1] + D u[k].
    states : numpy.ndarray or None
        N × n, filtered states x̂[k|k] (None when not asked for).
    S : numpy.ndarray
        p × p innovation covariance.
    """

    innovations: np.ndarray
    predicted: np.ndarray
    states: np.ndarray | None
    S: np.ndarray

    @property
    def nis(self) -> np.ndarray:
        """Normalised innovation squared eᵀ S⁻¹ e per sample (χ² with p dof for a consistent filter)."""
        return np.einsum("...ki,ij,...kj->...k", self.innovations, np.linalg.inv(self.S), self.innovations)


@dataclass
class SteadyStateKalman(StateSpaceMatrices):
    """Steady-state Kalman filter x̂[k|k] = x̂[k|k−1] + K e[k] of (A, B, C, D) with noise covariances Q, R.

    Attributes
    ----------
    A, B, C, D : numpy.ndarray
        The discrete model.
    Q, R : numpy.ndarray
        Process (state) and measurement noise covariances.
    P : numpy.ndarray
        Steady-state prior covariance (DARE solution).
    K : numpy.ndarray
        Filter gain P Cᵀ S⁻¹ (filterpy's K).
    S : numpy.ndarray
        Innovation covariance C P Cᵀ + R.
    """

    Q: np.ndarray
    R: np.ndarray
    P: np.ndarray
    K: np.ndarray
    S: np.ndarray

    @classmethod
    def design(cls, ss: StateSpaceMatrices, Q: np.ndarray, R: np.ndarray) -> "SteadyStateKalman":
        """P = A P Aᵀ − A P Cᵀ S⁻¹ C P Aᵀ + Q (the filter DARE, dual of the control DARE: a = Aᵀ, b = Cᵀ), then K and S.

        Parameters
        ----------
        ss : StateSpaceMatrices
            The discrete model.
        Q, R : numpy.ndarray
            Process (state) and measurement noise covariances.

        Returns
        -------
        SteadyStateKalman

        Raises
        ------
        AntidError
            When the DARE has no stabilising solution.
        """
        A, B, C, D = ss.A, ss.B, ss.C, ss.D
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        R = np.atleast_2d(np.asarray(R, dtype=float))
        try:
            P = scipy.linalg.solve_discrete_are(A.T, C.T, Q, R)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise AntidError(f"no steady-state Kalman filter for this model: the Riccati equation has no "
                             f"stabilising solution ({exc}); is a mode on or outside the unit circle "
                             f"neither driven by the noise nor seen by the output?") from None
        P = 0.5 * (P + P.T)
        S = C @ P @ C.T + R
        K = np.linalg.solve(S, C @ P).T
        return cls(A, B, C, D, Q, R, P, K, S)

    def predictor(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """F = A(I − KC), G = [B − AKD, AK], H = [−C; I − KC], J = [[−D, I], [−KD, K]]: the filter as an LTI system.

        State x̂[k|k-1], input [u; y], outputs [e; x̂[k|k]] (this module's predictor form).

        Returns
        -------
        (F, G, H, J) : tuple of numpy.ndarray
        """
        A, B, C, D, K = self.A, self.B, self.C, self.D, self.K
        n, p = A.shape[0], C.shape[0]
        IKC = np.eye(n) - K @ C
        F = A @ IKC
        G = np.hstack([B - A @ K @ D, A @ K])
        H = np.vstack([-C, IKC])
        J = np.block([[-D, np.eye(p)], [-K @ D, K]])
        return F, G, H, J

    def filter(self, u: np.ndarray, y: np.ndarray, x0: np.ndarray | str | None = None,
               states: bool = True) -> KalmanResult:
        """Run the filter on (u, y), vectorised (``simulate_discrete`` on :meth:`predictor`).

        ``x0`` is the prior x̂[0|-1]: an array, None (zero), or ``"estimate"`` (least squares on
        the innovations, :func:`estimate_initial_state` — as MATLAB ``predict`` with x0 estimated).
        ``states=False`` skips the filtered states (``KalmanResult.states`` is then None), the
        bulk of the work for a many-state model. Equal-length records at once: u and y of
        shape (records, samples, channels), x0 (records, n); every result then has a leading
        records axis.

        Parameters
        ----------
        u, y : numpy.ndarray
            Input and output, samples × channels (1-D: one channel), or a batch.
        x0 : numpy.ndarray, "estimate" or None
            The prior x̂[0|-1].
        states : bool
            Also return the filtered states.

        Returns
        -------
        KalmanResult

        Raises
        ------
        AntidError
            For input and output of different lengths or dimensions.
        """
        u = _as_2d(u, "input", batch=True)
        y = _as_2d(y, "output", batch=True)
        if u.shape[:-1] != y.shape[:-1]:
            raise AntidError(f"input and output differ in length ({u.shape[-2]} vs {y.shape[-2]} samples)"
                             if u.ndim == y.ndim else "input and output: one is a batch of records, the other not")
        F, G, H, J = self.predictor()
        w = np.concatenate([u, y], axis=-1)
        p = y.shape[-1]
        if isinstance(x0, str):
            x0 = estimate_initial_state(F, G, H[:p], J[:p], w, np.zeros_like(y))
        rows = slice(None) if states else slice(0, p)
        out = simulate_discrete(F, G, H[rows], J[rows], w, x0)
        e = np.ascontiguousarray(out[..., :p])
        return KalmanResult(innovations=e, predicted=y - e, states=out[..., p:] if states else None, S=self.S)


def filter_filterpy(kf_model: SteadyStateKalman, u: np.ndarray, y: np.ndarray, x0: np.ndarray | None = None,
                    P0: np.ndarray | None = None) -> tuple[KalmanResult, np.ndarray]:
    """The reference: ``filterpy.kalman.KalmanFilter``, one update/predict per sample.

    Time-varying (P0 defaults to the steady-state P, so the gain starts converged); the
    feedthrough D, which filterpy lacks, is subtracted from the measurement. Slow (a Python
    loop): for tests and the benchmark.

    Parameters
    ----------
    kf_model : SteadyStateKalman
        Model and noise covariances.
    u, y : numpy.ndarray
        Input and output, samples × channels.
    x0 : numpy.ndarray, optional
        Prior state (zero).
    P0 : numpy.ndarray, optional
        Prior covariance (the steady-state P).

    Returns
    -------
    result : KalmanResult
        The run.
    K : numpy.ndarray
        The last gain used.
    """
    from filterpy.kalman import KalmanFilter

    u = _as_2d(u, "input")
    y = _as_2d(y, "output")
    n, p, m = kf_model.A.shape[0], kf_model.C.shape[0], kf_model.B.shape[1]
    kf = KalmanFilter(dim_x=n, dim_z=p, dim_u=m)
    kf.F, kf.B, kf.H = kf_model.A.copy(), kf_model.B.copy(), kf_model.C.copy()
    kf.Q, kf.R = kf_model.Q.copy(), kf_model.R.copy()
    kf.x = np.zeros((n, 1)) if x0 is None else np.asarray(x0, dtype=float).reshape(n, 1)
    kf.P = kf_model.P.copy() if P0 is None else np.asarray(P0, dtype=float)
    N = len(y)
    e = np.empty((N, p))
    xs = np.empty((N, n))
    z = y - u @ kf_model.D.T
    for k in range(N):
        kf.update(z[k].reshape(p, 1))
        e[k] = kf.y[:, 0]
        xs[k] = kf.x[:, 0]
        kf.predict(u=u[k].reshape(m, 1))
    return KalmanResult(innovations=e, predicted=y - e, states=xs, S=kf.S), kf.K


def _records(u, y) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """(u, y) as equal-length lists of 2-D records (a single array pair is one record)."""
    if isinstance(y, np.ndarray):
        u, y = [u], [y]
    us = [_as_2d(a, "input") for a in u]
    ys = [_as_2d(b, "output") for b in y]
    if len(us) != len(ys) or any(len(a) != len(b) for a, b in zip(us, ys)):
        raise AntidError("input and output records differ in number or length")
    return us, ys


def _pooled_autocov(es: Sequence[np.ndarray], n_lags: int, burn: int) -> np.ndarray:
    """Sample autocovariances Ĉ_j = Σ_k e[k+j] e[k]ᵀ / (number of products), j = 0..n_lags-1,
    pooled over records; each record's first ``burn`` samples (at most a fifth) are a
    transient and left out."""
    es = [e[min(burn, len(e) // 5):] for e in es]
    cnt = np.sum([np.maximum(len(e) - np.arange(n_lags), 0) for e in es], axis=0)
    if np.any(cnt == 0):
        raise AntidError(f"records too short for {n_lags} innovation autocovariance lags")
    return lagged_products(es, es, n_lags - 1)[n_lags - 1:] / cnt[:, None, None]


def _markov_scale(A: np.ndarray, G: np.ndarray, C: np.ndarray) -> float:
    """Largest |C A^k G| over the first n+1 Markov parameters: the output size of a unit w."""
    M, h = C.copy(), 0.0
    for _ in range(A.shape[0] + 1):
        h = max(h, float(np.max(np.abs(M @ G))))
        M = M @ A
    return h


def estimate_noise(ss: StateSpaceMatrices, u: np.ndarray | Sequence[np.ndarray],
                   y: np.ndarray | Sequence[np.ndarray], G: np.ndarray | None = None,
                   n_lags: int | None = None, iterations: int = 2) -> NoiseCovariance:
    """Q_w and R by autocovariance least squares on the innovations of a stable initial filter.

    For a predictor with gain L (Ā = A - L C stable) the innovations' autocovariances are
    linear in the unknown covariances (Odelson et al. 2006, eqs. 9-12)::

        P   = Ā P Āᵀ + G Q_w Gᵀ + L R Lᵀ            (Lyapunov: linear in Q_w, R)
        C_0 = C P Cᵀ + R
        C_j = C Āʲ P Cᵀ - C Āʲ⁻¹ L R,   j ≥ 1

    so the diagonal entries of Q_w and R follow from the sample autocovariances (pooled over
    the records when u, y are lists of records, each filtered from its own estimated x̂₀) by
    non-negative least squares (``scipy.optimize.nnls``). The first filter uses R₀ = var(Δy)/2
    (white measurement noise alone would give exactly this) and Q_w₀ such that a unit w moves
    the output by about √R₀; each further iteration re-designs L from the last estimate.
    Written by hand: no Python package provides ALS. A floor of 1e-8 on the process
    noise (relative, in output terms) keeps the Riccati equation solvable for a model with an
    integrator when the data show no process noise at all; the filter is then an output-error
    simulator that follows the integrator's drift over ~10⁴ samples.

    Parameters
    ----------
    ss : StateSpaceMatrices
        The discrete model.
    u, y : numpy.ndarray or sequence of numpy.ndarray
        One record, or equal-length lists of records (samples × channels).
    G : numpy.ndarray, optional
        n × g: where the process noise enters (default B).
    n_lags : int, optional
        Autocovariance lags used (default min(max(3n, 30), N/20)).
    iterations : int
        Filter designs from the last estimate.

    Returns
    -------
    NoiseCovariance

    Raises
    ------
    AntidError
        For too few samples, mismatched records, or a G that does not reach the output.

    References
    ----------
    B. J. Odelson, M. R. Rajamani, J. B. Rawlings, "A new autocovariance least-squares method
    for estimating noise covariances", Automatica 42 (2006) 303-308.
    """
    from scipy.optimize import nnls  # here, not at import: start-up

    us, ys = _records(u, y)
    A, C = ss.A, ss.C
    n, p = A.shape[0], C.shape[0]
    G = ss.B if G is None else np.asarray(G, dtype=float).reshape(n, -1)
    g = G.shape[1]
    N = max(len(a) for a in ys)
    if N < 20 * (n + 1):
        raise AntidError(f"too few samples to estimate noise covariances: {N} for a {n}-state model "
                         f"(need at least {20 * (n + 1)} in one record)")
    n_lags = n_lags or int(min(max(3 * n, 30), N // 20))
    r = np.maximum(np.mean(np.vstack([np.diff(a, axis=0) for a in ys]) ** 2, axis=0) / 2.0,
                   np.finfo(float).tiny)
    h = _markov_scale(A, G, C)
    if h == 0:
        raise AntidError("the process noise input G does not reach the output (all Markov parameters are 0)")
    q = np.full(g, float(np.mean(r)) / h ** 2)
    q_floor = 1e-8 * float(np.mean(r)) / h ** 2
    for _ in range(iterations):
        kf = SteadyStateKalman.design(ss, G @ np.diag(q + q_floor) @ G.T, np.diag(r))
        L = A @ kf.K
        Abar = A - L @ C
        rho = float(np.max(np.abs(np.linalg.eigvals(Abar))))
        burn = int(np.ceil(np.log(1e-6) / np.log(min(max(rho, 1e-3), 1 - 1e-9))))
        # equal-length records filtered together
        innovations = map_by_length(lambda a, b: kf.filter(a, b, x0="estimate", states=False).innovations, us, ys)
        chat = _pooled_autocov(innovations, n_lags, burn)
        # regressors: one column per unknown (q_1..q_g, r_1..r_p), rows vec(C_j)
        cols = []
        CAj = [C]  # C Āʲ
        while len(CAj) < n_lags:
            CAj.append(CAj[-1] @ Abar)
        for i in range(g + p):
            Rpart = np.zeros((p, p))
            if i < g:
                M = np.outer(G[:, i], G[:, i])
            else:
                Rpart[i - g, i - g] = 1.0
                M = L @ Rpart @ L.T
            with warnings.catch_warnings():
                # Ā of a double integrator's predictor is close to singular in I − Ā⊗Ā: the
                # solution still enters a least-squares design, scaled below; no terminal line
                warnings.simplefilter("ignore", scipy.linalg.LinAlgWarning)
                Pi = scipy.linalg.solve_discrete_lyapunov(Abar, M)
            col = [CAj[0] @ Pi @ C.T + Rpart]
            col += [CAj[j] @ Pi @ C.T - CAj[j - 1] @ L @ Rpart for j in range(1, n_lags)]
            cols.append(np.stack(col).reshape(-1))
        X = np.column_stack(cols)
        # columns differ by many orders of magnitude (state vs output units): scale for nnls
        scale = np.linalg.norm(X, axis=0)
        scale[scale == 0] = 1.0
        theta, _ = nnls(X / scale, chat.reshape(-1))
        theta /= scale
        q, r = theta[:g], np.maximum(theta[g:], np.finfo(float).tiny)
    return NoiseCovariance(G=G, Q_w=np.diag(q + q_floor), R=np.diag(r),
                           method=f"ALS (Odelson-Rajamani-Rawlings), {n_lags} lags, G = "
                                  f"{'B (input-referred disturbance)' if G is ss.B else 'given'}")


def kalman_from_data(ss: StateSpaceMatrices, u: np.ndarray | Sequence[np.ndarray], y: np.ndarray | Sequence[np.ndarray],
                     G: np.ndarray | None = None) -> tuple[SteadyStateKalman, NoiseCovariance]:
    """Estimate the noise covariances on (u, y) (:func:`estimate_noise`) and design the filter.

    Parameters
    ----------
    ss : StateSpaceMatrices
        The discrete model.
    u, y : numpy.ndarray or sequence of numpy.ndarray
        One record, or equal-length lists of records.
    G : numpy.ndarray, optional
        Where the process noise enters (default B).

    Returns
    -------
    kf : SteadyStateKalman
    noise : NoiseCovariance
    """
    noise = estimate_noise(ss, u, y, G)
    return SteadyStateKalman.design(ss, noise.Q, noise.R), noise
