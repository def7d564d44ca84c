"""Validation of a model (analytical or identified) against a field log: metrics and verdict.

The data are split into a training part (only the Kalman filter's noise covariances are
estimated on it, :func:`antid.validation.kalman.estimate_noise`, on its first NOISE_MAX_SAMPLES samples)
and a held-out validation part on which every metric is computed:

- ``fit_percent``: simulation fit, NRMSE as MATLAB ``compare``,
  ``100 (1 - ‖y - ŷ‖ / ‖y - mean(y)‖)``, with ŷ the model's response to u + d plus c, where
  the initial state x0, a constant input offset d and an output offset c are fitted together
  by one linear least-squares solve over each whole validation record
  (:func:`simulate_compare`, :func:`antid.validation.kalman.estimate_initial_conditions`). MATLAB
  ``compare`` fits x0 only (``InitialCondition``); d and c stand in for what its users remove
  beforehand with ``detrend`` or the data's ``InputOffset``: a drive's current offset makes a
  t² drift through a double integrator that no initial state follows (two-mass bench:
  about −1.2·10⁵ % with x0 alone, −233 % with the offsets), and c is the encoder's zero.
- ``rate_fit_percent``: the same fit on Δ^k y, Δ^k ŷ with k the model's integrators (poles
  within ``INTEGRATOR_TOL`` of z = 1, :func:`count_integrators`) — free of the integrators'
  drift, it weights the modes' band as the FRF does; for k = 0 it is the fit of y itself.
- ``band_fit_percent``: the fit after y and ŷ are both band-passed to the measured FRF's
  excited band (:func:`band_fit`): what the model explains where the test excited it, without
  the drift of the unexcited low frequencies.
- ``prediction_fit_percent``: NRMSE of the Kalman filter's one-step prediction ŷ[k|k-1].
  At servo rates (200 Hz) an encoder hardly moves in one step, so this is near 100 % for any
  sensible model; it is reported for comparison with MATLAB, not judged.
- innovation whiteness: normalised autocorrelation r_ee(τ), τ = 1..M (M = 25, as MATLAB
  ``resid``), its ±1.96/√N band and the Ljung–Box statistic Q = N(N+2) Σ r_ee(τ)²/(N-τ),
  p = P(χ²_M > Q) (``scipy.special.chdtrc``).
- input–innovation cross-correlation r_ue(τ), τ = -M..M, with the ±2.58/√N (99 %) band of
  ``resid``; the test statistic uses τ = 0..M (a model error shows at τ ≥ 0) and the input's
  own autocorrelation Toeplitz matrix R_uu, as lags are correlated when u is coloured
  (Söderström & Stoica, *System Identification*, 1989, §11.2):
  N r_ueᵀ R_uu⁻¹ r_ue ~ χ²_{M+1} for innovations white and independent of u.
- normalised innovation squared NIS = eᵀ S⁻¹ e (mean ≈ p for a consistent filter), with the
  two-sided χ²_{Np} test of N·mean(NIS).
- measured FRF (``antid.identification.frf.estimate_frf``, H1, Welch) against the model's FRF, per band
  (default 0.1–1, 1–3, 3–6, 6–15 Hz, clipped to the excited band): the coherence-weighted RMS
  error in dB, the measured FRF's own 1σ in dB from its coherence, and a test of whether the
  difference exceeds what the noise explains — see :func:`band_errors`.
- per mode, model against measured frequency and damping with its 95 % CI: the measured
  modes are those ``antid.identification.pipeline.identify`` finds on the whole of the validation tool's
  data (the second log if one is given; :func:`measure_modes`; the identification's frequencies are within 0.1 % where a
  local rational fit of the FRF was 6 % off on a ζ = 0.08 mode), paired with the model's
  by nearest frequency (:func:`pair_modes`); modes left without a partner are listed as
  unmatched. If identification fails on the data the report says so and compares no modes.

Verdict (``consistent``, exit status 0 of ``antid validate``; else 1): every excited band
passes, where a band fails when its misfit is both significant (band p-value below
``Thresholds.band_p``, 1e-3) and larger than ``Thresholds.band_tol_db`` (1 dB). The band
test is relative to the measured FRF's own uncertainty, so it scales with the noise: with
good SNR a mode moved by 5 % fails it, with poor SNR nothing the data cannot resolve does;
and it holds whatever the colour of the disturbance. The time-domain tests do not decide:
whiteness and NIS judge the Kalman filter's *noise model* (input-referred disturbance +
white measurement noise; the wind torque of a real test enters elsewhere) as much as the
plant model, and the χ² statistic of the input–innovation cross-correlation assumes white
innovations, so with coloured ones (any mis-specified noise model) it rejects true models
too (measured on simulated dsn34 logs: p < 1e-3 for the true model). The report says so
next to those numbers (:attr:`ValidationReport.notes`): on a wind-driven log the Ljung–Box
p is 0 for every model, because the wind is coloured and the filter's disturbance is white.

A model of m inputs and p outputs (records u: N × m, y: N × p) is validated the same way,
channel by channel where the metric is a channel's: the Kalman filter runs on all outputs
at once (ALS estimates Q_w and a diagonal p × p R, the NIS is tested against χ²_p), the
fits, the Ljung–Box test and the cross-correlation tests are per output (and per input),
with Hosking's multivariate portmanteau test (:func:`hosking`) as the joint whiteness
test; the FRF is the p × m H1 = S_yu S_uu⁻¹ of :mod:`antid.validation.frfmatrix` (inputs
excited together are separated), and each element (o, i) is judged as a SISO FRF is, with
its partial coherence in place of the coherence — the one whose null law (Beta(1, n_d − m))
and error formula carry over (that module's docstring). An element whose input the data do
not excite is not judged; the verdict takes every judged band of every element, and a
failed check names its element (``frf /el/encoder <- /az/rate_cmd 2.1-3.5 Hz``). Paired
modes with shapes over the outputs get their MAC (:func:`mac`).

antenna-model.md has no validation equations; the numbers above cite the literature.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.fft
import scipy.linalg
import scipy.ndimage
import scipy.special

from antid.errors import AntidError
from antid.identification.frf import FRF, estimate_frf, excited_lines
from antid.identification.subspace import first_samples
from antid.lti import StateSpaceMatrices, c2d, simulate_discrete
from antid.modeldoc import Mode, ModelDocument
from antid.records import Records, auto_split_mode, lagged_products, map_by_length, split_records
from antid.validation.frfmatrix import estimate_frf_matrix
from antid.validation.kalman import estimate_initial_conditions, kalman_from_data
from fieldlogs.progress import Progress

#: Verdicts (design.md "Verdicts"), and the exit status ``antid validate`` gives each.
CONSISTENT, NOT_CONSISTENT, INCONCLUSIVE = "consistent", "not consistent", "inconclusive"
EXIT_STATUS = {CONSISTENT: 0, NOT_CONSISTENT: 1, INCONCLUSIVE: 4}
#: Excited and coherent lines a band needs to be judged.
MIN_BAND_LINES = 5
#: Independent (non-overlapping) windows the misfit test needs: its coherence is Beta(1, n_d − 1),
#: and with fewer it cannot tell a misfit from noise (``band_errors``).
MIN_TEST_WINDOWS = 4
#: A mode's own band reaches this factor below and above it (half way to a neighbour at most).
MODE_BAND_RATIO = 1.3
#: Modes closer than this ratio share one band.
MODE_MERGE_RATIO = 1.1
#: A band without modes spans at most this ratio (a decade).
MAX_BAND_RATIO = 10.0
#: Lags of the correlation tests (MATLAB ``resid``'s default).
N_LAGS = 25
#: Modes more damped than this (the drive's pole pairs) are not compared: no peak to resolve.
MAX_COMPARED_DAMPING = 0.2
#: A model mode and a measured one further apart than this (relative) are different modes.
MAX_PAIR_DISTANCE = 0.2
#: Level below which an informational test (whiteness, cross-correlation, NIS) is reported failed.
INFO_P = 1e-3
#: A pole within this of z = 1 is an integrator (as antid.identification.modalform.RIGID_TOL).
INTEGRATOR_TOL = 1e-6
#: Order of the Butterworth band-pass of the excited-band fit (applied forward and backward).
BAND_FILTER_ORDER = 4
#: Training samples the noise covariances are estimated on (the first ones): two variances
#: from ~20 000 samples of innovation autocovariance are within ~1 %; the rest only costs filtering.
NOISE_MAX_SAMPLES = 20_000


@dataclass(frozen=True)
class Thresholds:
    """What the verdict requires (module docstring)."""

    band_p: float = 1e-3
    band_tol_db: float = 1.0


@dataclass
class BandError:
    """FRF misfit in one frequency band of the validation data."""

    f_lo: float
    f_hi: float
    n_lines: int          # excited, coherent lines tested
    error_db: float       # coherence-weighted RMS of 20 log10 |H_model / H_measured| (NaN: not judged)
    sigma_db: float       # the measured FRF's own 1σ in dB (coherence-based), RMS over the band
    p_value: float        # P(misfit at least this large | model right) (NaN: not judged)
    passed: bool          # judged and passed
    judged: bool = True   # enough excited, coherent lines (MIN_BAND_LINES)
    modes_hz: list[float] = field(default_factory=list)   # model and measured modes the band holds

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass
class MeasuredModes:
    """The flexible modes identified on the validation data, or why there are none.

    A mode's ``shape`` (over the outputs, ``Mode.shape``), where given, is compared with the
    model's by :func:`mac`.
    """

    modes: list[Mode]     # with ci95 from the identification
    source: str           # what was identified, or the identification's error message
    ok: bool


@dataclass
class ModeComparison:
    """One model mode and the measured mode paired with it (either side None: unmatched).

    With both shapes over two or more outputs, ``mac`` is their modal assurance criterion
    (:func:`mac`); a one-output shape is a scalar and says nothing (MAC 1), so it is not kept.
    """

    model_hz: float | None
    model_damping: float | None
    measured_hz: float | None
    measured_damping: float | None
    measured_ci95: dict[str, list[float]] | None = None   # "frequency_hz", "damping"
    model_shape: tuple[complex, ...] | None = None         # over the outputs (two or more)
    measured_shape: tuple[complex, ...] | None = None

    @property
    def frequency_error_percent(self) -> float | None:
        if self.model_hz is None or self.measured_hz is None:
            return None
        return 100 * (self.model_hz / self.measured_hz - 1)

    @property
    def mac(self) -> float | None:
        """MAC of the model's and the measured shape (None without both)."""
        if self.model_shape is None or self.measured_shape is None:
            return None
        return mac(self.model_shape, self.measured_shape)

    def to_dict(self) -> dict[str, Any]:
        d = {k: v for k, v in self.__dict__.items() if k not in ("model_shape", "measured_shape")}
        d["frequency_error_percent"] = self.frequency_error_percent
        for name in ("model_shape", "measured_shape"):
            v = getattr(self, name)
            if v is not None:
                d[name] = {"re": [float(x.real) for x in v], "im": [float(x.imag) for x in v]}
        if self.mac is not None:
            d["mac"] = self.mac
        return d


