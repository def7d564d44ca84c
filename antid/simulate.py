"""Simulated field tests of an antenna axis's velocity loop (or of two coupled axes), written as field logs.

A test drives the closed velocity loop (``antid.analytical.loop.velocity_loop``: inputs
``rate_cmd``, ``wind_torque``; outputs ``encoder``, ``tachometer``, ``current``) with an
excitation at the rate command and a wind-gust torque, and records the outputs with
sensor noise and encoder quantisation:

    x[k+1] = A_d x[k] + B_d [r[k], w[k]]ᵀ,   y[k] = C x[k] + D [r[k], w[k]]ᵀ      (2.33–2.36)
    encoder[k] = q · round((y_enc[k] + e_enc[k]) / q),  q = 2π / 2^bits
    tachometer[k] = y_tach[k] + e_tach[k],  current[k] = y_cur[k] + e_cur[k]

with A_d, B_d the exact zero-order-hold discretisation at the log rate
(``antid.analytical.modal.discretize``, matrix exponential) and e_* white Gaussian noise. The
wind torque w is stationary Gaussian noise with a gust spectrum flat below its corner
and falling as f⁻⁴ above it (:func:`wind_gust`).

An antenna of two axes (``antid.analytical.axes.coupled_velocity_loops``) is one system with
r and w per axis: both axes are recorded (topics ``/az/...`` and ``/el/...``), each with its
own wind and sensor noise; ``excite`` puts the excitation on both rate commands (each its own
realisation) or on one, the other held at 0.

Defaults describe a calm-day test of a 34-m antenna: 0.02 rad/s RMS white noise at the
rate command over 0.05–20 Hz, 0.5 µrad encoder noise and 24-bit quantisation, 1 kN·m RMS
wind torque. With them the dsn34 encoder response stays at least 10 dB above noise and
wind at every frequency of 0.1–15 Hz (checked in tests/test_simulate.py).

Every random stream (excitation, wind, each sensor, of each axis) comes from its own child of
``numpy.random.SeedSequence(seed)``: one seed gives the same test bit for bit, and
changing one option (say the excitation, or the axes excited) leaves the other realisations
unchanged.
"""
from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import control
import numpy as np
from mcap.writer import CompressionType
from mcap_ros2.writer import Writer as Ros2Writer

from antid import __version__
from antid.analytical.antennas import AXES, AntennaConfig, MultiAxisConfig, signal_name
from antid.analytical.axes import coupled_velocity_loops
from antid.analytical.loop import velocity_loop
from antid.analytical.modal import discretize
from antid.errors import AntidError
from antid.excitation import Excitation, ExcitationSignal, shaped_noise
from antid.fieldtest import (  # the defaults live apart so that the CLI's help costs no heavy import
    DEFAULT_AMPLITUDE,
    DEFAULT_BAND,
    DEFAULT_ENCODER_BITS,
    DEFAULT_T0_NS,
    DEFAULT_WIND_CORNER_HZ,
    DEFAULT_WIND_RMS,
    OUTPUTS,
    SensorNoise,
)
from antid.lti import simulate_discrete
from fieldlogs import atomic_output, write_log
from fieldlogs.progress import Progress
from fieldlogs.ros2 import FLOAT64, JOINT_STATE


