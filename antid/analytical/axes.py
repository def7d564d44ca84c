"""Coupled velocity loops: the drives of several axes on one structure (antenna-model.md 2.4-2.5, 2.17-2.32).

Each axis has its own drive (:mod:`antid.analytical.drive`, 2.43-2.47) closing its velocity loop
on its own tachometer; the drives act on one structure (:meth:`MultiAxisConfig.structure_model`),
whose flexible modes every axis's pinion and encoder see::

    az_rate_cmd ─► az drive ─ az_gear_torque ─►┐              ┌─► az_encoder
                      ▲ ◄──── az_pinion_rate ──┤  structure   │
    el_rate_cmd ─► el drive ─ el_gear_torque ─►┤ (shared      ├─► el_encoder
                      ▲ ◄──── el_pinion_rate ──┘  modes)      │
                                  az_wind_torque, el_wind_torque

A structural mode with shape values at both axes carries one drive's torque to the other
axis's pinion and encoder: that is the coupling, and the only one (each rigid-body mode is
seen by its own axis only). With one axis this is :func:`antid.analytical.loop.velocity_loop`,
state for state.
"""
from __future__ import annotations

import control

from antid import __version__
from antid.analytical.antennas import AXES, AntennaConfig, AxisParams, MultiAxisConfig, signal_name
from antid.analytical.drive import drive_system
from antid.analytical.loop import INPUTS, OUTPUTS
from antid.analytical.modal import check_sampling, discretize, modal_state_space
from antid.lti import StateSpaceMatrices
from antid.modeldoc import Channel, Mode, ModelDocument, anti_resonances, shaped_modes


def _axis_drive(axis: AxisParams) -> control.StateSpace:
    """The drive of ``axis`` (2.43-2.47) with its signals named for that axis (``az_gear_torque``, ...)."""
    d = drive_system(axis.drive)
    name = signal_name(axis.axis, "")
    return control.ss(d.A, d.B, d.C, d.D, inputs=[name + s for s in d.input_labels],
                      outputs=[name + s for s in d.output_labels], states=[name + s for s in d.state_labels],
                      name=name + "drive")


def coupled_velocity_loops(cfg: MultiAxisConfig | AntennaConfig) -> control.StateSpace:
    r"""Continuous velocity loops of all of ``cfg``'s axes on their shared structure (2.4-2.5).

    .. math::

        \dot x = A x + B \begin{bmatrix} r \\ w \end{bmatrix}, \qquad
        \begin{bmatrix} \theta_{e,a} \\ \omega_{t,a} \\ i_a \end{bmatrix}_{a = az, el}
        = C x + D \begin{bmatrix} r \\ w \end{bmatrix},

    x the drives' states (each axis's, :mod:`antid.analytical.drive`) and the structure's
    modal ones (:func:`antid.analytical.modal.modal_state_space`, 2.23-2.32), r the rate
    commands and w the wind torques of the axes. Each drive is joined to the structure at its
    own gear torque and pinion rate (module docstring); the structure's rigid-body angles
    enter no state equation, so the loops have exact poles at s = 0, one per axis.

    Parameters
    ----------
    cfg : MultiAxisConfig or AntennaConfig
        The antenna's axes (one axis: an :class:`AntennaConfig` or a one-axis config).

    Returns
    -------
    control.StateSpace
        Inputs ``<ax>_rate_cmd`` of every axis, then ``<ax>_wind_torque`` (rad/s, N·m);
        outputs per axis ``<ax>_encoder``, ``<ax>_tachometer``, ``<ax>_current`` (as
        :func:`antid.analytical.loop.velocity_loop`'s); ``<ax>`` is ``az`` / ``el``, axes in
        the config's order (azimuth first).

    Examples
    --------
    >>> import numpy as np
    >>> from antid import coupled_velocity_loops, load_antenna, velocity_loop
    >>> loops = coupled_velocity_loops(load_antenna("dsn34-2axis"))
    >>> loops.input_labels
    ['az_rate_cmd', 'el_rate_cmd', 'az_wind_torque', 'el_wind_torque']
    >>> loops.output_labels
    ['az_encoder', 'az_tachometer', 'az_current', 'el_encoder', 'el_tachometer', 'el_current']
    >>> poles = loops.poles()
    >>> int(np.sum(poles == 0)), bool(np.all(poles[poles != 0].real < 0))   # an integrator per axis
    (2, True)
    >>> one = coupled_velocity_loops(load_antenna("dsn34"))                  # one axis: today's loop
    >>> bool(np.allclose(one(3j), velocity_loop(load_antenna("dsn34"))(3j), rtol=1e-12))
    True
    """
    if isinstance(cfg, AntennaConfig):
        cfg = MultiAxisConfig.from_single(cfg)
    names = cfg.axis_names
    structure = modal_state_space(cfg.structure_model(), name="structure")
    rate_cmd, wind = INPUTS
    inputs = [signal_name(a, rate_cmd) for a in names] + [signal_name(a, wind) for a in names]
    outputs = [signal_name(a, y) for a in names for y in OUTPUTS]
    return control.interconnect([*(_axis_drive(a) for a in cfg.axes), structure], inputs=inputs,
                                outputs=outputs, name=f"{cfg.name}_velocity_loops")