@dataclass
class OutputMetrics:
    """The time-domain metrics of one output of a model with several channels (``ValidationReport``'s).

    Attributes
    ----------
    name : str
        The output's selector.
    fit_percent, rate_fit_percent, band_fit_percent, prediction_fit_percent : float
        As ``ValidationReport``, of this output.
    integrators : int
        k of its rate fit Δ^k y: the channel's ``integrators``, else the model's.
    innovation_whiteness_p : float
        Ljung–Box p of this output's innovations.
    input_innovation_xcorr_p, input_innovation_xcorr_max : list of float
        Per input, the cross-correlation test of this output's innovations.
    """

    name: str
    fit_percent: float
    rate_fit_percent: float
    band_fit_percent: float
    integrators: int
    prediction_fit_percent: float
    innovation_whiteness_p: float
    input_innovation_xcorr_p: list[float]
    input_innovation_xcorr_max: list[float]

    def to_dict(self) -> dict[str, Any]:
        return {"output": self.name, **{k: v for k, v in self.__dict__.items() if k != "name"}}


@dataclass
class ElementResult:
    """The FRF misfit of one element (output ← input) of a model with several channels.

    Attributes
    ----------
    output, input : int
        The element's indices.
    name : str
        ``"<output> <- <input>"`` by selector.
    bands : list of BandError
        As ``ValidationReport.bands``, of this element.
    excited : (float, float) or None
        The band its input excites (Hz); None when the input is not excited.
    reason : str
        Why no band is judged ("" when one is).
    """

    output: int
    input: int
    name: str
    bands: list[BandError]
    excited: tuple[float, float] | None
    reason: str = ""

    @property
    def judged(self) -> bool:
        return any(b.judged for b in self.bands)

    def to_dict(self) -> dict[str, Any]:
        return {"element": self.name, "output": self.output, "input": self.input, "judged": self.judged,
                "reason": self.reason, "excited_band_hz": list(self.excited) if self.excited else None,
                "frf_bands": [b.to_dict() for b in self.bands]}