@dataclass
class SimulatedTest:
    """A simulated field test: the logged signals, the noiseless outputs and the true model.

    ``axes`` are the recorded axes, ``excited`` those whose rate command carried the
    excitation (the others' were held at 0). ``signals`` holds what the log records, keyed by
    the loop's signal names (:meth:`label`): ``rate_cmd``, ``encoder``, ``tachometer``,
    ``current`` for one axis (``velocity_loop``), ``az_rate_cmd``, ..., ``el_current`` for
    two (``coupled_velocity_loops``); ``clean`` the noiseless, unquantised loop outputs,
    ``inputs`` what drove the loop (the rate commands and the wind torques ``wind_torque`` /
    ``<ax>_wind_torque``). ``discrete`` is the true model at the log's sample time (inputs the
    rate commands, then the wind torques); ``continuous`` the loop it was sampled from.
    """

    antenna: str
    axes: tuple[str, ...]
    excited: tuple[str, ...]
    rate_hz: float
    period_ns: int
    t0_ns: int
    excitation: Excitation
    excitation_period: int | None
    excitation_lines: np.ndarray | None
    signals: dict[str, np.ndarray]
    clean: dict[str, np.ndarray]
    inputs: dict[str, np.ndarray]
    continuous: control.StateSpace
    discrete: control.StateSpace
    metadata: dict[str, str] = field(default_factory=dict)

    @property
    def axis(self) -> str:
        """The axis (``azimuth``), or the axes as the metadata lists them (``azimuth,elevation``)."""
        return ",".join(self.axes)

    @property
    def prefix(self) -> str:
        """Topic prefix of a one-axis test's axis: ``/az`` or ``/el``."""
        if len(self.axes) != 1:
            raise AntidError(f"a test of the {self.axis} axes has a prefix per axis")
        return "/" + AXES[self.axes[0]]

    @property
    def wind_torque(self) -> np.ndarray:
        """The wind torque of a one-axis test (``inputs["wind_torque"]``)."""
        if len(self.axes) != 1:
            raise AntidError(f"a test of the {self.axis} axes has a wind torque per axis (inputs)")
        return self.inputs["wind_torque"]

    def label(self, axis: str, name: str) -> str:
        """The loop's name of signal ``name`` (``rate_cmd``, ``encoder``, ...) of ``axis``."""
        return _label(self.axes, axis, name)

    @property
    def n_samples(self) -> int:
        return next(iter(self.signals.values())).size

    @property
    def duration_s(self) -> float:
        return self.n_samples * self.period_ns * 1e-9

    def topics(self) -> dict[str, np.ndarray]:
        """Logged signals by field-log topic (``/az/rate_cmd``, ``/az/encoder``, ..., then ``/el/...``)."""
        return {f"/{AXES[axis]}/{name}": self.signals[self.label(axis, name)]
                for axis in self.axes for name in ("rate_cmd", *OUTPUTS)}


def _label(axes: tuple[str, ...], axis: str, name: str) -> str:
    """One axis: the bare name (``velocity_loop``'s signals); several: ``az_encoder``, ...
    (``coupled_velocity_loops``')."""
    return name if len(axes) == 1 else signal_name(axis, name)


def wind_gust(n: int, fs: float, rms: float, corner_hz: float, rng: np.random.Generator) -> np.ndarray:
    """Wind-gust torque at the axis: Gaussian, RMS ``rms``, power spectrum ∝ 1 / (1 + (f / f_c)²)².

    Flat below the corner f_c and falling as f⁻⁴ above it: the gust spectrum (Davenport's
    falls as f^(-5/3)) seen through a large dish's aerodynamic admittance, which averages
    out gusts shorter than the dish (f_c ≈ wind speed / diameter, ~0.1 Hz for a 34-m dish
    in light wind). Shaped on the DFT lines by :func:`antid.excitation.shaped_noise`.
    """
    if rms == 0:
        return np.zeros(n)
    return shaped_noise(n, fs, amplitude=rms, rng=rng, gain=lambda f: 1.0 / (1.0 + (f / corner_hz) ** 2))


def quantise(x: np.ndarray, bits: int | None) -> np.ndarray:
    """Round to the encoder's resolution q = 2π / 2^bits (no-op for ``bits`` None)."""
    if bits is None:
        return x
    q = 2.0 * math.pi / 2.0**bits
    return np.round(x / q) * q


def _validate_options(duration_s: float, rate_hz: float, encoder_bits: int | None, wind: float,
                      wind_corner_hz: float) -> tuple[int, int]:
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise AntidError(f"sample rate must be a positive number of Hz, got {rate_hz}")
    period_ns = round(1e9 / rate_hz)
    if period_ns < 1:
        raise AntidError(f"sample rate {rate_hz} Hz is above 1 GHz")
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise AntidError(f"duration must be a positive number of seconds, got {duration_s}")
    n = round(duration_s * 1e9 / period_ns)
    if n < 16:
        raise AntidError(f"duration {duration_s} s at {rate_hz} Hz gives {n} samples; need at least 16")
    if encoder_bits is not None and not 8 <= encoder_bits <= 52:
        raise AntidError(f"encoder bits must be 8..52, got {encoder_bits}")
    if not (math.isfinite(wind) and wind >= 0):
        raise AntidError(f"wind torque RMS must be >= 0 N·m, got {wind}")
    if not (math.isfinite(wind_corner_hz) and 0 < wind_corner_hz < rate_hz / 2):
        raise AntidError(f"wind corner frequency must lie in (0, {rate_hz / 2}) Hz, got {wind_corner_hz}")
    return period_ns, n


