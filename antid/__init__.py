"""antid: identification of antenna and radio-telescope servo axes from field logs.

The public face of the library; everything here is documented with numpy-style
docstrings whose examples run as tests. Names are loaded on first use (as scipy does),
so ``import antid`` costs nothing the caller does not use.

Reading logs
    :func:`read_signals`, :func:`read_metadata`, :class:`Recording` (from ``fieldlogs``)
Analytical models (antenna-model.md, ch. 2)
    :func:`load_antenna`, :class:`AntennaConfig`, :func:`velocity_loop`, :func:`analytical_document`;
    several axes on one structure: :class:`MultiAxisConfig`, :func:`coupled_velocity_loops`
Identification
    :func:`identify`, :func:`identify_logs` (any m inputs × p outputs), :class:`Identification`,
    :class:`MultiIdentification`, :func:`estimate_frf`, :class:`FRF`, :func:`estimate_frf_matrix`, :class:`FRFMatrix`
Validation
    :func:`validate`, :func:`validate_arrays`, :func:`measure_modes`, :class:`ValidationReport`
Model documents (``antid.model/2``; ``/1`` read)
    :class:`ModelDocument`, :class:`Channel`, :class:`Mode`, :class:`Param`, :func:`load_model`,
    :func:`to_statespace`, :func:`from_statespace`
Linear systems
    :class:`StateSpaceMatrices`, :func:`c2d`, :func:`d2c`, :func:`pole_frequency_damping`, :func:`mode_shapes`
Simulated field tests
    :func:`simulate_test`, :func:`write_test`
Errors
    :class:`AntidError`, :class:`IdentificationError`, :class:`FieldLogError`
"""
from __future__ import annotations

from fieldlogs.lazy import lazy_exports

__version__ = "0.1.0"

# public name -> module that defines it
_WHERE = {
    "read_signals": "fieldlogs", "read_metadata": "fieldlogs", "Recording": "fieldlogs",
    "FieldLogError": "fieldlogs",
    "load_antenna": "antid.analytical.antennas", "AntennaConfig": "antid.analytical.antennas",
    "MultiAxisConfig": "antid.analytical.antennas",
    "velocity_loop": "antid.analytical.loop", "analytical_document": "antid.analytical.loop",
    "coupled_velocity_loops": "antid.analytical.axes",
    "identify": "antid.identification.multichannel", "identify_logs": "antid.identification.multichannel",
    "Identification": "antid.identification.pipeline", "measure_modes": "antid.identification.multichannel",
    "MultiIdentification": "antid.identification.multichannel", "FRFMatrix": "antid.validation.frfmatrix",
    "estimate_frf_matrix": "antid.validation.frfmatrix", "Channel": "antid.modeldoc",
    "estimate_frf": "antid.identification.frf", "FRF": "antid.identification.frf",
    "validate": "antid.validation.verdict", "validate_arrays": "antid.validation.verdict",
    "ValidationReport": "antid.validation.verdict",
    "ModelDocument": "antid.modeldoc", "Mode": "antid.modeldoc", "Param": "antid.modeldoc",
    "load_model": "antid.modeldoc", "to_statespace": "antid.modeldoc", "from_statespace": "antid.modeldoc",
    "StateSpaceMatrices": "antid.lti", "c2d": "antid.lti", "d2c": "antid.lti",
    "pole_frequency_damping": "antid.lti", "mode_shapes": "antid.lti",
    "simulate_test": "antid.simulate", "write_test": "antid.simulate",
    "AntidError": "antid.errors", "IdentificationError": "antid.errors",
}

__all__ = sorted(_WHERE)


__getattr__, __dir__ = lazy_exports(globals(), _WHERE)