@dataclass
class ValidationReport:
    """The metrics of a model on held-out data and the verdict (module docstring).

    ``consistent`` is the verdict: every excited FRF band passes, a band failing when its
    misfit is both significant (p below ``thresholds.band_p``) and larger than
    ``thresholds.band_tol_db``. The time-domain tests (whiteness, cross-correlation, NIS)
    are reported, not judged; ``notes`` says why when they fail.

    Attributes
    ----------
    fit_percent : float
        Simulation fit, 100 (1 - ‖y - ŷ‖ / ‖y - mean(y)‖), x0 and the offsets fitted.
    rate_fit_percent : float
        The same fit of Δ^k y, Δ^k ŷ, k = ``integrators`` (k = 0: ``fit_percent``).
    band_fit_percent : float
        The fit of y, ŷ band-passed to the excited band.
    integrators : int
        Model poles within ``INTEGRATOR_TOL`` of z = 1.
    offsets : dict of str to list of float
        ``"input"``, ``"output"``: the fitted offsets d, c, one per validation record.
    prediction_fit_percent : float
        Fit of the Kalman filter's one-step prediction (for comparison with MATLAB, not judged).
    innovation_whiteness_p : float
        Ljung–Box p-value of the innovations over ``N_LAGS`` lags.
    input_innovation_xcorr_p : float
        p-value of the input–innovation cross-correlation χ² test.
    input_innovation_xcorr_max : float
        max |r_ue(τ)| √N over τ = -M..M (99 % band: 2.58).
    nis_mean, nis_p : float
        Mean normalised innovation squared, and the two-sided χ² consistency p-value.
    bands : list of BandError
        FRF misfit per excited band.
    modes : list of ModeComparison
        Model modes paired with measured ones (empty without measured modes).
    modes_source : str
        Where the measured modes come from, or why there are none.
    notes : list of str
        Informational tests that failed and why they do not decide; bands left unjudged.
    split : str
        What validated: the split of the data, or the second log.
    noise : dict
        The Kalman filter's noise covariances and how they were estimated.
    n_validation : int
        Validation samples.
    thresholds : Thresholds
        What the verdict required.
    checks : dict of str to bool
        Each band's pass, by name (``"frf 1-3 Hz"``).
    consistent : bool
        The verdict.
    outputs : list of OutputMetrics
        With several inputs or outputs: each output's time-domain metrics (empty for SISO).
    elements : list of ElementResult
        With several inputs or outputs: each element's FRF bands (empty for SISO).
    frf, frf_model, autocorr, xcorr, series
        Arrays for the plots (not in :meth:`to_dict`): the measured FRF and the model's on
        its lines, r_ee(τ) for τ = 0..M, r_ue(τ) for τ = -M..M, and t, y, y_sim, innovation
        of the longest validation record.

    With several inputs or outputs the top-level numbers sum the channels up — the fits are
    the means over the outputs, ``innovation_whiteness_p`` is Hosking's joint test of all of
    them (:func:`hosking`), the cross-correlation p the smallest over the (output, input)
    pairs times their number (Bonferroni), the NIS against χ²_p; ``bands`` is empty (each
    element has its own, in ``elements``; the verdict takes them all), ``frf`` and
    ``frf_model`` are the first judged element's, ``autocorr`` and ``xcorr`` the first
    output's (and input's), and ``series`` holds samples × channels.

    Examples
    --------
    >>> from antid import analytical_document, load_antenna, simulate_test, validate_arrays
    >>> cfg = load_antenna("dsn34")
    >>> test = simulate_test(cfg, duration_s=60.0, seed=1)
    >>> u, y = test.signals["rate_cmd"], test.signals["encoder"]
    >>> report = validate_arrays(analytical_document(cfg), [(u[:6000], y[:6000])], [(u[6000:], y[6000:])], 200.0)
    >>> report.verdict, report.integrators, all(report.checks.values()) and len(report.checks) > 1
    ('consistent', 1, True)
    >>> section = report.to_dict()                     # the model document's ``validation``
    >>> section["consistent"], section["n_validation_samples"]
    (True, 6000)
    >>> print(report.table().splitlines()[-1])
    verdict: CONSISTENT
    """

    fit_percent: float
    rate_fit_percent: float               # fit of Δ^k y, k = integrators (k = 0: = fit_percent)
    band_fit_percent: float               # fit of y, ŷ band-passed to the excited band
    integrators: int                      # model poles within INTEGRATOR_TOL of z = 1
    offsets: dict[str, list[float]]       # "input", "output": fitted offsets d, c, one per validation record
    prediction_fit_percent: float
    innovation_whiteness_p: float
    input_innovation_xcorr_p: float
    input_innovation_xcorr_max: float     # max |r_ue(τ)| √N over τ = -M..M (99 % band: 2.58)
    nis_mean: float
    nis_p: float                          # two-sided χ² consistency of the NIS
    bands: list[BandError]
    modes: list[ModeComparison]
    modes_source: str                     # where the measured modes come from (or why none)
    notes: list[str]                      # informational tests that failed, and why they do not decide
    split: str
    noise: dict[str, Any]
    n_validation: int
    thresholds: Thresholds
    checks: dict[str, bool]
    consistent: bool
    verdict: str = CONSISTENT             # CONSISTENT, NOT_CONSISTENT or INCONCLUSIVE
    excited: tuple[float, float] = (0.0, 0.0)   # the band the validation data excite (excited_band), Hz
    unjudged_modes: list[float] = field(default_factory=list)   # lightly damped model modes no judged band holds
    # arrays for the plots (not in to_dict)
    frf: FRF | None = None
    frf_model: np.ndarray | None = None
    autocorr: np.ndarray | None = None    # r_ee(τ), τ = 0..M
    xcorr: np.ndarray | None = None       # r_ue(τ), τ = -M..M
    series: dict[str, np.ndarray] = field(default_factory=dict)  # t, y, y_sim, innovation of one record
    outputs: list[OutputMetrics] = field(default_factory=list)    # several channels: per output
    elements: list[ElementResult] = field(default_factory=list)   # several channels: per element

    def to_dict(self) -> dict[str, Any]:
        """The model document's ``validation`` section (``outputs`` and ``elements`` with several channels)."""
        d = {
            "fit_percent": self.fit_percent,
            "rate_fit_percent": self.rate_fit_percent,
            "band_fit_percent": self.band_fit_percent,
            "integrators": self.integrators,
            "offsets": {k: list(v) for k, v in self.offsets.items()},
            "prediction_fit_percent": self.prediction_fit_percent,
            "innovation_whiteness_p": self.innovation_whiteness_p,
            "input_innovation_xcorr_p": self.input_innovation_xcorr_p,
            "input_innovation_xcorr_max": self.input_innovation_xcorr_max,
            "nis_mean": self.nis_mean,
            "nis_p": self.nis_p,
            "lags": N_LAGS,
            "frf_bands": [b.to_dict() for b in self.bands],
            "modes": [m.to_dict() for m in self.modes],
            "modes_source": self.modes_source,
            "notes": list(self.notes),
            "split": self.split,
            "n_validation_samples": self.n_validation,
            "noise": self.noise,
            "thresholds": dict(self.thresholds.__dict__),
            "checks": dict(self.checks),
            "consistent": self.consistent,
            "verdict": self.verdict,
            "excited_band_hz": list(self.excited),
            "unjudged_modes_hz": list(self.unjudged_modes),
        }
        if self.outputs or self.elements:
            d["outputs"] = [o.to_dict() for o in self.outputs]
            d["elements"] = [e.to_dict() for e in self.elements]
        return d

    def table(self) -> str:
        """Plain-text summary: metrics, FRF error per band, modes, verdict."""
        lines = [f"validation data: {self.split} ({self.n_validation} samples)",
                 f"  simulation fit        {self.fit_percent:8.2f} %   (x0, input and output offsets estimated)",
                 f"  {_rate_label(self.integrators):<21} {self.rate_fit_percent:8.2f} %   "
                 f"({self.integrators} integrator{'' if self.integrators == 1 else 's'})",
                 f"  excited-band fit      {self.band_fit_percent:8.2f} %   (y, ŷ band-passed"
                 + f" to {self.excited[0]:.3g}-{self.excited[1]:.3g} Hz)",
                 f"  1-step prediction fit {self.prediction_fit_percent:8.2f} %",
                 f"  innovation whiteness  {_p_text(self.innovation_whiteness_p)}  "
                 + (f"(Hosking, all outputs, {N_LAGS} lags)" if self.outputs else f"(Ljung-Box, {N_LAGS} lags)"),
                 f"  input-innovation xcorr {_p_text(self.input_innovation_xcorr_p)}  "
                 + ("(smallest pair's, Bonferroni) " if self.outputs else "")
                 + f"(max |r|·√N = {self.input_innovation_xcorr_max:.2f}, 99 % band 2.58)",
                 f"  NIS mean              {self.nis_mean:8.3f}   (χ² {_p_text(self.nis_p)})"]
        lines += [f"  note: {n}" for n in self.notes]
        if self.outputs:
            lines += ["", "per output              fit %  rate fit %  band fit %  1-step %  whiteness p  xcorr p"]
            lines += [f"  {o.name:<20} {o.fit_percent:7.2f}  {o.rate_fit_percent:10.2f}  {o.band_fit_percent:10.2f}"
                      f"  {o.prediction_fit_percent:8.2f}  {o.innovation_whiteness_p:11.3g}"
                      f"  {np.nanmin(o.input_innovation_xcorr_p):7.3g}" for o in self.outputs]
        if self.elements:
            for e in self.elements:
                lines += ["", f"FRF error per band of {e.name}", " " * 24 + "lines  error dB  1σ dB   p        ok"]
                lines += _band_rows(e.bands) if e.bands else [f"  not judged: {e.reason}"]
        else:
            lines += ["", "FRF error per band      lines  error dB  1σ dB   p        ok"]
            lines += _band_rows(self.bands)
        lines += ["", f"modes: measured = {self.modes_source}"]
        if self.modes:
            shapes = any(m.mac is not None for m in self.modes)
            lines.append("mode  model Hz  measured Hz [95 % CI]      error %  model ζ  measured ζ [95 % CI]"
                         + ("      MAC" if shapes else ""))
            for i, m in enumerate(self.modes, 1):
                ci = m.measured_ci95 or {}
                cf, cz = ci.get("frequency_hz"), ci.get("damping")
                lines.append(f"  {i:2d}  {_num(m.model_hz, 8, 3)}  {_num(m.measured_hz, 11, 3)} "
                             f"{f'[{cf[0]:.3f}, {cf[1]:.3f}]' if cf else '':<14}"
                             f"{_num(m.frequency_error_percent, 7, 2)}  {_num(m.model_damping, 7, 4)}  "
                             f"{_num(m.measured_damping, 10, 4)} {f'[{cz[0]:.4f}, {cz[1]:.4f}]' if cz else ''}"
                             + (f"  {_num(m.mac, 7, 3)}" if shapes else "")
                             + ("   (unmatched)" if m.model_hz is None or m.measured_hz is None else ""))
        lines += ["", "verdict: " + self.verdict_text()]
        return "\n".join(lines)

    def verdict_text(self) -> str:
        """The verdict in words, with what decided it."""
        if self.verdict == NOT_CONSISTENT:
            return "NOT consistent (" + ", ".join(k for k, ok in self.checks.items() if not ok) + ")"
        if self.verdict == INCONCLUSIVE:
            if not self.checks:
                return "INCONCLUSIVE (no band has enough excited, coherent lines to judge the model)"
            return ("INCONCLUSIVE (the judged bands agree, but the log has no evidence at the model's mode(s) "
                    + ", ".join(f"{f:.3g}" for f in self.unjudged_modes) + " Hz)")
        return "CONSISTENT"


def _band_rows(bands: Sequence[BandError]) -> list[str]:
    """The table's rows of FRF bands."""
    lines = []
    for b in bands:
        where = f"  {_hz(b.f_lo)}-{_hz(b.f_hi)} Hz".ljust(22)
        if not b.judged:
            lines.append(f"{where}  {b.n_lines:5d}  not judged: fewer than {MIN_BAND_LINES} excited, coherent lines"
                         + _modes_text(b.modes_hz))
            continue
        lines.append(f"{where}  {b.n_lines:5d}  {b.error_db:8.2f}  {b.sigma_db:6.2f}"
                     f"  {b.p_value:8.2g}  {'yes' if b.passed else 'NO'}" + _modes_text(b.modes_hz))
    return lines


def _hz(f: float) -> str:
    return f"{f:.3g}"


def _modes_text(modes_hz: Sequence[float]) -> str:
    return ("   modes " + ", ".join(f"{f:.3g}" for f in modes_hz)) if modes_hz else ""


def _rate_label(k: int) -> str:
    return "output fit" if k == 0 else "rate (Δy) fit" if k == 1 else f"rate (Δ^{k} y) fit"


def _p_text(p: float) -> str:
    return "p < 1e-300" if p == 0 else f"p = {p:.3g}"   # chdtrc underflows to exactly 0


def _num(x: float | None, width: int, digits: int) -> str:
    return f"{'-':>{width}}" if x is None else f"{x:{width}.{digits}f}"


# --- metrics: pure functions on arrays -------------------------------------------------

def nrmse_fit(y: Sequence[np.ndarray], yhat: Sequence[np.ndarray]) -> float:
    """MATLAB ``compare`` fit, 100 (1 - ‖y - ŷ‖ / ‖y - mean(y)‖), pooled over records (each its own mean)."""
    num = sum(float(np.sum((a - b) ** 2)) for a, b in zip(y, yhat))
    den = sum(float(np.sum((a - np.mean(a)) ** 2)) for a in y)
    return 100.0 * (1.0 - np.sqrt(num / den)) if den > 0 else float("nan")


def count_integrators(A: np.ndarray, tol: float = INTEGRATOR_TOL) -> int:
    """Number of eigenvalues of A within ``tol`` of z = 1 (a k-fold integrator's Jordan block
    perturbs them by ~eps^(1/k), 1.5e-8 for k = 2)."""
    return int(np.sum(np.abs(np.linalg.eigvals(A) - 1) < tol))