def simulate_loop(system: control.StateSpace, *, antenna: str, axis: str | Sequence[str],
                  excite: str = "both", excitation: str | Excitation = "white_noise", amplitude: float | None = None,
                  duration_s: float = 300.0, rate_hz: float = 200.0, seed: int = 0,
                  band: tuple[float, float] = DEFAULT_BAND,
                  encoder_bits: int | None = DEFAULT_ENCODER_BITS, noise: SensorNoise | None = None,
                  wind: float = DEFAULT_WIND_RMS, wind_corner_hz: float = DEFAULT_WIND_CORNER_HZ,
                  t0_ns: int = DEFAULT_T0_NS, progress: Progress | None = None) -> SimulatedTest:
    """Simulate a field test of the continuous velocity loop(s) ``system``.

    One axis (``axis`` a name): ``system`` has inputs ``rate_cmd``, ``wind_torque`` and outputs
    ``encoder``, ``tachometer``, ``current`` (the ``antid.analytical.loop.velocity_loop``
    contract). Several (``axis`` a sequence of names): the same signals of every axis, named
    ``az_rate_cmd``, ``el_encoder``, ... (``antid.analytical.axes.coupled_velocity_loops``).
    The log's sample period is ``round(1e9 / rate_hz)`` ns and the loop is discretised at
    exactly that period, so the log's time stamps and the true model agree. ``excitation`` is a
    kind (``white_noise``, ``chirp``, ``multisine``, ``prbs``; then ``amplitude``, default
    :data:`DEFAULT_AMPLITUDE` rad/s, and ``band`` in Hz apply) or a ready
    :class:`~antid.excitation.Excitation`, used as it is; ``excite`` (``both``, or one axis)
    says which rate commands carry it, the others are held at 0. Each excited axis gets its
    own realisation; a chirp, which has none, sweeps down on the second excited axis (its
    time reverse), so that the two commands are not one signal. ``noise`` None means
    :class:`SensorNoise`'s defaults, for every sensor of every axis; ``encoder_bits`` None
    disables quantisation; ``wind`` is the gust torque's RMS in N·m (0 for none) on every axis.

    Random streams: child 5 k + (0, 1, 2, 3, 4) of ``SeedSequence(seed)`` is the excitation,
    the wind, the encoder, tachometer and current noise of the k-th axis, whether or not it is
    excited: the first axis's test is the one-axis test of the same seed.
    """
    axes = (axis,) if isinstance(axis, str) else tuple(axis)
    for a in axes:
        if a not in AXES:
            raise AntidError(f"unknown axis {a!r}; expected azimuth or elevation")
    if not axes or len(set(axes)) != len(axes):
        raise AntidError(f"axes must be distinct and at least one, got {', '.join(axes) or 'none'}")
    excited = _excited(axes, excite, antenna)
    i_cmd, i_wind, outputs = _loop_signals(system, axes)
    if not system.isctime(strict=True):
        raise AntidError("the velocity loop to simulate must be a continuous-time system")
    period_ns, n = _validate_options(duration_s, rate_hz, encoder_bits, wind, wind_corner_hz)
    noise = SensorNoise() if noise is None else noise
    if isinstance(excitation, str):
        excitation = Excitation(excitation, DEFAULT_AMPLITUDE if amplitude is None else amplitude, *band)
    dt = period_ns * 1e-9
    fs = 1.0 / dt
    per_axis = 2 + len(OUTPUTS)
    streams = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(per_axis * len(axes))]

    inputs: dict[str, np.ndarray] = {}
    winds: dict[str, np.ndarray] = {}
    first: ExcitationSignal | None = None
    for k, a in enumerate(axes):
        u = np.zeros(n)
        if a in excited:
            sig = excitation.generate(n, fs, streams[per_axis * k])
            if first is None:
                first = sig
            u = sig.u[::-1].copy() if excitation.kind == "chirp" and excited.index(a) % 2 else sig.u
        inputs[_label(axes, a, "rate_cmd")] = u
        winds[_label(axes, a, "wind_torque")] = wind_gust(n, fs, wind, wind_corner_hz, streams[per_axis * k + 1])
    inputs.update(winds)
    assert first is not None  # excite names at least one axis
    sub = system[outputs, i_cmd + i_wind]
    discrete = discretize(sub, dt)
    report = None if progress is None else (lambda f, msg: progress(0.95 * f, msg))
    y = simulate_discrete(discrete.A, discrete.B, discrete.C, discrete.D,
                          np.column_stack([inputs[name] for name in sub.input_labels]), progress=report)
    clean = {name: np.ascontiguousarray(y[:, j]) for j, name in enumerate(sub.output_labels)}
    del y
    signals = {}
    for k, a in enumerate(axes):
        signals[_label(axes, a, "rate_cmd")] = inputs[_label(axes, a, "rate_cmd")]
        for name, rng in zip(OUTPUTS, streams[per_axis * k + 2:per_axis * (k + 1)]):
            label = _label(axes, a, name)
            measured = clean[label] + noise.std(name) * rng.standard_normal(n)
            signals[label] = quantise(measured, encoder_bits) if name == "encoder" else measured

    test = SimulatedTest(antenna=antenna, axes=axes, excited=excited, rate_hz=rate_hz,
                         period_ns=period_ns, t0_ns=t0_ns, excitation=excitation,
                         excitation_period=first.period, excitation_lines=first.lines, signals=signals,
                         clean=clean, inputs=inputs, continuous=sub, discrete=discrete)
    test.metadata = _metadata(test, seed=seed, noise=noise, encoder_bits=encoder_bits, wind=wind,
                              wind_corner_hz=wind_corner_hz)
    if progress is not None:
        progress(1.0, "simulated")
    return test


