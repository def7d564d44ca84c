"""Modal state space (antenna-model.md 2.23-2.32) and its discretisation (2.33-2.42).

A structure in modal coordinates is ``q'' + 2 Z Omega q' + Omega^2 q = B_m u``,
``y = C_mq q + C_mv q'`` (2.17-2.22). :class:`ModalModel` holds exactly those arrays;
:func:`modal_state_space` puts them in the 2 x 2 block form of 2.23-2.28 with state
``x_i = [omega_i q_i, q_i']`` per flexible mode and ``[q_i, q_i']`` per rigid-body mode (2.32).

Discretisation: the exact zero-order hold is python-control's ``c2d`` (a matrix
exponential); :func:`discretize_closed_form` is the reference's per-mode closed form
(2.37-2.39), written here by hand because no library has it. It is exact for rigid
and undamped modes only: its input matrix neglects damping inside the ZOH integral
and its rotation uses omega_i instead of the damped frequency, so the error grows
with zeta_i and omega_i dt (tests/test_modal.py measures it).
"""
from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from antid.errors import AntidError
from antid.lti import c2d

if TYPE_CHECKING:
    import control


@dataclass
class ModalModel:
    """Second-order modal model (2.16-2.22) with named inputs and outputs.

    Attributes
    ----------
    omega : (n,) natural frequencies, rad/s; exactly 0 for rigid-body modes
    zeta : (n,) modal damping ratios (ignored for rigid-body modes)
    modal_mass : (n,) m_mi = phi_i^T M phi_i
    Bm : (n, n_in) modal input matrix, B_m = M_m^-1 Phi^T B_o (2.19)
    Cmq, Cmv : (n_out, n) modal displacement / velocity output matrices, C_oq Phi, C_ov Phi (2.20)
    """

    omega: np.ndarray
    zeta: np.ndarray
    modal_mass: np.ndarray
    Bm: np.ndarray
    Cmq: np.ndarray
    Cmv: np.ndarray
    inputs: list[str] = field(default_factory=list)
    outputs: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.omega = np.asarray(self.omega, dtype=float).ravel()
        n = self.omega.size
        self.zeta = np.broadcast_to(np.asarray(self.zeta, dtype=float), (n,)).copy()
        self.modal_mass = np.broadcast_to(np.asarray(self.modal_mass, dtype=float), (n,)).copy()
        self.Bm = np.asarray(self.Bm, dtype=float).reshape(n, -1)
        self.Cmq = np.asarray(self.Cmq, dtype=float).reshape(-1, n)
        self.Cmv = np.asarray(self.Cmv, dtype=float).reshape(-1, n)
        if self.Cmq.shape != self.Cmv.shape:
            raise AntidError(f"modal model: C_mq {self.Cmq.shape} and C_mv {self.Cmv.shape} differ")
        if np.any(self.omega < 0) or np.any(self.modal_mass <= 0):
            raise AntidError("modal model: frequencies must be >= 0 and modal masses > 0")
        self.inputs = list(self.inputs) or [f"u{j}" for j in range(self.Bm.shape[1])]
        self.outputs = list(self.outputs) or [f"y{j}" for j in range(self.Cmq.shape[0])]

    @property
    def rigid(self) -> np.ndarray:
        """Boolean mask of the rigid-body modes (omega = 0)."""
        return self.omega == 0.0

    def state_labels(self) -> list[str]:
        return [f"mode{i}_{s}" for i in range(self.omega.size) for s in ("q", "v")]


def modal_state_space(model: ModalModel, name: str | None = None) -> control.StateSpace:
    """Block-diagonal modal state space (2.23-2.28; rigid modes 2.32).

    Flexible mode i, state ``[omega_i q_i, q_i']``::

        A_i = [[0, omega_i], [-omega_i, -2 zeta_i omega_i]],  B_i = [0, b_i]^T,
        C_i = [c_qi / omega_i, c_vi]                                  (2.25-2.27)

    rigid mode, state ``[q_i, q_i']``: ``A_i = [[0, 1], [0, 0]]``, ``C_i = [c_qi, c_vi]`` (2.32).
    """
    import control  # python-control (and matplotlib) only when a model is built

    n = model.omega.size
    A = np.zeros((2 * n, 2 * n))
    B = np.zeros((2 * n, model.Bm.shape[1]))
    C = np.zeros((model.Cmq.shape[0], 2 * n))
    for i, (w, z) in enumerate(zip(model.omega, model.zeta)):
        j = 2 * i
        if w == 0.0:
            A[j, j + 1] = 1.0
            C[:, j] = model.Cmq[:, i]
        else:
            A[j:j + 2, j:j + 2] = [[0.0, w], [-w, -2.0 * z * w]]
            C[:, j] = model.Cmq[:, i] / w
        B[j + 1] = model.Bm[i]
        C[:, j + 1] = model.Cmv[:, i]
    return control.ss(A, B, C, np.zeros((C.shape[0], B.shape[1])), inputs=model.inputs,
                      outputs=model.outputs, states=model.state_labels(), name=name)


