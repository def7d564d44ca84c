"""Fast response of a discrete linear time-invariant system to long input records.

Used by the simulator (plant response), the Kalman filter (the steady-state filter is
itself an LTI system in (u, y)) and validation (simulation fit).
"""
from __future__ import annotations

from collections.abc import Callable

import numpy as np

from antid.lru import LRUCache

Progress = Callable[[float, str], None]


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


LIFTED_CACHE = 16            # systems whose lifted operators are kept: validation simulates one model on many records
LIFTED_MAX_BYTES = 8 << 20   # and only those whose operators are smaller than this
_LIFTED: LRUCache[tuple] = LRUCache(LIFTED_CACHE)


def _lifted(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, L: int):
    """(L', A^L', reach, 𝒯ᵀ, 𝒪ᵀ) of ``simulate_discrete`` for blocks of L' ≤ L samples
    (``_trusted_block``), computed once per system and L: building them is most of the cost
    of simulating a short record, and the validation of one model runs it on every block."""
    key = (L,) + tuple((M.shape, M.tobytes()) for M in (A, B, C, D))
    hit = _LIFTED.get(key)
    if hit is not None:
        return hit
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    powers = np.empty((L + 1, n, n))
    powers[0] = np.eye(n)
    for j in range(1, L + 1):
        powers[j] = A @ powers[j - 1]
    L = _trusted_block(powers, L)
    obs = C @ powers[:L]                                    # (L, p, n): C A^j
    markov = obs @ B                                        # (L, p, m): C A^j B
    toeplitz = np.zeros((L, p, L, m))
    toeplitz[np.arange(L), :, np.arange(L), :] = D
    for lag in range(1, L):
        toeplitz[np.arange(lag, L), :, np.arange(L - lag), :] = markov[lag - 1]
    reach = np.concatenate(list(powers[L - 1::-1] @ B), axis=1)  # (n, L m): A^{L-1-i} B
    out = (L, powers[L], reach, toeplitz.reshape(L * p, L * m).T, obs.reshape(L * p, n).T)
    if sum(M.nbytes for M in out[1:]) <= LIFTED_MAX_BYTES:
        for M in out[1:]:
            M.flags.writeable = False
        _LIFTED.put(key, out)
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
