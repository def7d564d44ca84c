"""Grey-box fit of the analytical velocity loop's physical parameters to a measured FRF.

The analytical model (:func:`antid.analytical.loop.rate_to_encoder`: drive 2.43-2.47 + modal
structure 2.23-2.32) is a function of named parameters theta: the drive's Table 2.1
entries (``k_g``, ``J_m``, ...), the structure's rigid-body ``inertia`` and, per flexible
mode i = 1, 2, ..., ``mode<i>.frequency_hz``, ``mode<i>.damping``, ``mode<i>.modal_mass``.
For a parameter vector the configuration is rebuilt with ``dataclasses.replace`` and its
rate_cmd -> encoder response evaluated as the measurement sees it: exact zero-order
hold at the log's sample time (2.33-2.36, ``antid.lti.c2d``), then
``C (zI - A_d)^-1 B_d + D`` at z = e^{j 2 pi f dt} on all lines at once
(:meth:`antid.modeldoc.StateSpaceMatrices.frequency_response`).

The fit itself, its 95 % intervals and the identifiability test are
:func:`antid.identification.greybox.fit_log_parameters`: weighted log-magnitude and phase residuals,
weights ``|H| / std(H)`` from the FRF's coherence (Welch) or period-to-period scatter
(multisine), started from the analytical values. A parameter the data cannot determine
is reported ``identifiable=False`` with its analytical value, never invented.
"""
from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from antid.analytical.antennas import AntennaConfig
from antid.analytical.drive import UNITS as DRIVE_UNITS
from antid.analytical.loop import INPUTS as LOOP_INPUTS
from antid.analytical.loop import OUTPUTS as LOOP_OUTPUTS
from antid.analytical.loop import velocity_loop
from antid.errors import IdentificationError
from antid.identification.frf import FRF
from antid.identification.greybox import GreyBoxFit, fit_log_parameters, frf_weight
from antid.lti import c2d
from antid.modeldoc import Param, StateSpaceMatrices

DEFAULT_PARAMETERS = ("k_g", "J_m")
_MODE = re.compile(r"^mode(\d+)\.(frequency_hz|damping|modal_mass)$")
_MODE_UNITS = {"frequency_hz": "Hz", "damping": "1", "modal_mass": "N·m·s²"}


@dataclass
class DriveFit:
    """Result of :func:`fit_drive`.

    Attributes
    ----------
    params : dict of str to Param
        Fitted value, ci95, analytical value, identifiable, unit per name, ready for
        ``ModelDocument.drive``.
    cfg : AntennaConfig
        The configuration with the identifiable parameters at their fitted values.
    fit : GreyBoxFit
        The underlying :class:`antid.identification.greybox.GreyBoxFit` (cost, residual
        variance ``s2``, covariance of the log-parameters ``cov_log`` over ``fit.free``,
        singular values).
    f_hz : numpy.ndarray
        Lines used.
    """

    params: dict[str, Param]
    cfg: AntennaConfig
    fit: GreyBoxFit
    f_hz: np.ndarray

    @property
    def cost(self) -> float:
        """``0.5 sum r^2`` of the fit (:class:`antid.identification.greybox.GreyBoxFit`)."""
        return self.fit.cost

    @property
    def covariance(self) -> np.ndarray:
        """cov(θ) = diag(θ) cov(log θ) diag(θ): the fitted values' covariance over ``fit.free`` (delta method)."""
        v = np.array([self.params[n].value for n in self.fit.free])
        return self.fit.cov_log * np.outer(v, v)


def parameter_values(cfg: AntennaConfig) -> dict[str, float]:
    """Every parameter :func:`fit_drive` can fit, with its value in ``cfg``.

    Parameters
    ----------
    cfg : AntennaConfig
        The analytical configuration.

    Returns
    -------
    dict of str to float
        The drive's Table 2.1 entries and, for a modal structure (no finite-element model),
        ``inertia`` and ``mode<i>.frequency_hz|damping|modal_mass`` for i from 1.
    """
    values = dict(cfg.drive.as_dict())
    if cfg.fe is None:
        values["inertia"] = float(cfg.inertia)
        for i, m in enumerate(cfg.modes, start=1):
            for key in _MODE_UNITS:
                values[f"mode{i}.{key}"] = float(getattr(m, key))
    return values


def unit(name: str) -> str:
    """The unit of a parameter of :func:`parameter_values`.

    Parameters
    ----------
    name : str
        A name of :func:`parameter_values`.

    Returns
    -------
    str
        ``"Hz"``, ``"N·m·s²"``, a Table 2.1 unit, ...
    """
    m = _MODE.match(name)
    if m:
        return _MODE_UNITS[m.group(2)]
    return "N·m·s²" if name == "inertia" else DRIVE_UNITS[name]