def mode_poles(omega: np.ndarray, zeta: np.ndarray) -> np.ndarray:
    """Continuous poles -zeta w +- j w sqrt(1 - zeta^2) (2.29), upper half-plane one per mode."""
    omega, zeta = np.asarray(omega, float), np.asarray(zeta, float)
    return -zeta * omega + 1j * omega * np.sqrt(1.0 - zeta**2)


def discrete_mode_poles(omega: np.ndarray, zeta: np.ndarray, dt: float) -> np.ndarray:
    """The reference's discrete poles e^{-zeta w dt}(cos w dt + j sin w dt) (2.40).

    Approximate: the exact ZOH pole is exp(p dt) with p from 2.29, i.e. the rotation
    runs at the damped frequency w sqrt(1 - zeta^2).
    """
    omega, zeta = np.asarray(omega, float), np.asarray(zeta, float)
    return np.exp(-zeta * omega * dt) * np.exp(1j * omega * dt)


def check_sampling(omega: np.ndarray | Sequence[float], dt: float, *, warn: bool = False) -> None:
    """Nyquist condition dt <= pi / max omega_i (2.41-2.42).

    Raises :class:`AntidError` (or, with ``warn=True``, issues a ``UserWarning``) when the
    sampling interval is too long for the fastest mode.
    """
    if not dt > 0:
        raise AntidError(f"sample time must be > 0 s, got {dt}")
    w_max = float(np.max(omega, initial=0.0))
    if w_max * dt > np.pi:
        msg = (f"sample time {dt:g} s is longer than pi/max(omega) = {np.pi / w_max:g} s "
               f"(mode at {w_max / (2 * np.pi):.3g} Hz, sample rate {1 / dt:g} Hz)")
        if warn:
            warnings.warn(msg, UserWarning, stacklevel=2)
        else:
            raise AntidError(msg)


def discretize(sys: control.StateSpace, dt: float) -> control.StateSpace:
    """Exact zero-order-hold discretisation A_d = e^{A dt}, B_d = int_0^dt e^{A t} B dt (2.33-2.36)
    of a python-control system (:func:`antid.lti.c2d`), its signal names kept."""
    import control  # python-control (and matplotlib) only when a model is built

    return control.ss(*c2d(sys.A, sys.B, sys.C, sys.D, dt), dt, inputs=sys.input_labels, outputs=sys.output_labels,
                      name=sys.name)


def discretize_closed_form(model: ModalModel, dt: float) -> control.StateSpace:
    """Per-mode closed-form discretisation of :func:`modal_state_space` (2.37-2.39).

    Flexible mode, with c = cos w dt, s = sin w dt::

        A_di = e^{-zeta w dt} [[c, s], [-s, c]],   B_di = S_i B_i,
        S_i  = (1/w) [[s, 1 - c], [c - 1, s]],     C_di = C_i

    The summary (antenna-model.md) prints these rotations transposed, which belongs to
    the state ``[-w q, q']``; the signs here match the A_i of 2.25 (the test checks them
    against the matrix exponential). Rigid mode: A_d = [[1, dt], [0, 1]],
    B_d = [dt^2/2, dt]^T b (exact).
    """
    import control  # python-control (and matplotlib) only when a model is built

    check_sampling(model.omega, dt)
    ct = modal_state_space(model)
    A = np.zeros_like(ct.A)
    S = np.zeros_like(ct.A)
    for i, (w, z) in enumerate(zip(model.omega, model.zeta)):
        j = slice(2 * i, 2 * i + 2)
        if w == 0.0:
            A[j, j] = [[1.0, dt], [0.0, 1.0]]
            S[j, j] = [[dt, dt**2 / 2], [0.0, dt]]
        else:
            c, s = np.cos(w * dt), np.sin(w * dt)
            A[j, j] = np.exp(-z * w * dt) * np.array([[c, s], [-s, c]])
            S[j, j] = np.array([[s, 1.0 - c], [c - 1.0, s]]) / w
    return control.ss(A, S @ ct.B, ct.C, ct.D, dt, inputs=model.inputs, outputs=model.outputs,
                      states=model.state_labels())