def _excited(axes: tuple[str, ...], excite: str, antenna: str) -> tuple[str, ...]:
    """The axes ``excite`` (``both`` or an axis name) names, in ``axes`` order."""
    if excite == "both":
        return axes
    if excite not in AXES:
        raise AntidError(f"excite must be both, azimuth or elevation, got {excite!r}")
    if excite not in axes:
        raise AntidError(f"cannot excite the {excite} axis: {antenna} has the {', '.join(axes)} axis only")
    return (excite,)


def _loop_signals(system: control.StateSpace, axes: tuple[str, ...]) -> tuple[list[int], list[int], list[int]]:
    """Indices of the rate commands, the wind torques and the outputs (axis by axis) in ``system``."""
    want_in = [[_label(axes, a, name) for a in axes] for name in ("rate_cmd", "wind_torque")]
    want_out = [_label(axes, a, name) for a in axes for name in OUTPUTS]
    try:
        i_cmd, i_wind = ([system.input_labels.index(name) for name in names] for names in want_in)
        outputs = [system.output_labels.index(name) for name in want_out]
    except ValueError:
        raise AntidError(f"velocity loop must have inputs {', '.join(want_in[0] + want_in[1])} and outputs "
                         f"{', '.join(want_out)}; got {system.input_labels} -> {system.output_labels}") from None
    return i_cmd, i_wind, outputs


