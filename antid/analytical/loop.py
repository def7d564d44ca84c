"""The velocity loop: drive + structure (antenna-model.md 2.4-2.5).

The drive's gear torque acts on the structure at the pinion; the structure's pinion
rate feeds back into the gearbox deformation (:mod:`antid.analytical.drive`); the rate command is
the input and the encoder measures the structure angle. Connected with python-control
named signals::

    rate_cmd ─► drive ─ gear_torque ─► structure ─► encoder
                  ▲ ◄──── pinion_rate ─────┘  ▲
                  └─► tachometer, current      wind_torque

The structure's rigid-body angle enters no state equation (the drive only sees rates),
so its column of A is exactly zero: the loop's rate_cmd -> encoder integrator is exact
(pole at s = 0, and z = 1 after a zero-order hold).
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from antid import __version__
from antid.analytical.antennas import AntennaConfig
from antid.analytical.drive import UNITS, drive_system
from antid.analytical.modal import check_sampling, discretize, modal_state_space
from antid.errors import AntidError
from antid.lti import StateSpaceMatrices, pole_frequency_damping
from antid.modeldoc import Channel, Mode, ModelDocument, Param, anti_resonances

INPUTS = ["rate_cmd", "wind_torque"]
OUTPUTS = ["encoder", "tachometer", "current"]

if TYPE_CHECKING:
    import control


def velocity_loop(cfg: AntennaConfig) -> control.StateSpace:
    r"""Continuous velocity loop of ``cfg``: drive and structure connected (2.4-2.5).

    .. math::

        \dot x = A x + B \begin{bmatrix} r \\ w \end{bmatrix}, \qquad
        \begin{bmatrix} \theta_e \\ \omega_t \\ i_a \end{bmatrix}
        = C x + D \begin{bmatrix} r \\ w \end{bmatrix},

    the drive's states (:mod:`antid.analytical.drive`) and the structure's modal ones
    (:func:`antid.analytical.modal.modal_state_space`), joined at the gear torque and the
    pinion rate (module docstring). The rigid-body angle enters no state equation, so the
    loop has an exact pole at s = 0: the rate command's integrator to the encoder.

    Parameters
    ----------
    cfg : AntennaConfig
        The antenna axis.

    Returns
    -------
    control.StateSpace
        Inputs ``["rate_cmd", "wind_torque"]`` (rad/s, N·m); outputs
        ``["encoder", "tachometer", "current"]`` (rad at the axis, motor rate referred to the
        axis in rad/s, armature current in A).

    Examples
    --------
    >>> import numpy as np
    >>> from antid import load_antenna, velocity_loop
    >>> loop = velocity_loop(load_antenna("dsn34"))
    >>> loop.input_labels, loop.output_labels, loop.nstates
    (['rate_cmd', 'wind_torque'], ['encoder', 'tachometer', 'current'], 17)
    >>> poles = loop.poles()
    >>> int(np.sum(poles == 0)), bool(np.all(poles[poles != 0].real < 0))      # one integrator, the rest stable
    (1, True)
    """
    import control  # python-control (and matplotlib) only when a model is built

    structure = modal_state_space(cfg.structure_model(), name="structure")
    return control.interconnect([drive_system(cfg.drive), structure], inputs=INPUTS,
                                outputs=OUTPUTS, name=f"{cfg.name}_{cfg.prefix}_velocity_loop")


def rate_to_encoder(cfg: AntennaConfig) -> control.StateSpace:
    """The SISO part rate_cmd -> encoder of :func:`velocity_loop`."""
    loop = velocity_loop(cfg)
    return loop[OUTPUTS.index("encoder"), INPUTS.index("rate_cmd")]


def oscillatory_modes(poles: np.ndarray, f_max_hz: float = np.inf) -> list[Mode]:
    """Each complex pole pair once (upper half-plane) as a flexible mode below ``f_max_hz``,
    ordered by frequency (:func:`antid.lti.pole_frequency_damping`, 2.32)."""
    p = poles[poles.imag > 1e-9 * np.maximum(1.0, np.abs(poles))]
    f, zeta = pole_frequency_damping(p[np.argsort(np.abs(p))])
    return [Mode(float(fk), float(zk)) for fk, zk in zip(f, zeta) if fk < f_max_hz]


def analytical_document(cfg: AntennaConfig, dt: float | None = None) -> ModelDocument:
    """The analytical rate_cmd -> encoder model of ``cfg`` as an ``antid.model/2`` document.

    The discrete model is the exact ZOH of the continuous one (2.33-2.34). Modes: the
    rigid-body integrator (kind ``rigid``, 0 Hz) and the loop's oscillatory pole pairs below
    the Nyquist frequency, each once (2.32). The drive section holds Table 2.1's parameters
    with their units, each its own analytical value.

    Parameters
    ----------
    cfg : AntennaConfig
        The antenna axis.
    dt : float, optional
        Sample time (s); defaults to ``1 / cfg.sample_rate_hz``.

    Returns
    -------
    ModelDocument
        Kind ``analytical``, signals ``/<ax>/rate_cmd`` (rad/s) -> ``/<ax>/encoder`` (rad).

    Raises
    ------
    AntidError
        When ``dt`` is too long for the structure's modes (2.41).

    Examples
    --------
    >>> from antid import analytical_document, load_antenna
    >>> doc = analytical_document(load_antenna("dsn34"))
    >>> doc.kind, doc.input_selector, doc.output_selector, doc.sample_time_s
    ('analytical', '/az/rate_cmd', '/az/encoder', 0.005)
    >>> [(m.kind, round(m.frequency_hz, 2)) for m in doc.modes[:3]]
    [('rigid', 0.0), ('flexible', 1.49), ('flexible', 2.44)]
    >>> analytical_document(load_antenna("dsn34"), dt=0.2)
    Traceback (most recent call last):
    ...
    antid.errors.AntidError: sample time 0.2 s is longer than pi/max(omega) = 0.129199 s (mode at 3.87 Hz, ...)
    """
    if not isinstance(cfg, AntennaConfig):
        raise AntidError(f"{cfg.source}: {cfg.name} has the axes {', '.join(cfg.axis_names)}: its analytical "
                         f"model is antid.analytical.axes.coupled_document")
    dt = 1.0 / cfg.sample_rate_hz if dt is None else float(dt)
    check_sampling(cfg.structure_model().omega, dt)
    siso = rate_to_encoder(cfg)
    disc = discretize(siso, dt)
    modes = [Mode(0.0, 0.0, kind="rigid")] + oscillatory_modes(siso.poles(), 0.5 / dt)
    drive = {k: Param(v, analytical=v, unit=UNITS[k]) for k, v in cfg.drive.as_dict().items()}
    return ModelDocument(
        kind="analytical",
        antenna=cfg.name,
        axis=cfg.axis,
        inputs=[Channel(f"/{cfg.prefix}/rate_cmd", "rad/s")],
        outputs=[Channel(f"/{cfg.prefix}/encoder", "rad", 1)],
        sample_time_s=dt,
        discrete=StateSpaceMatrices(disc.A, disc.B, disc.C, disc.D),
        continuous=StateSpaceMatrices(siso.A, siso.B, siso.C, siso.D),
        modes=modes,
        zeros=anti_resonances(StateSpaceMatrices(disc.A, disc.B, disc.C, disc.D), dt, 0.4 / dt),
        drive=drive,
        provenance={"method": "analytical velocity loop (drive + modal structure, Gawronski 2008 ch. 2)",
                    "config": cfg.source, "software": f"antid {__version__}"},
    )