def coupled_document(cfg: MultiAxisConfig, dt: float | None = None) -> ModelDocument:
    """The analytical rate commands → encoders model of every axis of ``cfg`` as an m × m
    ``antid.model/2`` document.

    The discrete model is the exact ZOH of :func:`coupled_velocity_loops`' rate_cmd → encoder
    block (2.33-2.34). Modes: the rigid body (each encoder integrates its own rate command) and
    the loops' oscillatory pole pairs below the Nyquist frequency (2.32) with their shapes over
    the encoders and participations over the commands (:func:`antid.lti.mode_shapes`): what an
    identified model's shapes are compared with (MAC).

    Parameters
    ----------
    cfg : MultiAxisConfig
        The antenna.
    dt : float, optional
        Sample time (s); defaults to ``1 / cfg.sample_rate_hz``.

    Returns
    -------
    ModelDocument
        Kind ``analytical``; inputs ``/<ax>/rate_cmd`` (rad/s), outputs ``/<ax>/encoder`` (rad),
        one integrator each.

    Raises
    ------
    AntidError
        When ``dt`` is too long for the structure's modes (2.41).

    Examples
    --------
    >>> from antid import load_antenna
    >>> from antid.analytical.axes import coupled_document
    >>> doc = coupled_document(load_antenna("dsn34-2axis"))
    >>> doc.shape, doc.selectors("inputs"), sum(m.kind == "rigid" for m in doc.modes)
    ((2, 2), ['/az/rate_cmd', '/el/rate_cmd'], 1)
    >>> m = next(m for m in doc.modes if abs(m.frequency_hz - 4.06) < 0.01)   # seen by both encoders
    >>> round(abs(m.shape[1]), 2)
    0.39
    """
    dt = 1.0 / cfg.sample_rate_hz if dt is None else float(dt)
    check_sampling(cfg.structure_model().omega, dt)
    loops = coupled_velocity_loops(cfg)
    prefixes = [AXES[a] for a in cfg.axis_names]
    ins = [loops.input_labels.index(f"{p}_rate_cmd") for p in prefixes]
    outs = [loops.output_labels.index(f"{p}_encoder") for p in prefixes]
    sub = loops[outs, ins]
    disc = discretize(sub, dt)
    modes = [Mode(0.0, 0.0, kind="rigid")] + shaped_modes(sub.A, sub.B, sub.C, 0.5 / dt)
    ss = StateSpaceMatrices(disc.A, disc.B, disc.C, disc.D)
    zeros = anti_resonances(ss, dt, 0.4 / dt)
    return ModelDocument(
        kind="analytical", antenna=cfg.name, axis=",".join(cfg.axis_names),
        inputs=[Channel(f"/{p}/rate_cmd", "rad/s") for p in prefixes],
        outputs=[Channel(f"/{p}/encoder", "rad", 1) for p in prefixes],
        sample_time_s=dt, discrete=ss, continuous=StateSpaceMatrices(sub.A, sub.B, sub.C, sub.D),
        modes=modes, zeros=zeros,
        provenance={"method": "analytical coupled velocity loops (drives + shared modal structure, "
                              "Gawronski 2008 ch. 2)", "config": cfg.source, "software": f"antid {__version__}"})