def simulate_test(cfg: AntennaConfig | MultiAxisConfig, *, rate_hz: float | None = None,
                  **options) -> SimulatedTest:
    """Simulate a field test of the velocity loop(s) of antenna ``cfg``.

    One axis: the loop is ``antid.analytical.loop.velocity_loop(cfg)``; two:
    ``antid.analytical.axes.coupled_velocity_loops(cfg)``, both axes recorded. Sampled at
    ``rate_hz``, driven by an excitation at the rate command(s) ``excite`` names and a
    wind-gust torque on every axis, the outputs recorded with sensor noise and encoder
    quantisation (module docstring, 2.33-2.36).

    Parameters
    ----------
    cfg : AntennaConfig or MultiAxisConfig
        The antenna axis, or axes.
    rate_hz : float, optional
        Log rate (Hz); default ``cfg.sample_rate_hz``.
    **options
        Those of :func:`simulate_loop`: excite (``both``, default, ``azimuth`` or
        ``elevation``), excitation, amplitude, duration_s (default 300 s), seed, band,
        encoder_bits, noise, wind, wind_corner_hz, t0_ns, progress.

    Returns
    -------
    SimulatedTest
        The logged signals (``rate_cmd``, ``encoder``, ``tachometer``, ``current``; with two
        axes ``az_rate_cmd``, ..., ``el_current``), the noiseless outputs, the loop's inputs
        (rate commands, wind torques), the true continuous and discrete models and the
        ``antid.test`` metadata :func:`write_test` writes.

    Raises
    ------
    AntidError
        A bad rate, duration, encoder resolution, wind or excite option.

    Examples
    --------
    >>> import numpy as np
    >>> from antid import load_antenna, simulate_test
    >>> cfg = load_antenna("dsn34")
    >>> test = simulate_test(cfg, duration_s=10.0, seed=1)
    >>> test.n_samples, sorted(test.signals), test.metadata["output"]
    (2000, ['current', 'encoder', 'rate_cmd', 'tachometer'], '/az/encoder')
    >>> bool(np.array_equal(simulate_test(cfg, duration_s=10.0, seed=1).signals["encoder"],
    ...                     test.signals["encoder"]))                      # one seed, the same test
    True
    >>> round(float(np.sqrt(np.mean(test.signals["rate_cmd"] ** 2))), 3)     # RMS of the excitation, rad/s
    0.02
    >>> both = simulate_test(load_antenna("dsn34-2axis"), duration_s=10.0, seed=1, excite="azimuth")
    >>> both.metadata["input"], both.metadata["output"], both.metadata["excited"]
    ('/az/rate_cmd,/el/rate_cmd', '/az/encoder,/el/encoder', 'azimuth')
    >>> bool(np.all(both.signals["el_rate_cmd"] == 0) and np.std(both.clean["el_encoder"]) > 0)
    True
    """
    rate = cfg.sample_rate_hz if rate_hz is None else rate_hz
    if isinstance(cfg, MultiAxisConfig) and len(cfg.axes) == 1:
        cfg = cfg.single()
    if isinstance(cfg, AntennaConfig):
        return simulate_loop(velocity_loop(cfg), antenna=cfg.name, axis=cfg.axis, rate_hz=rate, **options)
    return simulate_loop(coupled_velocity_loops(cfg), antenna=cfg.name, axis=cfg.axis_names, rate_hz=rate,
                         **options)


def _fmt(x: float) -> str:
    return f"{x:.12g}"


def _metadata(test: SimulatedTest, *, seed: int, noise: SensorNoise, encoder_bits: int | None,
              wind: float, wind_corner_hz: float) -> dict[str, str]:
    """The ``antid.test`` record (fieldlogs-format.md) plus what a reader needs to redo the test."""
    exc = test.excitation
    prefixes = ["/" + AXES[a] for a in test.axes]
    meta = {
        "antenna": test.antenna,
        "axis": test.axis,
        "loop": "velocity",
        "excitation": exc.kind,
        "input": ",".join(f"{p}/rate_cmd" for p in prefixes),
        "output": ",".join(f"{p}/encoder" for p in prefixes),
        "sample_rate_hz": _fmt(test.rate_hz),
        "simulated": "true",
        "simulator": f"antid {__version__}",
        "seed": str(seed),
        "duration_s": _fmt(test.duration_s),
        "excitation_amplitude": _fmt(exc.amplitude),
        "excitation_amplitude_kind": "peak" if exc.kind in ("chirp", "prbs") else "rms",
        "excitation_band_hz": f"{_fmt(exc.f_lo)},{_fmt(exc.f_hi)}",
        "noise_encoder_rad": _fmt(noise.encoder_rad),
        "noise_tachometer_rad_s": _fmt(noise.tachometer_rad_s),
        "noise_current_a": _fmt(noise.current_a),
        "encoder_bits": "none" if encoder_bits is None else str(encoder_bits),
        "wind_torque_rms_nm": _fmt(wind),
        "wind_corner_hz": _fmt(wind_corner_hz),
    }
    if len(test.axes) > 1:
        meta["excited"] = ",".join(test.excited)
    if test.excitation_period is not None:
        meta["excitation_period_samples"] = str(test.excitation_period)
    if test.excitation_lines is not None:
        # Contiguous lines k0..k1 of the period grid (line k at k * rate / period Hz).
        meta["excitation_lines"] = f"{int(test.excitation_lines[0])}-{int(test.excitation_lines[-1])}"
    return meta