def simulate_compare(ss: StateSpaceMatrices, u: np.ndarray, y: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Simulated output ŷ = model(u + d; x0) + c of one record, x0, d and c fitted together by
    least squares on the whole record (:func:`antid.validation.kalman.estimate_initial_conditions` with
    offsets; module docstring). Returns (ŷ, input offset d (m), output offset c (p)); ŷ has
    the shape of ``y``. Equal-length records at once: u and y of shape (records, samples,
    channels); d and c then have a leading records axis.
    """
    u2 = u.reshape(u.shape if u.ndim == 3 else (len(u), -1))
    ic = estimate_initial_conditions(ss.A, ss.B, ss.C, ss.D, u2, y, offsets=True, max_samples=u2.shape[-2])
    yhat = (simulate_discrete(ss.A, ss.B, ss.C, ss.D, u2 + ic.input_offset[..., None, :], ic.x0)
            + ic.output_offset[..., None, :])
    return yhat.reshape(np.shape(y)), ic.input_offset, ic.output_offset


def band_fit(y: Sequence[np.ndarray], yhat: Sequence[np.ndarray], fs: float, band: tuple[float, float]) -> float:
    """:func:`nrmse_fit` of y and ŷ both band-passed to ``band`` (Hz), per record (:func:`band_pass`)."""
    filtered = band_pass(list(y) + list(yhat), fs, band)
    return nrmse_fit(filtered[:len(y)], filtered[len(y):])


def band_gain(f: np.ndarray, fs: float, band: tuple[float, float]) -> np.ndarray:
    """|H(e^{j2πf/fs})|² of the Butterworth band-pass of order ``BAND_FILTER_ORDER`` (``scipy.signal.butter``).

    With Ω = tan(πf/fs) (the bilinear transform's warping), Ω₀² = Ω_lo Ω_hi and B = Ω_hi − Ω_lo::

        |H|² = 1 / (1 + ((Ω² − Ω₀²) / (B Ω))^(2 N))

    and the high-pass 1 / (1 + (Ω_lo/Ω)^(2 N)) where ``band`` reaches the Nyquist frequency.
    Run forward and backward, the filter's gain is this squared magnitude and its phase zero.
    """
    lo, hi = band
    with np.errstate(divide="ignore"):
        w = np.tan(np.pi * np.minimum(np.asarray(f, float), fs / 2 * (1 - 1e-12)) / fs)
        if hi < 0.99 * fs / 2:
            wl, wh = np.tan(np.pi * lo / fs), np.tan(np.pi * hi / fs)
            r = (w ** 2 - wl * wh) / ((wh - wl) * w)
        else:
            r = np.tan(np.pi * lo / fs) / w
    return 1.0 / (1.0 + r ** (2 * BAND_FILTER_ORDER))


def band_pass(xs: Sequence[np.ndarray], fs: float, band: tuple[float, float]) -> list[np.ndarray]:
    """Each record filtered by :func:`band_gain` applied forward and backward (zero phase).

    ``scipy.signal.sosfiltfilt`` of the same filter, by FFT: each record is extended at both
    ends by its odd reflection about the end sample (filtfilt's padding: value and slope
    continue, so a drift does not step), by 3 fs / f_lo samples — the time the filter's
    slowest pole takes to decay 1000-fold, so the ends do not wrap round — and zero beyond.
    Its s^(2·order) zeros at DC remove a polynomial drift (an integrator's) of lower degree.
    Records of one length go through in one batch.
    """
    def run(x: np.ndarray) -> np.ndarray:
        n = x.shape[-1]
        pad = int(min(n - 1, np.ceil(3 * fs / band[0])))
        ext = np.concatenate([2 * x[..., :1] - x[..., pad:0:-1], x,
                              2 * x[..., -1:] - x[..., -2:-pad - 2:-1]], axis=-1)
        nfft = scipy.fft.next_fast_len(ext.shape[-1] + pad, real=True)
        X = scipy.fft.rfft(ext, nfft, axis=-1) * band_gain(np.fft.rfftfreq(nfft, 1 / fs), fs, band)
        return scipy.fft.irfft(X, nfft, axis=-1)[..., pad:pad + n]

    return map_by_length(run, xs)


def _xcov(a: Sequence[np.ndarray], b: Sequence[np.ndarray], lags: np.ndarray) -> np.ndarray:
    """Σ a[k] b[k+τ] / N per lag, records pooled, means removed per record (``records.lagged_products``)."""
    lags = np.asarray(lags)
    M = int(np.max(np.abs(lags)))
    S = lagged_products([(y - y.mean())[:, None] for y in b], [(x - x.mean())[:, None] for x in a], M)
    return S[M + lags, 0, 0] / sum(len(x) for x in a)


def autocorrelation(e: Sequence[np.ndarray], n_lags: int = N_LAGS) -> np.ndarray:
    """Normalised autocorrelation r(τ) = c(τ)/c(0), τ = 0..n_lags."""
    c = _xcov(e, e, np.arange(n_lags + 1))
    return c / c[0]


def ljung_box(e: Sequence[np.ndarray], n_lags: int = N_LAGS) -> float:
    """Ljung–Box p-value of the whiteness of e (records pooled)."""
    return _ljung_box_p(autocorrelation(e, n_lags), sum(len(x) for x in e))


def _ljung_box_p(r: np.ndarray, N: int) -> float:
    """Ljung–Box p-value from the autocorrelation r(τ), τ = 0..n_lags, of N samples."""
    n_lags = len(r) - 1
    Q = N * (N + 2) * np.sum(r[1:] ** 2 / (N - np.arange(1, n_lags + 1)))
    return float(scipy.special.chdtrc(n_lags, Q))


def hosking(e: Sequence[np.ndarray], n_lags: int = N_LAGS) -> float:
    """Hosking's multivariate portmanteau test of the whiteness of p-channel e (records pooled).

    With Ĉ_τ = Σ_k e[k+τ] e[k]ᵀ / N (means removed per record) and N samples in all::

        Q = N² Σ_{τ=1..M} tr(Ĉ_τᵀ Ĉ_0⁻¹ Ĉ_τ Ĉ_0⁻¹) / (N − τ)  ~  χ²_{p² M}

    for white e (Hosking 1980, the multivariate Ljung–Box; for p = 1 it is Ljung–Box's
    statistic times N / (N + 2)). It sees what the channels' own tests cannot: innovations
    white one by one but correlated across channels at a lag.

    Parameters
    ----------
    e : sequence of numpy.ndarray
        Records, samples × p (1-D: one channel).
    n_lags : int
        M.

    Returns
    -------
    float
        p-value.

    References
    ----------
    J. R. M. Hosking, "The multivariate portmanteau statistic", J. Amer. Statist. Assoc. 75
    (1980) 602-608.

    Examples
    --------
    Two white channels, the second the first delayed by 3 samples plus as much noise: each
    alone is white, together they are not.

    >>> import numpy as np
    >>> from antid.validation.verdict import hosking, ljung_box
    >>> w = np.random.default_rng(0).standard_normal((2, 5003))
    >>> e = np.column_stack([w[0, 3:], w[0, :-3] + w[1, 3:]])
    >>> bool(ljung_box([e[:, 0]]) > 0.01), bool(ljung_box([e[:, 1]]) > 0.01), bool(hosking([e]) < 1e-10)
    (True, True, True)
    """
    es = [np.asarray(x, dtype=float).reshape(len(x), -1) for x in e]
    N, p = sum(len(x) for x in es), es[0].shape[1]
    centred = [x - x.mean(axis=0) for x in es]
    C = lagged_products(centred, centred, n_lags)[n_lags:] / N       # Ĉ_τ, τ = 0..M
    C0inv = np.linalg.inv(C[0])
    tau = np.arange(1, n_lags + 1)
    terms = np.einsum("tji,jk,tkl,li->t", C[1:], C0inv, C[1:], C0inv)
    Q = N ** 2 * float(np.sum(terms / (N - tau)))
    return float(scipy.special.chdtrc(p * p * n_lags, Q))


def mac(a: Sequence[complex], b: Sequence[complex]) -> float:
    """Modal assurance criterion MAC = |aᴴb|² / (aᴴa · bᴴb) of two complex mode shapes.

    1 for shapes equal up to a complex factor, 0 for orthogonal ones (Allemang & Brown 1982).

    Parameters
    ----------
    a, b : sequence of complex
        Shapes over the same outputs.

    Returns
    -------
    float
        0..1 (NaN when a shape is zero).

    Examples
    --------
    >>> from antid.validation.verdict import mac
    >>> mac([1, -0.8j], [2j, 1.6]), mac([1, 0], [0, 1]), round(mac([1, 1], [1, 0]), 3)
    (1.0, 0.0, 0.5)
    """
    a, b = np.asarray(a, dtype=complex), np.asarray(b, dtype=complex)
    if a.shape != b.shape:
        raise AntidError(f"mode shapes over different outputs: {a.size} and {b.size} entries")
    den = float(np.real(np.vdot(a, a)) * np.real(np.vdot(b, b)))
    return float(abs(np.vdot(a, b)) ** 2 / den) if den > 0 else float("nan")


def cross_correlation_test(u: Sequence[np.ndarray], e: Sequence[np.ndarray], n_lags: int = N_LAGS
                           ) -> tuple[np.ndarray, float]:
    """r_ue(τ) for τ = -M..M, and the p-value of N r_ueᵀ R_uu⁻¹ r_ue ~ χ²_{M+1} over τ = 0..M."""
    N = sum(len(x) for x in e)
    lags = np.arange(-n_lags, n_lags + 1)
    cu = _xcov(u, u, np.arange(n_lags + 1))
    ce = _xcov(e, e, np.array([0]))[0]
    r = _xcov(u, e, lags) / np.sqrt(cu[0] * ce)
    Ruu = scipy.linalg.toeplitz(cu / cu[0])
    rp = r[n_lags:]
    stat = N * rp @ np.linalg.lstsq(Ruu, rp, rcond=1e-10)[0]
    return r, float(scipy.special.chdtrc(n_lags + 1, stat))


def nis_test(nis: np.ndarray, p: int) -> tuple[float, float]:
    """Mean NIS and the two-sided p-value of Σ NIS ~ χ²_{N p}."""
    total, dof = float(np.sum(nis)), len(nis) * p
    return total / len(nis), float(2 * min(scipy.special.chdtr(dof, total), scipy.special.chdtrc(dof, total)))


def excited_band(frf: FRF, floor_db: float = 20.0) -> tuple[float, float]:
    """The band the data excite: from the first to the last line within ``floor_db`` of the
    input's peak level (``antid.identification.frf.excited_lines``: the line and its neighbours).

    The peak level is the largest value of a 3-line running median of S_uu (a single-line
    spike set aside), not a percentile of all lines: an excitation that fills a few percent
    of the spectrum (0.05–0.3 Hz at 200 Hz) would put any percentile on the unexcited floor
    and call everything within ``floor_db`` of that floor excited, and the verdict would
    judge noise.

    Parameters
    ----------
    frf : FRF
        The measured FRF (its ``f`` and ``Suu``).
    floor_db : float
        How far below the peak a line still counts as excited.

    Returns
    -------
    (float, float)
        Hz.

    Examples
    --------
    >>> import numpy as np, scipy.signal
    >>> from antid import estimate_frf
    >>> from antid.validation.verdict import excited_band
    >>> rng = np.random.default_rng(0)
    >>> u = scipy.signal.sosfilt(scipy.signal.butter(4, [0.05, 0.3], "bandpass", fs=200.0, output="sos"),
    ...                          rng.standard_normal(48_000))
    >>> lo, hi = excited_band(estimate_frf(u, u + 0.01 * rng.standard_normal(48_000), 200.0))
    >>> bool(lo < 0.1 and hi < 1.0)
    True
    """
    S = frf.Suu
    level = float(np.max(scipy.ndimage.median_filter(S, size=3, mode="nearest"))) if len(S) >= 3 else float(np.max(S))
    on = np.flatnonzero(excited_lines(S, level, floor_db))
    return float(frf.f[on[0]]), float(frf.f[on[-1]])


def choose_bands(excited: tuple[float, float], modes_hz: Sequence[float]) -> list[tuple[float, float]]:
    """Bands (Hz) that cover the excited band and give every mode a band of its own.

    Modes within ``MODE_MERGE_RATIO`` of each other share a band; a mode's band reaches
    ``MODE_BAND_RATIO`` below and above it, or half way (geometrically) to the next mode's;
    what lies between is cut into bands of at most ``MAX_BAND_RATIO``. A misfit of a lightly
    damped mode is then judged over its own resonance, not diluted over a wide band.

    Parameters
    ----------
    excited : (float, float)
        The excited band of the validation data (Hz).
    modes_hz : sequence of float
        Frequencies of the model's and the measured modes (those outside ``excited`` are ignored).

    Returns
    -------
    list of (float, float)
        Contiguous bands from ``excited[0]`` to ``excited[1]``.

    Examples
    --------
    >>> from antid.validation.verdict import choose_bands
    >>> [(round(a, 2), round(b, 2)) for a, b in choose_bands((0.1, 20.0), [2.0, 2.1, 8.0])]
    [(0.1, 0.39), (0.39, 1.54), (1.54, 2.73), (2.73, 6.15), (6.15, 10.4), (10.4, 20.0)]
    """
    lo, hi = float(excited[0]), float(excited[1])
    groups: list[list[float]] = []
    for f in sorted(x for x in modes_hz if lo < x < hi):
        if groups and f / groups[-1][-1] < MODE_MERGE_RATIO:
            groups[-1].append(f)
        else:
            groups.append([f])
    spans = []
    for k, g in enumerate(groups):
        below = np.sqrt(groups[k - 1][-1] * g[0]) if k else lo
        above = np.sqrt(g[-1] * groups[k + 1][0]) if k + 1 < len(groups) else hi
        spans.append((max(g[0] / MODE_BAND_RATIO, below, lo), min(g[-1] * MODE_BAND_RATIO, above, hi)))
    edges = [lo]
    for a, b in spans:
        edges += _decades(edges[-1], a) + [b]
    edges += _decades(edges[-1], hi)
    return [(float(a), float(b)) for a, b in zip(edges, edges[1:]) if b > a * 1.0001]


def _decades(a: float, b: float) -> list[float]:
    """Edges cutting (a, b] into equal log-spaced parts of at most MAX_BAND_RATIO, b included."""
    if b <= a * 1.0001:
        return []
    n = int(np.ceil(np.log(b / a) / np.log(MAX_BAND_RATIO) - 1e-9))
    return [float(a * (b / a) ** (k / n)) for k in range(1, n + 1)]


def band_errors(measured: FRF, residual: FRF, H_model: np.ndarray, bands: Sequence[tuple[float, float]],
                thresholds: Thresholds, modes_hz: Sequence[float] = (),
                excited: tuple[float, float] | None = None) -> list[BandError]:
    """FRF error per band, judged against the measured output's noise.

    Parameters
    ----------
    measured : FRF
        u -> y of the validation data.
    residual : FRF
        u -> r of the simulation residual r = y − ŷ on the same lines, estimated with
        non-overlapping windows so that its n_d window averages are independent.
    H_model : numpy.ndarray
        The model's response on ``measured.f`` as the estimator sees it: the FRF of the
        simulated output with the same windows (leakage included), or the exact response.
    bands : sequence of (float, float)
        Bands (Hz), clipped to the excited band.
    thresholds : Thresholds
        ``band_p`` and ``band_tol_db``.
    modes_hz : sequence of float
        Modes to name in the bands that hold them.
    excited : (float, float), optional
        The excited band (:func:`excited_band`, the default).

    Returns
    -------
    list of BandError
        One per band that overlaps the excited band, a band with fewer than
        ``MIN_BAND_LINES`` excited, coherent lines merged with its thinner neighbour (the
        record's resolution, not the band, then sets what can be judged); ``judged`` False
        when all of them together have fewer, or the residual has fewer than
        ``MIN_TEST_WINDOWS`` windows (a record too short for the test).

    Notes
    -----
    The lines of a band are those whose input is excited (within ``excited``) and whose
    measured coherence is significant (above 1 − 0.05^{1/(n_avg−1)}, the 95 % point of γ̂²
    for uncorrelated signals, Bendat & Piersol 9.71): where the data say something about the
    response; a band needs ``MIN_BAND_LINES`` of them to be judged, and its dB error is
    taken over them. The test takes every other excited line of the band (adjacent Hann
    lines are correlated), coherent or not: selecting by γ̂² would condition on the noise.

    Whatever part of the simulation residual r the input explains is the model error as the
    estimator sees it (window leakage included, so a true model is not failed for the
    estimator's own bias near a sharp resonance), and under "model right" r is independent
    of u: its estimated coherence with u is then Beta(1, n_d − 1) distributed on each line
    (Bendat & Piersol 9.3), i.e. −2 (n_d − 1) ln(1 − γ²) ~ χ²₂; summed over the band's test
    lines, χ²_{2M}: the band's p-value (:func:`_misfit_p`). The dB numbers are descriptive
    and carry the materiality limit: coherence-weighted RMS of 20 log10 |H_model/H|, and the
    measured FRF's 1σ in dB, 20 log10(e)·√((1 − γ²)/(2 n_avg γ²)). A band fails when its
    misfit is significant (p < ``band_p``) and larger than ``band_tol_db``.

    For an element of a model with m inputs, ``measured`` and ``residual`` are the element's
    (:meth:`antid.validation.frfmatrix.FRFMatrix.element`): partial coherences, whose null
    law Beta(1, n_d − m) is that of an ordinary coherence of n_d − m + 1 windows, the
    ``n_averages`` they carry — so every formula above holds as written.
    """
    f, coh = measured.f, measured.coherence
    lo, hi = excited_band(measured) if excited is None else excited
    thr = 1 - 0.05 ** (1 / max(measured.n_averages - 1, 1))
    good = coh > thr

    def lines(a: float, b: float) -> np.ndarray:
        return np.flatnonzero((f >= a) & (f <= b) & good)

    spans = [(max(b_lo, lo), min(b_hi, hi)) for b_lo, b_hi in bands]
    spans = _merge_thin([(a, b) for a, b in spans if a < b], lambda a, b: lines(a, b).size)
    out = []
    for a, b in spans:
        held = [m for m in modes_hz if a <= m <= b]
        sel = lines(a, b)
        if sel.size < MIN_BAND_LINES or residual.n_averages < MIN_TEST_WINDOWS:
            out.append(BandError(a, b, int(sel.size), float("nan"), float("nan"), float("nan"), False, False, held))
            continue
        w = coh[sel]
        err = 20 * np.log10(np.abs(H_model[sel]) / np.abs(measured.H[sel]))
        error_db = float(np.sqrt(np.sum(w * err ** 2) / np.sum(w)))
        sigma_db = float(np.sqrt(np.mean((20 / np.log(10) * measured.H_std[sel] / np.abs(measured.H[sel])) ** 2)))
        # every excited line, not only the coherent ones: choosing lines by γ̂² picks those where
        # the noise happens to correlate with u, and biases the test; every other one, as adjacent
        # Hann lines are correlated
        ind = np.flatnonzero((f >= a) & (f <= b))[::2]
        p = _misfit_p(residual, f[ind])
        out.append(BandError(a, b, int(sel.size), error_db, sigma_db, p,
                             bool(p >= thresholds.band_p or error_db <= thresholds.band_tol_db), True, held))
    return out


def _misfit_p(residual: FRF, f: np.ndarray) -> float:
    """P(misfit at least this large | model right) from the residual's coherence with u on lines ``f``:
    under "model right" r is independent of u and its estimated coherence is Beta(1, n_d − 1) on
    each line (Bendat & Piersol 9.3), −2 (n_d − 1) ln(1 − γ²) ~ χ²₂; summed over the M lines, χ²_{2M}."""
    g2 = np.clip(np.interp(f, residual.f, residual.coherence), 0, 1 - 1e-15)
    stat = float(np.sum(-2 * (residual.n_averages - 1) * np.log1p(-g2)))
    return float(scipy.special.chdtrc(2 * f.size, stat))


def _merge_thin(spans: list[tuple[float, float]], count) -> list[tuple[float, float]]:
    """Adjacent bands merged, the thinnest first with its thinner neighbour, until every band
    has MIN_BAND_LINES lines (``count(a, b)``) or one is left. Bands given apart (a gap
    between them) stay apart."""
    spans = list(spans)
    while len(spans) > 1:
        counts = [count(a, b) for a, b in spans]
        i = int(np.argmin(counts))
        if counts[i] >= MIN_BAND_LINES:
            break
        nbrs = [j for j in (i - 1, i + 1) if 0 <= j < len(spans)
                and abs(spans[max(i, j)][0] - spans[min(i, j)][1]) <= 1e-9 * spans[max(i, j)][0]]
        if not nbrs:
            break
        j = min(nbrs, key=lambda k: counts[k])
        a, b = min(i, j), max(i, j)
        spans[a:b + 1] = [(spans[a][0], spans[b][1])]
    return spans


def decide(bands: Sequence[BandError], model_modes: Sequence[Mode]) -> tuple[str, list[float]]:
    """The verdict from the judged bands, and the lightly damped model modes they do not hold.

    Not consistent when a judged band fails; else inconclusive when no band is judged or a
    lightly damped model mode (flexible, ζ < ``MAX_COMPARED_DAMPING``) lies in no judged band
    (the log has no evidence there); else consistent.

    Parameters
    ----------
    bands : sequence of BandError
        From :func:`band_errors`.
    model_modes : sequence of Mode
        The model's modes.

    Returns
    -------
    verdict : str
        ``CONSISTENT``, ``NOT_CONSISTENT`` or ``INCONCLUSIVE``.
    unjudged : list of float
        Frequencies (Hz) of the model's lightly damped modes outside every judged band.
    """
    judged = [b for b in bands if b.judged]
    light = [m.frequency_hz for m in model_modes if m.kind == "flexible" and m.damping < MAX_COMPARED_DAMPING]
    unjudged = [f for f in light if not any(b.f_lo <= f <= b.f_hi for b in judged)]
    if any(not b.passed for b in judged):
        return NOT_CONSISTENT, unjudged
    if not judged or unjudged:
        return INCONCLUSIVE, unjudged
    return CONSISTENT, unjudged


def informational_notes(whiteness_p: float, xcorr_p: float, nis_p: float, p: int = 1) -> list[str]:
    """Plain words for the time-domain tests that fail (module docstring: they do not decide);
    ``p`` outputs."""
    notes = []
    if whiteness_p < INFO_P:
        notes.append("innovations coloured: the output's disturbance is not white, as the Kalman filter's "
                     "noise model assumes — informational, not part of the verdict")
    if xcorr_p < INFO_P:
        notes.append("input-innovation cross-correlation significant; its χ² assumes white innovations — "
                     "informational, not part of the verdict")
    if nis_p < INFO_P:
        notes.append(f"NIS inconsistent with χ²{_subscript(p)}: the noise model's covariances do not match the data — "
                     "informational, not part of the verdict")
    return notes


def _subscript(n: int) -> str:
    return str(n).translate(str.maketrans("0123456789", "₀₁₂₃₄₅₆₇₈₉"))


def comparable(modes: Sequence[Mode], band: tuple[float, float]) -> list[Mode]:
    """Flexible modes in ``band`` (Hz) lightly damped enough to show a peak (the drive's pole
    pairs, ζ ≥ MAX_COMPARED_DAMPING, do not)."""
    return [m for m in modes if m.kind == "flexible" and m.damping < MAX_COMPARED_DAMPING
            and band[0] <= m.frequency_hz <= band[1]]


def pair_modes(model: Sequence[Mode], measured: Sequence[Mode]) -> list[ModeComparison]:
    """Pair model and measured modes one to one, nearest (relative) frequency first, up to
    MAX_PAIR_DISTANCE apart; the rest are listed unmatched. Sorted by frequency."""
    dist = sorted((abs(a.frequency_hz / b.frequency_hz - 1), i, j)
                  for i, a in enumerate(model) for j, b in enumerate(measured))
    used_i: set[int] = set()
    used_j: set[int] = set()
    out = []
    for d, i, j in dist:
        if d <= MAX_PAIR_DISTANCE and i not in used_i and j not in used_j:
            used_i.add(i)
            used_j.add(j)
            out.append(ModeComparison(model[i].frequency_hz, model[i].damping, measured[j].frequency_hz,
                                      measured[j].damping, measured[j].ci95, *_shapes(model[i], measured[j])))
    out += [ModeComparison(m.frequency_hz, m.damping, None, None) for i, m in enumerate(model) if i not in used_i]
    out += [ModeComparison(None, None, m.frequency_hz, m.damping, m.ci95)
            for j, m in enumerate(measured) if j not in used_j]
    return sorted(out, key=lambda c: c.model_hz if c.model_hz is not None else c.measured_hz)


def _shapes(a: Mode, b: Mode) -> tuple[tuple[complex, ...] | None, tuple[complex, ...] | None]:
    """The two modes' shapes when both span the same two or more outputs, else (None, None)."""
    if a.shape is None or b.shape is None or len(a.shape) < 2 or len(a.shape) != len(b.shape):
        return None, None
    return tuple(a.shape), tuple(b.shape)


def _model_at_rate(model: ModelDocument, fs: float) -> tuple[StateSpaceMatrices, str | None]:
    """The model's discrete matrices at the log's rate, and a note when they had to be re-sampled
    (the ZOH of ``continuous`` at 1/fs, :func:`antid.lti.c2d`)."""
    dt = 1.0 / fs
    if abs(model.sample_time_s - dt) <= 1e-6 * dt:
        return model.discrete, None
    if model.continuous is None:
        raise AntidError(f"model sample time {model.sample_time_s:g} s does not match the log's rate {fs:g} Hz "
                         f"and the model has no continuous matrices to re-sample")
    note = (f"the model's sample time {model.sample_time_s:g} s is not the log's {dt:g} s: its continuous model "
            f"was discretised (ZOH) at the log's rate")
    return StateSpaceMatrices(*c2d(*model.continuous.matrices, dt)), note


def _evidence_notes(groups: Sequence[tuple[str, Sequence[BandError]]], unjudged: Sequence[float],
                    excited: tuple[float, float], split: str) -> list[str]:
    """Plain words for what the verdict could not judge, and why; ``groups`` are (label, bands)
    of each element ("" for a SISO model)."""
    notes = []
    for label, bands in groups:
        thin = [b for b in bands if not b.judged]
        if thin:
            notes.append(f"{label}not judged (fewer than {MIN_BAND_LINES} excited, coherent lines, or a record too "
                         f"short for {MIN_TEST_WINDOWS} independent windows): "
                         + ", ".join(f"{b.f_lo:.3g}-{b.f_hi:.3g} Hz" for b in thin))
    if unjudged:
        hint = (" (a tail split holds only what the end of the test excites — the top of a sweep: "
                "--split-mode interleaved or --validation-log may judge more)" if split.startswith("last") else "")
        notes.append(f"the validation data excite {excited[0]:.3g}-{excited[1]:.3g} Hz; the model's mode(s) at "
                     + ", ".join(f"{f:.3g}" for f in unjudged) + f" Hz lie where they give no evidence{hint}")
    return notes


def _as_channels(records: Records, m: int, p: int, what: str) -> Records:
    """Records as (N × m, N × p) arrays (1-D: one channel), their channel counts the model's."""
    out: Records = []
    for u, y in records:
        u, y = np.asarray(u, dtype=float), np.asarray(y, dtype=float)
        u2, y2 = u.reshape(len(u), -1), y.reshape(len(y), -1)
        if u.ndim > 2 or y.ndim > 2 or u2.shape[1] != m or y2.shape[1] != p:
            raise AntidError(f"{what} records have {u2.shape[1]} input(s) and {y2.shape[1]} output(s); "
                             f"the model has {m} and {p}")
        out.append((u2, y2))
    return out


def _names(selectors: Sequence[str | None], prefix: str) -> list[str]:
    return [s or f"{prefix}{k}" for k, s in enumerate(selectors)]


def _columns(records: Sequence[np.ndarray], j: int) -> list[np.ndarray]:
    """Channel j of each record."""
    return [x[:, j] for x in records]


def _output_metrics(name: str, us: Sequence[np.ndarray], y: list[np.ndarray], ysim: list[np.ndarray],
                    e: list[np.ndarray], fs: float, excited: tuple[float, float], k: int
                    ) -> tuple[OutputMetrics, np.ndarray, np.ndarray]:
    """One output's time-domain metrics (module docstring), its r_ee(τ) and r_ue(τ) of the first input
    (NaN for an input constant in every record: it has no correlation to test)."""
    N = sum(len(x) for x in y)
    autocorr = autocorrelation(e)
    nan = (np.full(2 * N_LAGS + 1, np.nan), float("nan"))
    xc = [cross_correlation_test(ui, e) if any(np.ptp(x) > 0 for x in ui) else nan
          for ui in (_columns(us, i) for i in range(us[0].shape[1]))]
    metrics = OutputMetrics(
        name=name, fit_percent=nrmse_fit(y, ysim),
        rate_fit_percent=nrmse_fit([np.diff(a, k) for a in y], [np.diff(a, k) for a in ysim]),   # Δ⁰ y = y
        band_fit_percent=band_fit(y, ysim, fs, excited), integrators=k,
        prediction_fit_percent=nrmse_fit(y, [a - b for a, b in zip(y, e)]),
        innovation_whiteness_p=_ljung_box_p(autocorr, N),
        input_innovation_xcorr_p=[q for _, q in xc],
        input_innovation_xcorr_max=[float(np.max(np.abs(r)) * np.sqrt(N)) for r, _ in xc])
    return metrics, autocorr, xc[0][0]


def _element_frfs(us: list[np.ndarray], ys: list[np.ndarray], ysim: list[np.ndarray], fs: float
                  ) -> tuple[list[list[FRF | None]], list[list[FRF | None]], list[list[np.ndarray | None]]]:
    """Per element (output, input): the measured FRF, the simulation residual's (non-overlapping
    windows, :func:`band_errors`) and the simulated output's H; None where the input is not
    excited. SISO: ``estimate_frf``; else H1 with the input cross-spectrum
    (:func:`antid.validation.frfmatrix.estimate_frf_matrix`), element by its partial coherence."""
    nperseg = _nperseg(ys, us[0].shape[1])
    resid = [y - s for y, s in zip(ys, ysim)]
    m, p = us[0].shape[1], ys[0].shape[1]
    if m == p == 1:
        u0 = _columns(us, 0)
        return ([[estimate_frf(u0, _columns(ys, 0), fs, nperseg=nperseg)]],
                [[estimate_frf(u0, _columns(resid, 0), fs, nperseg=nperseg, overlap=0.0)]],
                # the model's response as the estimator sees it: the same windows over the simulated
                # output, so leakage near a sharp resonance is in both and the dB error is the model's
                [[estimate_frf(u0, _columns(ysim, 0), fs, nperseg=nperseg).H]])
    measured, residual, seen = (estimate_frf_matrix(us, x, fs, nperseg=nperseg, overlap=ov)
                                for x, ov in ((ys, 0.5), (resid, 0.0), (ysim, 0.5)))
    on = measured.excited
    return ([[measured.element(o, i) if on[i] else None for i in range(m)] for o in range(p)],
            [[residual.element(o, i) if on[i] else None for i in range(m)] for o in range(p)],
            [[seen.H[:, o, i] if on[i] else None for i in range(m)] for o in range(p)])


def _element_result(o: int, i: int, name: str, measured: FRF | None, residual: FRF | None, seen: np.ndarray | None,
                    model_modes: Sequence[Mode], measured_list: Sequence[Mode],
                    bands: Sequence[tuple[float, float]] | None, thresholds: Thresholds) -> ElementResult:
    """One element's FRF bands: chosen from its input's excited band and the modes (:func:`choose_bands`)
    unless given, judged by :func:`band_errors`."""
    if measured is None or residual is None or seen is None:
        return ElementResult(o, i, name, [], None, "its input is not excited in the validation data")
    excited = excited_band(measured)
    modes_hz = sorted({m.frequency_hz for m in comparable(model_modes, excited)}
                      | {m.frequency_hz for m in measured_list})
    chosen = choose_bands(excited, modes_hz) if bands is None else bands
    band_list = band_errors(measured, residual, seen, chosen, thresholds, modes_hz, excited)
    return ElementResult(o, i, name, band_list, excited,
                         "" if any(b.judged for b in band_list) else "no band has enough excited, coherent lines")


def _summary(outputs: Sequence[OutputMetrics], es: Sequence[np.ndarray]) -> dict[str, float]:
    """The top-level numbers of several channels (``ValidationReport``): means of the fits, Hosking's
    joint whiteness, the Bonferroni-corrected smallest cross-correlation p."""
    xps = [q for o in outputs for q in o.input_innovation_xcorr_p if np.isfinite(q)]
    return {"fit_percent": float(np.mean([o.fit_percent for o in outputs])),
            "rate_fit_percent": float(np.mean([o.rate_fit_percent for o in outputs])),
            "band_fit_percent": float(np.mean([o.band_fit_percent for o in outputs])),
            "prediction_fit_percent": float(np.mean([o.prediction_fit_percent for o in outputs])),
            "innovation_whiteness_p": hosking(es),
            "input_innovation_xcorr_p": min(1.0, min(xps) * len(xps)),
            "input_innovation_xcorr_max": float(np.nanmax([o.input_innovation_xcorr_max for o in outputs]))}


def validate_arrays(model: ModelDocument, train: Records, val: Records, fs: float, *, split: str = "given",
                    bands: Sequence[tuple[float, float]] | None = None, thresholds: Thresholds = Thresholds(),
                    measured_modes: MeasuredModes | None = None, progress: Progress | None = None,
                    names: tuple[Sequence[str], Sequence[str]] | None = None) -> ValidationReport:
    """Validate ``model`` on (u, y) records sampled at ``fs`` Hz: noise covariances from
    ``train``, every metric on ``val`` (module docstring). ``measured_modes`` (:func:`measure_modes`)
    gives the modes the model's are compared with; None compares none.

    A model of m inputs and p outputs takes records of u, N × m, and y, N × p: its Kalman
    filter runs on all outputs (R p × p, NIS against χ²_p), the time-domain metrics are
    reported per output, and the FRF bands per element (output, input) from H1 with the
    input cross-spectrum (:mod:`antid.validation.frfmatrix`); an element whose input the
    validation data do not excite is not judged; the verdict takes every judged band.

    Parameters
    ----------
    model : ModelDocument
        The model; re-sampled from its continuous matrices when its sample time is not 1 / ``fs``.
    train, val : list of (numpy.ndarray, numpy.ndarray)
        Gap-free (u, y) records, u N × m and y N × p (1-D: one channel): the noise covariances
        are estimated on ``train`` (its first ``NOISE_MAX_SAMPLES`` samples), every metric on ``val``.
    fs : float
        Sample rate (Hz).
    split : str
        How ``train`` and ``val`` were made, for the report.
    bands : sequence of (float, float), optional
        FRF bands (Hz) of the verdict, clipped to the excited band; None chooses them from the
        data (:func:`choose_bands`: the excited band, a band for every mode of the model and
        of the measured modes).
    thresholds : Thresholds
        What the verdict requires.
    measured_modes : MeasuredModes, optional
        The modes to compare the model's with.
    progress : callable, optional
        ``progress(fraction, stage)``.
    names : (sequence of str, sequence of str), optional
        The inputs' and outputs' names in the report (default the model's selectors).

    Returns
    -------
    ValidationReport

    Raises
    ------
    AntidError
        The model cannot be re-sampled to ``fs`` (another sample time and no continuous model),
        or the records' channels are not the model's.

    Examples
    --------
    The analytical dsn34 model on a simulated test of it (wind and sensor noise included):
    the first half estimates the noise, the second validates.

    >>> from antid import analytical_document, load_antenna, simulate_test, validate_arrays
    >>> cfg = load_antenna("dsn34")
    >>> test = simulate_test(cfg, duration_s=60.0, seed=1)
    >>> u, y = test.signals["rate_cmd"], test.signals["encoder"]
    >>> report = validate_arrays(analytical_document(cfg), [(u[:6000], y[:6000])], [(u[6000:], y[6000:])], 200.0)
    >>> report.verdict, all(b.judged and b.passed for b in report.bands)
    ('consistent', True)
    >>> bool(report.fit_percent > 70), bool(report.prediction_fit_percent > 99)
    (True, True)
    """
    def step(x: float, msg: str) -> None:
        if progress is not None:
            progress(x, msg)

    ss, rate_note = _model_at_rate(model, fs)
    p, m = ss.C.shape[0], ss.B.shape[1]
    mimo = m > 1 or p > 1
    names_in, names_out = names or (_names(model.selectors("inputs"), "u"), _names(model.selectors("outputs"), "y"))
    train, val = _as_channels(train, m, p, "training"), _as_channels(val, m, p, "validation")
    step(0.05, "estimating noise covariances")
    noise_data = first_samples(train, NOISE_MAX_SAMPLES)
    kf, noise = kalman_from_data(ss, [u for u, _ in noise_data], [y for _, y in noise_data])
    step(0.4, "filtering")
    us, ys = [u for u, _ in val], [y for _, y in val]

    def blocks(u, y):       # the equal-length blocks of a split at once (records × samples × channels)
        yhat, d, c = simulate_compare(ss, u, y)
        res = kf.filter(u, y, x0="estimate")
        return yhat, res.innovations, res.nis, d, c
    ysim, es, nis, d_in, c_out = zip(*map_by_length(blocks, us, ys))
    if mimo:
        offsets = {"input": [[float(x) for x in d] for d in d_in], "output": [[float(x) for x in c] for c in c_out]}
    else:
        offsets = {"input": [float(d[0]) for d in d_in], "output": [float(c[0]) for c in c_out]}
    N = sum(len(y) for y in ys)
    k = count_integrators(ss.A)
    nis_mean, nis_p = nis_test(np.concatenate(nis), p)

    step(0.7, "frequency responses")
    measured_frf, residual_frf, seen = _element_frfs(us, ys, ysim, fs)
    measured_list = measured_modes.modes if measured_modes is not None and measured_modes.ok else []
    elements = [_element_result(o, i, f"{names_out[o]} <- {names_in[i]}", measured_frf[o][i], residual_frf[o][i],
                                seen[o][i], model.modes, measured_list, bands, thresholds)
                for o in range(p) for i in range(m)]
    spans = [e.excited for e in elements if e.excited is not None]
    excited = (min(a for a, _ in spans), max(b for _, b in spans))
    per_output = [_output_metrics(names_out[o], us, _columns(ys, o), _columns(ysim, o), _columns(es, o), fs,
                                  excited, k if model.outputs[o].integrators is None else model.outputs[o].integrators)
                  for o in range(p)]
    outputs = [x[0] for x in per_output]
    top = _summary(outputs, es) if mimo else {key: getattr(outputs[0], key) for key in (
        "fit_percent", "rate_fit_percent", "band_fit_percent", "prediction_fit_percent", "innovation_whiteness_p")}
    if not mimo:
        top["input_innovation_xcorr_p"] = outputs[0].input_innovation_xcorr_p[0]
        top["input_innovation_xcorr_max"] = outputs[0].input_innovation_xcorr_max[0]

    if measured_modes is None:
        modes, modes_source = [], "not compared (no measured modes given)"
    else:
        modes = pair_modes(comparable(model.modes, excited), measured_modes.modes) if measured_modes.ok else []
        modes_source = measured_modes.source

    label = (lambda e: f"{e.name} ") if mimo else (lambda e: "")
    checks = {f"frf {label(e)}{b.f_lo:.3g}-{b.f_hi:.3g} Hz": b.passed for e in elements for b in e.bands if b.judged}
    verdict, unjudged = decide([b for e in elements for b in e.bands], model.modes)
    notes = informational_notes(top["innovation_whiteness_p"], top["input_innovation_xcorr_p"], nis_p, p)
    if rate_note:
        notes.append(rate_note)
    notes += [f"{e.name}: not judged: {e.reason}" for e in elements if e.excited is None]
    notes += _evidence_notes([(f"{e.name}: " if mimo else "", e.bands) for e in elements], unjudged, excited, split)
    shown = next((e for e in elements if e.judged), next(e for e in elements if e.excited is not None))
    frf = measured_frf[shown.output][shown.input]
    longest = int(np.argmax([len(y) for y in ys]))
    series = {"t": np.arange(len(ys[longest])) / fs, "y": ys[longest], "y_sim": ysim[longest],
              "innovation": es[longest]}
    if not mimo:
        series = {key: v[:, 0] if v.ndim == 2 else v for key, v in series.items()}
    step(1.0, "validated")
    return ValidationReport(
        **top, integrators=k, offsets=offsets, nis_mean=nis_mean, nis_p=nis_p,
        bands=[] if mimo else elements[0].bands, modes=modes, modes_source=modes_source, notes=notes, split=split,
        noise={"method": noise.method, "Q_w": np.diag(noise.Q_w).tolist(), "R": np.diag(noise.R).tolist()},
        n_validation=N, thresholds=thresholds, checks=checks, consistent=verdict == CONSISTENT,
        verdict=verdict, excited=excited, unjudged_modes=unjudged, frf=frf,
        frf_model=ss.frequency_response(frf.f, 1.0 / fs, shown.output, shown.input),
        autocorr=per_output[0][1], xcorr=per_output[0][2], series=series,
        outputs=outputs if mimo else [], elements=elements if mimo else [])


def _nperseg(records: Sequence[np.ndarray], m: int = 1) -> int:
    """Welch window: the largest power of 2 giving MIN_TEST_WINDOWS + m − 1 windows of the longest
    record (≥ 256): with m inputs the misfit test of an element has m − 1 windows fewer (:func:`band_errors`)."""
    return int(2 ** np.floor(np.log2(max(max(len(r) for r in records) / (MIN_TEST_WINDOWS + m - 1), 256))))



def _records(recordings: Sequence, input: str | Sequence[str], output: str | Sequence[str], min_len: int) -> Records:
    """(u, y) of every long enough gap-free segment; a list of selectors gives samples × channels."""
    def take(seg, sel):
        if isinstance(sel, str):
            return np.asarray(seg[sel], dtype=float)
        return np.column_stack([np.asarray(seg[x], dtype=float) for x in sel])

    records: Records = []
    for rec in recordings:
        for seg in rec.segment_arrays(min_len):
            records.append((take(seg, input), take(seg, output)))
    if not records:
        raise AntidError(f"{recordings[0].path}: no gap-free segment of at least {min_len} samples "
                         f"of {_joined(input)} and {_joined(output)}")
    return records


def _joined(sel: str | Sequence[str]) -> str:
    return sel if isinstance(sel, str) else ", ".join(sel)


def _check_selectors(model: ModelDocument, input: str | Sequence[str], output: str | Sequence[str]) -> None:
    """One selector per model input and output (a str is one)."""
    for which, sel in (("inputs", input), ("outputs", output)):
        given = [sel] if isinstance(sel, str) else list(sel)
        have = len(getattr(model, which))
        if len(given) != have:
            raise AntidError(f"the model has {have} {which} ({_joined([str(x) for x in model.selectors(which)])}); "
                             f"{len(given)} {which[:-1]} selector(s) given ({_joined(given)})")


def validate(model: ModelDocument, recordings: Sequence, input: str | Sequence[str], output: str | Sequence[str], *,
             split: float = 0.7,
             split_mode: str = "auto", validation_recordings: Sequence | None = None,
             bands: Sequence[tuple[float, float]] | None = None, thresholds: Thresholds = Thresholds(),
             measured_modes: MeasuredModes | None = None, progress: Progress | None = None) -> ValidationReport:
    """Validate ``model`` on ``fieldlogs.Recording`` s (signals ``input`` -> ``output``).

    With ``validation_recordings`` (a second log of the same axis) those validate and all of
    ``recordings`` trains; otherwise ``split`` of the data trains, by ``split_mode``: ``tail``,
    ``interleaved``, or ``auto`` (:func:`antid.records.auto_split_mode`). ``measured_modes``
    are the modes the model's are compared with: those identified on the validation data
    (:func:`antid.identification.multichannel.measure_modes` on ``validation_recordings`` if
    given, else on ``recordings``: an identified model checked on its own log then meets its
    own modes, error ~0; for an independent check of the modes give a second log). None
    compares none.

    Parameters
    ----------
    model : ModelDocument
        The model.
    recordings : sequence of fieldlogs.Recording
        Logs of the axis; only gap-free segments of at least 256 samples are used.
    input, output : str or sequence of str
        Selectors: keys of ``Recording.signals``; a list names the channels of a model with
        several, in the model's order (as many as it has).
    split : float
        Fraction of the data that trains (without ``validation_recordings``).
    split_mode : str
        ``tail``, ``interleaved`` or ``auto``.
    validation_recordings : sequence of fieldlogs.Recording, optional
        A second log that validates; all of ``recordings`` then trains.
    bands, thresholds, measured_modes, progress
        As :func:`validate_arrays`.

    Returns
    -------
    ValidationReport
        Its ``split`` says what validated: the split of ``recordings`` or the second log.

    Raises
    ------
    AntidError
        Not one selector per model channel, no long enough gap-free segment, a bad ``split``
        or ``split_mode``, a log too short to split, or as :func:`validate_arrays`.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from fieldlogs import read_signals
    >>> from antid import analytical_document, load_antenna, simulate_test, validate, write_test
    >>> cfg = load_antenna("dsn34")
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "dsn34.mcap"
    >>> write_test(simulate_test(cfg, duration_s=60.0, seed=2), path)
    >>> rec = read_signals(path, ["/az/rate_cmd", "/az/encoder"])
    >>> report = validate(analytical_document(cfg), [rec], "/az/rate_cmd", "/az/encoder")
    >>> report.split, report.n_validation, report.consistent
    ('last 30 % of the log', 3600, True)
    """
    _check_selectors(model, input, output)
    fs = float(recordings[0].rate_hz)
    min_len = 256
    records = _records(recordings, input, output, min_len)
    if validation_recordings:
        train, val = records, _records(validation_recordings, input, output, min_len)
        desc = f"second log {validation_recordings[0].path}"
    else:
        if split_mode == "auto":
            split_mode = auto_split_mode(recordings[0].metadata)
        train, val, desc = split_records(records, split, split_mode, min_len=min_len)
    names = ([input] if isinstance(input, str) else list(input), [output] if isinstance(output, str) else list(output))
    return validate_arrays(model, train, val, fs, split=desc, bands=bands, thresholds=thresholds,
                           measured_modes=measured_modes, progress=progress, names=names)