def with_parameters(cfg: AntennaConfig, values: Mapping[str, float]) -> AntennaConfig:
    """``cfg`` with the named parameters replaced (``dataclasses.replace``; ``cfg`` is unchanged).

    Parameters
    ----------
    cfg : AntennaConfig
        The configuration.
    values : mapping of str to float
        New values by the names of :func:`parameter_values`.

    Returns
    -------
    AntennaConfig

    Raises
    ------
    IdentificationError
        For a name that is not a parameter.
    """
    drive = {k: v for k, v in values.items() if k in DRIVE_UNITS}
    modes = list(cfg.modes)
    per_mode: dict[int, dict[str, float]] = {}
    changes: dict[str, object] = {}
    for k, v in values.items():
        m = _MODE.match(k)
        if m:
            per_mode.setdefault(int(m.group(1)) - 1, {})[m.group(2)] = float(v)
        elif k == "inertia":
            changes["inertia"] = float(v)
        elif k not in drive:
            raise IdentificationError(f"unknown parameter {k!r}")
    for i, ch in per_mode.items():
        modes[i] = dataclasses.replace(modes[i], **ch)
    if drive:
        changes["drive"] = dataclasses.replace(cfg.drive, **drive)
    if per_mode:
        changes["modes"] = tuple(modes)
    return dataclasses.replace(cfg, **changes)


def loop_response(cfg: AntennaConfig, f_hz: np.ndarray, dt: float, outputs: Sequence[str] | None = None
                  ) -> np.ndarray:
    """G(e^{j2πf dt}) = C (zI − A_d)⁻¹ B_d + D: ``cfg``'s rate_cmd -> encoder response after a ZOH at ``dt``,
    or rate_cmd -> each of ``outputs``.

    Parameters
    ----------
    cfg : AntennaConfig
        The configuration (:func:`antid.analytical.loop.velocity_loop`).
    f_hz : numpy.ndarray
        Frequencies, Hz.
    dt : float
        Sample time, s (exact ZOH, 2.33-2.36).
    outputs : sequence of str, optional
        Names of ``antid.analytical.loop.OUTPUTS`` (``"encoder"``, ``"tachometer"``,
        ``"current"``); None for the encoder alone.

    Returns
    -------
    numpy.ndarray
        Complex response: (F,) for the encoder alone (rad per rad/s), else (F, len(outputs)).
    """
    names = ["encoder"] if outputs is None else list(outputs)
    sys = velocity_loop(cfg)[[LOOP_OUTPUTS.index(o) for o in names], LOOP_INPUTS.index("rate_cmd")]
    H = StateSpaceMatrices(*c2d(sys.A, sys.B, sys.C, sys.D, dt)).response_matrix(f_hz, dt)[:, :, 0]
    return H[:, 0] if outputs is None else H


def loop_output(selector: str) -> str:
    """The velocity-loop output (``antid.analytical.loop.OUTPUTS``) a log's signal records: its
    name's last word (``/az/encoder``, ``az_tachometer``, ``current`` …).

    Parameters
    ----------
    selector : str
        A signal selector or name.

    Returns
    -------
    str
        ``"encoder"``, ``"tachometer"`` or ``"current"``.

    Raises
    ------
    IdentificationError
        When the name ends in none of them.
    """
    word = re.split(r"[/_.\[\]]", selector.strip("/[]"))[-1].lower()
    if word not in LOOP_OUTPUTS:
        raise IdentificationError(f"the drive fit's outputs are the loop's {', '.join(LOOP_OUTPUTS)}: "
                                  f"{selector} names none of them")
    return word


def drive_outputs(selectors: Sequence[str]) -> list[str]:
    """The loop output each of a model's output signals records (:func:`loop_output`); a single
    output whose name says none of them is the encoder, the drive fit's one-output default.

    Parameters
    ----------
    selectors : sequence of str
        The model's output selectors.

    Returns
    -------
    list of str

    Raises
    ------
    IdentificationError
        With several outputs, for one whose name ends in no loop output.
    """
    if len(selectors) == 1:
        try:
            return [loop_output(selectors[0])]
        except IdentificationError:
            return ["encoder"]
    return [loop_output(s) for s in selectors]