def write_test(test: SimulatedTest, path: str | os.PathLike, compression: str = "zstd", ros2: bool = False,
               *, block: int = 100, progress: Progress | None = None) -> None:
    """Write ``test`` as a field log at ``path`` (replaced whole: written aside, then renamed).

    Native (default): one ``antid.SampleBlock`` channel per signal, ``/<ax>/rate_cmd``,
    ``/<ax>/encoder``, ``/<ax>/tachometer``, ``/<ax>/current`` of each axis, ``block`` samples
    a message, through ``fieldlogs.write_log``. ``ros2``: a ``std_msgs/msg/Float64`` topic
    ``/<ax>/rate_cmd`` per axis and one ``sensor_msgs/msg/JointState`` topic ``/joint_states``
    (joints ``azimuth``/``elevation``: position = encoder, velocity = tachometer, effort =
    current), one message per sample; the metadata's output selectors then read
    ``/joint_states:position[<joint>]``.

    Parameters
    ----------
    test : SimulatedTest
        What :func:`simulate_test` returned.
    path : str or path-like
        The MCAP file to write.
    compression : str
        ``zstd``, ``lz4`` or ``none``.
    ros2 : bool
        Write the ROS 2 variant instead of the native one.
    block : int
        Samples per native message.
    progress : callable, optional
        ``progress(fraction, stage)``; called by the ROS 2 variant only (one message a sample).

    Returns
    -------
    None

    Raises
    ------
    AntidError
        An unknown compression.

    Examples
    --------
    >>> import pathlib, tempfile
    >>> import numpy as np
    >>> from fieldlogs import read_metadata, read_signals
    >>> from antid import load_antenna, simulate_test, write_test
    >>> test = simulate_test(load_antenna("dsn34"), duration_s=10.0, seed=1)
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "dsn34.mcap"
    >>> write_test(test, path)
    >>> meta = read_metadata(path)
    >>> meta["input"], meta["output"], meta["sample_rate_hz"]
    ('/az/rate_cmd', '/az/encoder', '200')
    >>> rec = read_signals(path, [meta["input"], meta["output"]])
    >>> rec.rate_hz, rec.segments
    (200.0, [(0, 2000)])
    >>> bool(np.array_equal(rec.signals["/az/encoder"], test.signals["encoder"]))
    True
    """
    if compression not in ("zstd", "lz4", "none"):
        raise AntidError(f"unknown compression {compression!r}; choose zstd, lz4 or none")
    with atomic_output(path) as tmp:
        if ros2:
            _write_ros2(test, tmp, compression, progress)
        else:
            channels = {topic: (test.t0_ns, test.period_ns, values) for topic, values in test.topics().items()}
            write_log(tmp, channels, metadata=test.metadata, compression=compression, block=block)


def _write_ros2(test: SimulatedTest, path: Path, compression: str, progress: Progress | None) -> None:
    kind = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}[compression]
    joints = list(test.axes)
    meta = dict(test.metadata, output=",".join(f"/joint_states:position[{joint}]" for joint in joints))
    columns = {name: [test.signals[test.label(a, name)].tolist() for a in joints] for name in ("rate_cmd", *OUTPUTS)}
    cmd_topics = [f"/{AXES[a]}/rate_cmd" for a in joints]
    times = test.t0_ns + test.period_ns * np.arange(test.n_samples, dtype=np.int64)
    with open(path, "wb") as f:
        writer = Ros2Writer(f, compression=kind)
        float64 = writer.register_msgdef("std_msgs/msg/Float64", FLOAT64)
        joint_state = writer.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE)
        writer.add_metadata("antid.test", meta)
        step = max(1, test.n_samples // 100)
        for k, t in enumerate(times.tolist()):
            for topic, r in zip(cmd_topics, columns["rate_cmd"]):
                writer.write_message(topic, float64, {"data": r[k]}, log_time=t, publish_time=t, sequence=k)
            stamp = {"sec": t // 10**9, "nanosec": t % 10**9}
            writer.write_message("/joint_states", joint_state,
                                 {"header": {"stamp": stamp, "frame_id": ""}, "name": joints,
                                  "position": [p[k] for p in columns["encoder"]],
                                  "velocity": [v[k] for v in columns["tachometer"]],
                                  "effort": [e[k] for e in columns["current"]]},
                                 log_time=t, publish_time=t, sequence=k)
            if progress is not None and k % step == 0:
                progress(k / test.n_samples, "writing ROS 2 messages")
        writer.finish()
