"""Linear time-invariant systems: matrices, the zero-order hold, poles, fast simulation.

One place for what every part of antid needs of an LTI model: the state-space matrices
(:class:`StateSpaceMatrices`), the exact ZOH discretisation and its inverse (:func:`c2d`,
:func:`d2c`, antenna-model.md 2.33–2.34), a pole's frequency and damping
(:func:`pole_frequency_damping`, 2.32), and the response of a discrete system to long
records (:func:`simulate_discrete`: the simulator, the Kalman filter — the steady-state
filter is itself an LTI system in (u, y) — and validation).
"""
from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from scipy import linalg

from antid.errors import AntidError, IdentificationError
from antid.lru import CacheInfo, LRUCache
from fieldlogs.progress import Progress


def simulate_discrete(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, u: np.ndarray,
                      x0: np.ndarray | None = None, *, block: int = 64,
                      progress: Progress | None = None) -> np.ndarray:
    r"""Response y (N × p) of x[k+1] = A x[k] + B u[k], y[k] = C x[k] + D u[k] to u (N × m).

    A batch of equal-length records is u of shape (R, N, m) with x0 (R, n) (or (n,), shared):
    y is then (R, N, p), each record from its own x0, all stepped at once (the blocks of a
    held-out split: one pass instead of a call per block).

    ``scipy.signal.dlsim`` and ``control.forced_response`` step the recursion in Python
    (≈ 10 µs a sample), and a modal/diagonal form is ill-conditioned for the clustered,
    nearly defective poles near z = 1 of a loop sampled fast. Instead the recursion is
    *lifted* over chunks of L = ``block`` samples. With x_c the state at the start of
    chunk c and U_c the chunk's stacked inputs,

    .. math::

        Y_c = \mathcal{O} x_c + \mathcal{T} U_c, \qquad
        x_{c+1} = A^L x_c + \mathcal{R} U_c,

    where :math:`\mathcal{O}` stacks C A^j, :math:`\mathcal{T}` is the block-Toeplitz
    matrix of the Markov parameters D, C A^{j-1-i} B and :math:`\mathcal{R}` stacks
    A^{L-1-i} B. All chunks' forced parts are two matrix products over the whole record;
    only the N / L chunk-start states are stepped in Python. Nothing is inverted, so the
    result is as accurate as the direct recursion (1e-11 relative on the 17-state dsn34
    loop) for stable and marginally stable A (poles on |z| = 1, Jordan blocks included).
    Work O(N L m p + N n p), memory O(N (m + p) + L² m p).

    Except where A^L itself cannot be formed: for a strongly non-normal A (a Kalman predictor
    A − KC of a badly scaled model, entries 10⁸) the computed A² may already have a spectral
    radius of 2.4 when A's is 0.99999, and the lifted recursion then diverges where the direct
    one stays on the trajectory. L is halved until the computed A^L's spectral radius is
    within 10⁻⁶ of ρ(A)^L (``_trusted_block``), down to L = 1, the direct recursion.
    """
    A, B, C, D = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C, D))
    u = np.asarray(u, dtype=float)
    batched = u.ndim == 3
    u = u.reshape((len(u), u.shape[1], -1) if batched else (1, len(u), -1))
    (R, N, m), n, p = u.shape, A.shape[0], C.shape[0]
    L, AL, reach, T_t, O_t = _lifted(A, B, C, D, max(1, min(int(block), N)))
    n_chunks = -(-N // L)
    U = np.zeros((R, n_chunks * L, m))
    U[:, :N] = u
    U = U.reshape(R * n_chunks, L * m)
    forced_end = (U @ reach.T).reshape(R, n_chunks, n)
    starts = np.empty((R, n_chunks, n))
    x = np.zeros((R, n)) if x0 is None else np.broadcast_to(np.asarray(x0, dtype=float).reshape(-1, n), (R, n))
    ALt = AL.T
    report = max(1, n_chunks // 50)
    for c in range(n_chunks):
        starts[:, c] = x
        x = x @ ALt + forced_end[:, c]
        if progress is not None and c % report == 0:
            progress(c / n_chunks, "simulating")
    # Output in row blocks: no record-sized temporaries beyond y itself.
    starts = starts.reshape(R * n_chunks, n)
    y = np.empty((R * n_chunks, L * p))
    rows = max(1, (1 << 20) // (L * p))
    for r in range(0, R * n_chunks, rows):
        np.matmul(U[r:r + rows], T_t, out=y[r:r + rows])
        y[r:r + rows] += starts[r:r + rows] @ O_t
    if progress is not None:
        progress(1.0, "simulating")
    y = y.reshape(R, n_chunks * L, p)[:, :N]
    return y if batched else y[0]


LOGM_TOL = 1e-8             # d2c: largest ‖expm(logm M) − M‖ / ‖M‖ accepted
LIFTED_CACHE = 16            # systems whose lifted operators are kept: validation simulates one model on many records
LIFTED_MAX_BYTES = 8 << 20   # and only those whose operators are smaller than this
_LIFTED: LRUCache[tuple] = LRUCache(LIFTED_CACHE)


def lifted_cache_info() -> CacheInfo:
    """Hits and misses of the lifted operators :func:`simulate_discrete` keeps per system and block.

    Each call of :func:`simulate_discrete` looks its operators up once, keyed on the bytes of
    (A, B, C, D) and the block length: a hit reuses them, a miss builds them (and keeps them
    unless larger than ``LIFTED_MAX_BYTES``; the ``LIFTED_CACHE`` most recently used are kept).

    Returns
    -------
    antid.lru.CacheInfo
    """
    return _LIFTED.info()


def _lifted(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, L: int):
    """(L', A^L', reach, 𝒯ᵀ, 𝒪ᵀ) of ``simulate_discrete`` for blocks of L' ≤ L samples
    (``_trusted_block``), computed once per system and L: building them is most of the cost
    of simulating a short record, and the validation of one model runs it on every block."""
    key = (L,) + tuple((M.shape, M.tobytes()) for M in (A, B, C, D))
    hit = _LIFTED.get(key)
    if hit is not None:
        return hit
    m, p = B.shape[1], C.shape[0]
    L, powers = _powers(A, L)
    obs = C @ powers[:L]                                    # (L, p, n): C A^j
    markov = obs @ B                                        # (L, p, m): C A^j B
    # 𝒯[i, :, j, :] = D on the diagonal, C A^{i-j-1} B below it: one gather by lag i − j
    lag = np.subtract.outer(np.arange(L), np.arange(L))
    toeplitz = np.concatenate([D[None], markov[:L - 1]])[np.clip(lag, 0, None)]
    toeplitz[lag < 0] = 0.0
    toeplitz = toeplitz.transpose(0, 2, 1, 3)               # (L, p, L, m)
    reach = np.concatenate(list(powers[L - 1::-1] @ B), axis=1)  # (n, L m): A^{L-1-i} B
    out = (L, powers[L], reach, toeplitz.reshape(L * p, L * m).T, obs.reshape(L * p, A.shape[0]).T)
    if sum(M.nbytes for M in out[1:]) <= LIFTED_MAX_BYTES:
        for M in out[1:]:
            M.flags.writeable = False
        _LIFTED.put(key, out)
    return out


_POWERS: LRUCache[tuple] = LRUCache(LIFTED_CACHE)


def _powers(A: np.ndarray, L: int) -> tuple[int, np.ndarray]:
    """(L', [I, A, …, A^L']) with L' = ``_trusted_block``: kept per A and L apart from the rest
    of the operators, since an output-error fit's finite differences change B, C, D and the
    initial states far more often than A."""
    key = (L, A.shape, A.tobytes())
    hit = _POWERS.get(key)
    if hit is not None:
        return hit
    n = A.shape[0]
    powers = np.empty((L + 1, n, n))
    powers[0] = np.eye(n)
    for j in range(1, L + 1):
        powers[j] = A @ powers[j - 1]
    L = _trusted_block(powers, L)
    out = (L, powers[:L + 1])
    if out[1].nbytes <= LIFTED_MAX_BYTES:
        out[1].flags.writeable = False
        _POWERS.put(key, out)
    return out


def _trusted_block(powers: np.ndarray, L: int, tol: float = 1e-6) -> int:
    """The largest L' ≤ L (halving) whose computed power A^L' (``powers[L']``) has a spectral
    radius within ``tol`` (relative) of ρ(A)^L' (≤ 1 counts as 1): one eigenvalue problem per try."""
    if powers.shape[1] == 0:            # no states: a static gain
        return L
    rho = float(np.max(np.abs(np.linalg.eigvals(powers[1])))) if len(powers) > 1 else 0.0
    while L > 1 and np.max(np.abs(np.linalg.eigvals(powers[L]))) > max(rho ** L, 1.0) * (1 + tol):
        L //= 2
    return L


@dataclass
class StateSpaceMatrices:
    r"""A, B, C, D of a linear model, discrete or continuous.

    .. math::

        x[k+1] = A x[k] + B u[k], \quad y[k] = C x[k] + D u[k]
        \qquad\text{or}\qquad \dot x = A x + B u, \quad y = C x + D u .

    Parameters
    ----------
    A, B, C, D : array_like
        n × n, n × m, p × n and p × m. B and C are reshaped to fit A (a state-less model
        has B 0 × m and C p × 0, m and p those of D).

    Raises
    ------
    AntidError
        When the shapes do not fit together.

    Examples
    --------
    >>> from antid.lti import StateSpaceMatrices
    >>> ss = StateSpaceMatrices([[0.9]], [[1.0]], [[0.1]], [[0.0]])
    >>> round(float(abs(ss.frequency_response([0.0], dt=1.0)[0])), 9)      # DC gain 0.1 / (1 - 0.9)
    1.0
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    def __post_init__(self) -> None:
        self.A = np.atleast_2d(np.asarray(self.A, dtype=float))
        n = self.A.shape[0]
        self.D = np.atleast_2d(np.asarray(self.D, dtype=float))
        self.B = np.asarray(self.B, dtype=float).reshape(n, -1) if n else np.zeros((0, self.D.shape[1]))
        self.C = np.asarray(self.C, dtype=float).reshape(-1, n) if n else np.zeros((self.D.shape[0], 0))
        if self.A.shape != (n, n) or self.D.shape != (self.C.shape[0], self.B.shape[1]):
            raise AntidError(f"state-space matrices do not fit: A {self.A.shape}, B {self.B.shape}, "
                             f"C {self.C.shape}, D {self.D.shape}")

    @property
    def matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, C, D)."""
        return self.A, self.B, self.C, self.D

    def to_dict(self) -> dict[str, list]:
        """``{"A": [[...]], "B": ..., "C": ..., "D": ...}`` as nested lists (the model document's form)."""
        return {k: getattr(self, k).tolist() for k in "ABCD"}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> StateSpaceMatrices:
        """The inverse of :meth:`to_dict`; malformed matrices raise :class:`AntidError`."""
        try:
            return cls(*(np.array(d[k], dtype=float) for k in "ABCD"))
        except (KeyError, TypeError, ValueError) as exc:
            raise AntidError(f"bad state-space matrices: {exc}") from None

    def frequency_response(self, f_hz: np.ndarray, dt: float | None, output: int = 0, input: int = 0
                           ) -> np.ndarray:
        r"""Complex response of one input to one output (by default the first of each).

        The element ``[:, output, input]`` of :meth:`response_matrix`.

        Parameters
        ----------
        f_hz : array_like
            Frequencies (Hz).
        dt : float or None
            Sample time (s); None for a continuous model.
        output, input : int
            The element.

        Returns
        -------
        numpy.ndarray
            Complex response, one value per frequency.
        """
        return self.response_matrix(f_hz, dt, outputs=[output], inputs=[input])[:, 0, 0]

    def response_matrix(self, f_hz: np.ndarray, dt: float | None, *, outputs: Sequence[int] | None = None,
                        inputs: Sequence[int] | None = None) -> np.ndarray:
        r"""Complex response matrix H(f), indexed [frequency, output, input].

        .. math::

            H(\lambda) = C (\lambda I - A)^{-1} B + D, \qquad
            \lambda = j 2\pi f \ (dt \text{ None}) \quad\text{or}\quad e^{j 2\pi f\,dt},

        through the eigenvectors of A, :math:`\sum_i (C v_i)(w_i B)/(\lambda - \lambda_i)`,
        when they are well conditioned (κ(V) ≤ ``EIG_MAX_COND``: relative error ~ κ eps); else
        (a Jordan block such as a double integrator's) solved per frequency with
        ``numpy.linalg.solve`` on the stacked (λI − A).

        Parameters
        ----------
        f_hz : array_like
            Frequencies (Hz).
        dt : float or None
            Sample time (s); None for a continuous model.
        outputs, inputs : sequence of int, optional
            The rows and columns wanted (default all).

        Returns
        -------
        numpy.ndarray
            (len(f_hz), len(outputs), len(inputs)), complex.
        """
        f = np.atleast_1d(np.asarray(f_hz, dtype=float))
        w = 2j * np.pi * f
        lam = w if dt is None else np.exp(w * dt)
        n = self.A.shape[0]
        rows = np.arange(self.C.shape[0]) if outputs is None else np.asarray(outputs, int)
        cols = np.arange(self.B.shape[1]) if inputs is None else np.asarray(inputs, int)
        b, c, d = self.B[:, cols], self.C[rows, :], self.D[np.ix_(rows, cols)]
        if n == 0:
            return np.broadcast_to(d.astype(complex), (len(f),) + d.shape).copy()
        ev, V = np.linalg.eig(self.A)
        if np.linalg.cond(V) <= EIG_MAX_COND:
            cv, wb = c @ V, np.linalg.solve(V, b)
            return np.einsum("fk,ok,ki->foi", 1.0 / (lam[:, None] - ev[None, :]), cv, wb) + d
        M = lam[:, None, None] * np.eye(n) - self.A[None, :, :]
        x = np.linalg.solve(M, np.broadcast_to(b, (len(f),) + b.shape).astype(complex))
        return c[None, :, :] @ x + d


#: :meth:`StateSpaceMatrices.frequency_response`: eigenvector condition up to which the partial
#: fractions are used.
EIG_MAX_COND = 1e6


def c2d(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, dt: float
        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    r"""Zero-order-hold discretisation (antenna-model.md 2.33–2.34).

    .. math::

        \exp\left(\begin{bmatrix} A & B \\ 0 & 0 \end{bmatrix} \Delta t\right)
        = \begin{bmatrix} A_d & B_d \\ 0 & I \end{bmatrix}, \qquad C_d = C, \ D_d = D .

    Parameters
    ----------
    A, B, C, D : array_like
        Continuous model.
    dt : float
        Sample time Δt (s).

    Returns
    -------
    tuple of numpy.ndarray
        (A_d, B_d, C_d, D_d).

    Examples
    --------
    >>> import numpy as np
    >>> from antid.lti import c2d
    >>> Ad, Bd, _, _ = c2d([[-1.0]], [[1.0]], [[1.0]], [[0.0]], 0.1)
    >>> bool(np.isclose(Ad[0, 0], np.exp(-0.1)) and np.isclose(Bd[0, 0], 1 - np.exp(-0.1)))
    True
    """
    A, B, C, D = (np.atleast_2d(np.asarray(M, float)) for M in (A, B, C, D))
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = linalg.expm(M * dt)
    return E[:n, :n], E[:n, n:], C.copy(), D.copy()


def d2c(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, dt: float
        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    r"""Exact inverse of the zero-order hold (2.33–2.34) by the matrix logarithm.

    .. math::

        \frac{1}{\Delta t}\log \begin{bmatrix} A_d & B_d \\ 0 & I \end{bmatrix}
        = \begin{bmatrix} A & B \\ 0 & 0 \end{bmatrix}

    (scipy's ``logm`` of the whole augmented matrix; for a block-diagonal A_d, as the modal
    form's, the logarithm is block by block in exact arithmetic, so the integrator (z = 1)
    and each mode keep their form to rounding).

    Parameters
    ----------
    A, B, C, D : array_like
        Discrete model.
    dt : float
        Its sample time (s).

    Returns
    -------
    tuple of numpy.ndarray
        (A, B, C, D) of the continuous model whose ZOH is the given one.

    Raises
    ------
    IdentificationError
        When a pole lies on the negative real axis (no real logarithm).

    Examples
    --------
    >>> import numpy as np
    >>> from antid.lti import c2d, d2c
    >>> A, B, C, D = [[0.0, 1.0], [-4.0, -0.4]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]]
    >>> Ac, Bc, _, _ = d2c(*c2d(A, B, C, D, 0.01), 0.01)
    >>> bool(np.allclose(Ac, A) and np.allclose(Bc, B))
    True
    """
    A, B, C, D = (np.atleast_2d(np.asarray(M, float)) for M in (A, B, C, D))
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:], M[n:, n:] = A, B, np.eye(m)
    with warnings.catch_warnings():
        # scipy prints "logm result may be inaccurate" above ~1000 eps of its own error
        # estimate (4e-13 on a dsn70 loop); the check below is against the data instead
        warnings.simplefilter("ignore", RuntimeWarning)
        L = linalg.logm(M)
    if linalg.norm(linalg.expm(L) - M) > LOGM_TOL * linalg.norm(M):
        raise IdentificationError("the discrete model has no accurate continuous equivalent (matrix logarithm "
                                  "inexact): a pole too near z = 0 or a defective block")
    if np.max(np.abs(np.imag(L))) > 1e-8 * max(1.0, np.max(np.abs(L))):
        raise IdentificationError("the discrete model has a pole on the negative real axis: no continuous equivalent")
    L = np.real(L) / dt
    return L[:n, :n], L[:n, n:], C.copy(), D.copy()


def continuous_poles(z: np.ndarray, dt: float | None) -> np.ndarray:
    """Poles s = log(z) / Δt of discrete poles z (2.33: z = exp(s Δt)).

    Parameters
    ----------
    z : array_like
        Poles, discrete (``dt`` given) or already continuous (``dt`` None, returned as they are).
    dt : float or None
        Sample time (s).

    Returns
    -------
    numpy.ndarray
        Complex continuous poles.
    """
    z = np.asarray(z, dtype=complex)
    return z if dt is None else np.log(z) / dt


def pole_frequency_damping(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r"""Natural frequency (Hz) and damping ratio of continuous poles (2.32).

    A pole :math:`s = -\zeta\omega \pm j\omega\sqrt{1-\zeta^2}` has
    :math:`f = |s| / 2\pi` and :math:`\zeta = -\mathrm{Re}(s) / |s|`; s = 0 (an
    integrator) gives f = 0, ζ = 0.

    Parameters
    ----------
    s : complex or array_like
        Continuous poles.

    Returns
    -------
    f_hz, zeta : numpy.ndarray or float
        Of the shape of ``s`` (floats for a scalar ``s``).

    Examples
    --------
    >>> import numpy as np
    >>> from antid.lti import pole_frequency_damping
    >>> w, zeta = 2 * np.pi * 3.0, 0.02
    >>> f, z = pole_frequency_damping(complex(-zeta * w, w * np.sqrt(1 - zeta ** 2)))
    >>> round(f, 12), round(z, 12)
    (3.0, 0.02)
    """
    s = np.asarray(s, dtype=complex)
    w = np.abs(s)
    safe = np.where(w > 0, w, 1.0)
    f = w / (2 * np.pi)
    zeta = np.where(w > 0, -s.real / safe, 0.0)
    if s.ndim == 0:
        return float(f), float(zeta)
    return f, zeta


class ModeShape(NamedTuple):
    """One oscillatory mode of a linear system (:func:`mode_shapes`): frequency (Hz), damping ratio,
    complex shape over the outputs (largest entry 1 + 0j) and participation over the inputs."""

    frequency_hz: float
    damping: float
    shape: np.ndarray
    participation: np.ndarray


def mode_shapes(A: np.ndarray, B: np.ndarray, C: np.ndarray, dt: float | None = None) -> list[ModeShape]:
    r"""The oscillatory modes of x' = A x + B u, y = C x (or x[k+1] = A x[k] + B u[k]) with their shapes.

    With A = V Λ V⁻¹ (right eigenvectors v_i, rows w_i of V⁻¹), the transfer matrix is a sum of
    rank-one residues,

    .. math::

        C (\lambda I - A)^{-1} B = \sum_i \frac{R_i}{\lambda - \lambda_i}, \qquad
        R_i = (C v_i)(w_i B) = \phi_i \, \psi_i^{\mathsf T},

    λ = s (continuous) or z (discrete). The shape φ_i = C v_i / c is C v_i scaled so that its
    largest entry is 1 + 0j (c that entry), the participation ψ_i = c (w_i B)ᵀ, so that the
    residue matrix is exactly φ_i ψ_iᵀ: a shape over the outputs, a participation over the
    inputs, as the ``antid.model/2`` document gives them. The eigenvectors of A_d = e^{A Δt} are
    A's, so the shapes of a ZOH discretisation equal the continuous ones; its participations
    are scaled by (e^{λΔt} − 1)/λ (B_d, 2.34). Frequency and damping are those of the
    continuous pole (:func:`continuous_poles`, :func:`pole_frequency_damping`, 2.32).

    One mode per complex-conjugate pair (the pole in the upper half-plane); real poles
    (integrators, overdamped ones) are left out. A repeated oscillatory pole (two modes at
    one frequency) has no rank-one residue: its eigenvectors are reported one by one.

    Parameters
    ----------
    A, B, C : array_like
        n × n, n × m, p × n.
    dt : float, optional
        Sample time (s) of a discrete system; None (default) for a continuous one.

    Returns
    -------
    list of ModeShape
        ``(frequency_hz, damping, shape (p,), participation (m,))`` per mode, by frequency.

    Examples
    --------
    >>> import numpy as np
    >>> from antid.lti import mode_shapes
    >>> # two masses (1 kg) on springs ground-m1-m2 of 1 N/m: modes 0.618 and 1.618 rad/s,
    >>> # shapes (1, 1.618) and (1, -0.618); inputs the forces, outputs the positions
    >>> K = np.array([[2.0, -1.0], [-1.0, 1.0]])
    >>> A = np.block([[np.zeros((2, 2)), np.eye(2)], [-K, np.zeros((2, 2))]])
    >>> B, C = np.vstack([np.zeros((2, 2)), np.eye(2)]), np.hstack([np.eye(2), np.zeros((2, 2))])
    >>> modes = mode_shapes(A, B, C)
    >>> [round(m.frequency_hz * 2 * np.pi, 3) for m in modes]
    [0.618, 1.618]
    >>> np.round(modes[0].shape, 3)
    array([0.618+0.j, 1.   +0.j])
    >>> R = np.outer(modes[1].shape, modes[1].participation)     # the residue at the pole 1.618j
    >>> bool(np.allclose(R, np.outer([1, -0.618], [1, -0.618]) / (1.382 * 2j * 1.618), rtol=1e-3))
    True
    """
    A, B, C = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C))
    if A.shape[0] == 0:
        return []
    ev, V = np.linalg.eig(A)
    upper = np.flatnonzero(ev.imag > 1e-9 * np.maximum(1.0, np.abs(ev)))
    s = continuous_poles(ev[upper], dt)
    W = np.linalg.solve(V, B.astype(complex))[upper]          # w_i B for the modes kept
    CV = C @ V[:, upper]
    f, zeta = pole_frequency_damping(s)
    out = []
    for j in np.argsort(f, kind="stable"):
        k = int(np.argmax(np.abs(CV[:, j])))
        c = CV[k, j]
        shape = CV[:, j] / c
        shape[k] = 1.0                       # exactly 1 + 0j, not its rounding
        out.append(ModeShape(float(f[j]), float(zeta[j]), shape, W[j] * c))
    return out


def transmission_zeros(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray) -> np.ndarray:
    r"""Transmission zeros of the first input to the first output.

    The finite generalised eigenvalues λ of the Rosenbrock system matrix,

    .. math::

        \begin{bmatrix} A & B \\ C & D \end{bmatrix} v
        = \lambda \begin{bmatrix} I & 0 \\ 0 & 0 \end{bmatrix} v ,

    where the response C (λI − A)⁻¹ B + D vanishes (scipy's QZ: no characteristic
    polynomial is formed, so many lightly damped modes stay accurate).

    Parameters
    ----------
    A, B, C, D : array_like
        The model (discrete: zeros in z; continuous: in s).

    Returns
    -------
    numpy.ndarray
        Complex zeros, each conjugate pair in full.

    Examples
    --------
    >>> import numpy as np
    >>> from antid.lti import transmission_zeros
    >>> # (s + 2) / ((s + 1)(s + 3)) in controllable form: one zero at -2
    >>> z = transmission_zeros([[0, 1], [-3, -4]], [[0], [1]], [[2, 1]], [[0]])
    >>> np.round(z.real, 9).tolist()
    [-2.0]
    """
    A, B, C, D = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C, D))
    n = A.shape[0]
    M = np.block([[A, B[:, :1]], [C[:1], D[:1, :1]]])
    N = np.zeros((n + 1, n + 1))
    N[:n, :n] = np.eye(n)
    lam = linalg.eig(M, N, right=False)
    return lam[np.isfinite(lam) & (np.abs(lam) < 1e12)]