def fit_drive(frf: FRF | Sequence[FRF], cfg: AntennaConfig, parameters: Sequence[str] = DEFAULT_PARAMETERS, *,
              outputs: Sequence[str] | None = None, f_range: tuple[float, float] | None = None,
              min_coherence: float = 0.0, progress: Callable[[float, str], None] | None = None) -> DriveFit:
    """Minimise the weighted log-ratio of :func:`loop_response` to ``frf`` over the named parameters of ``cfg``.

    Several measured outputs of one rate command (encoder, tachometer, current) are fitted at
    once: their log-ratio residuals, each weighted by its own FRF's noise, are one least-squares
    problem. A parameter one output cannot see (the tachometer gain ``k_f`` from the encoder)
    another may, and parameters all of them see are pinned by more independent lines.

    Parameters
    ----------
    frf : FRF or sequence of FRF
        Measured rate_cmd -> encoder response (:func:`antid.identification.frf.estimate_frf`),
        or rate_cmd -> each of ``outputs``.
    outputs : sequence of str, optional
        The loop output of each FRF (``antid.analytical.loop.OUTPUTS``); None for one
        encoder FRF.
    cfg : AntennaConfig
        The analytical configuration: the start, and the value kept for any parameter the
        data cannot identify.
    parameters : sequence of str
        Names from :func:`parameter_values` (e.g. ``"k_g"``, ``"J_m"``,
        ``"mode1.frequency_hz"``, ``"mode1.damping"``).
    f_range : (float, float), optional
        Lines used (Hz); default the FRF's excited band.
    min_coherence : float
        Lines with coherence below this are left out.
    progress : callable, optional
        ``(fraction, message)`` callback.

    Returns
    -------
    DriveFit

    Raises
    ------
    IdentificationError
        For unknown parameters or too few lines.
    """
    prior = parameter_values(cfg)
    unknown = [p for p in parameters if p not in prior]
    if unknown:
        raise IdentificationError(f"cannot fit {unknown[0]!r}: not a parameter of {cfg.name} "
                                  f"(drive: {', '.join(cfg.drive.as_dict())}; structure: inertia, "
                                  f"mode<i>.frequency_hz|damping|modal_mass for i = 1..{len(cfg.modes)})")
    frfs = [frf] if isinstance(frf, FRF) else list(frf)
    names = list(outputs) if outputs is not None else ["encoder"] * len(frfs)
    if len(names) != len(frfs) or (outputs is not None and any(o not in LOOP_OUTPUTS for o in names)):
        raise IdentificationError(f"one FRF per output, outputs among {', '.join(LOOP_OUTPUTS)}: "
                                  f"{len(frfs)} FRFs for outputs {names}")
    keeps = []
    for one in frfs:
        lo, hi = f_range if f_range is not None else one.band
        keeps.append((one.f >= lo) & (one.f <= hi) & (one.coherence >= min_coherence) & np.isfinite(one.H))
    n_lines = sum(int(k.sum()) for k in keeps)
    if n_lines <= len(parameters):
        where = f"{lo:g}-{hi:g} Hz" if len(frfs) == 1 else "the FRFs' bands"
        raise IdentificationError(f"only {n_lines} FRF lines in {where} with coherence >= "
                                  f"{min_coherence:g}: too few for {len(parameters)} parameters")
    f = np.unique(np.concatenate([one.f[k] for one, k in zip(frfs, keeps)]))
    at = [np.searchsorted(f, one.f[k]) for one, k in zip(frfs, keeps)]
    H = np.concatenate([one.H[k] for one, k in zip(frfs, keeps)])
    weight = np.concatenate([frf_weight(one.H[k], one.H_std[k]) for one, k in zip(frfs, keeps)])
    dt = 1.0 / frfs[0].fs
    loop_outs = sorted(set(names), key=LOOP_OUTPUTS.index)
    col = [loop_outs.index(o) for o in names]

    def model(theta: Mapping[str, float]) -> np.ndarray:
        G = loop_response(with_parameters(cfg, theta), f, dt, loop_outs)
        return np.concatenate([G[ix, c] for ix, c in zip(at, col)])

    if progress:
        progress(0.0, "drive fit")
    fit = fit_log_parameters(model, H, weight, prior, parameters)
    params = {n: Param(fit.values[n], [float(x) for x in fit.ci95[n]] if fit.ci95[n] else None, prior[n],
                       fit.identifiable[n], unit(n)) for n in parameters}
    fitted = with_parameters(cfg, {n: fit.values[n] for n in fit.free})
    if progress:
        progress(1.0, "drive fit done")
    return DriveFit(params=params, cfg=fitted, fit=fit, f_hz=f)
