"""Simulated field tests of an antenna axis's velocity loop, written as field logs.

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

Defaults describe a calm-day test of a 34-m antenna: 0.02 rad/s RMS white noise at the
rate command over 0.05–20 Hz, 0.5 µrad encoder noise and 24-bit quantisation, 1 kN·m RMS
wind torque. With them the dsn34 encoder response stays at least 10 dB above noise and
wind at every frequency of 0.1–15 Hz (checked in tests/test_simulate.py).

Every random stream (excitation, wind, each sensor) comes from its own child of
``numpy.random.SeedSequence(seed)``: one seed gives the same test bit for bit, and
changing one option (say the excitation) leaves the other realisations unchanged.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import control
import numpy as np
from mcap.writer import CompressionType
from mcap_ros2.writer import Writer as Ros2Writer

from antid import __version__
from antid.analytical.antennas import AXES, AntennaConfig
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

    ``signals`` holds what the log records (``rate_cmd``, ``encoder``, ``tachometer``,
    ``current``), ``clean`` the noiseless, unquantised loop outputs, ``wind_torque`` the
    disturbance that was applied. ``discrete`` is the true model at the log's sample time
    (inputs rate_cmd, wind_torque); ``continuous`` the loop it was sampled from.
    """

    antenna: str
    axis: str
    rate_hz: float
    period_ns: int
    t0_ns: int
    excitation: Excitation
    excitation_period: int | None
    excitation_lines: np.ndarray | None
    signals: dict[str, np.ndarray]
    clean: dict[str, np.ndarray]
    wind_torque: np.ndarray
    continuous: control.StateSpace
    discrete: control.StateSpace
    metadata: dict[str, str] = field(default_factory=dict)

    @property
    def prefix(self) -> str:
        """Topic prefix of the axis: ``/az`` or ``/el``."""
        return "/" + AXES[self.axis]

    @property
    def n_samples(self) -> int:
        return self.signals["rate_cmd"].size

    @property
    def duration_s(self) -> float:
        return self.n_samples * self.period_ns * 1e-9

    def topics(self) -> dict[str, np.ndarray]:
        """Logged signals by field-log topic (``/az/rate_cmd``, ``/az/encoder``, ...)."""
        return {f"{self.prefix}/{name}": values for name, values in self.signals.items()}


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


def simulate_loop(system: control.StateSpace, *, antenna: str, axis: str,
                  excitation: str | Excitation = "white_noise", amplitude: float | None = None,
                  duration_s: float = 300.0, rate_hz: float = 200.0, seed: int = 0,
                  band: tuple[float, float] = DEFAULT_BAND,
                  encoder_bits: int | None = DEFAULT_ENCODER_BITS, noise: SensorNoise | None = None,
                  wind: float = DEFAULT_WIND_RMS, wind_corner_hz: float = DEFAULT_WIND_CORNER_HZ,
                  t0_ns: int = DEFAULT_T0_NS, progress: Progress | None = None) -> SimulatedTest:
    """Simulate a field test of the continuous velocity loop ``system``.

    ``system`` has inputs ``rate_cmd``, ``wind_torque`` and outputs ``encoder``,
    ``tachometer``, ``current`` (the ``antid.analytical.loop.velocity_loop`` contract). The log's
    sample period is ``round(1e9 / rate_hz)`` ns and the loop is discretised at exactly
    that period, so the log's time stamps and the true model agree. ``excitation`` is a
    kind (``white_noise``, ``chirp``, ``multisine``, ``prbs``; then ``amplitude``, default
    :data:`DEFAULT_AMPLITUDE` rad/s, and ``band`` in Hz apply) or a ready
    :class:`~antid.excitation.Excitation`, used as it is. ``noise`` None means :class:`SensorNoise`'s
    defaults; ``encoder_bits`` None disables quantisation; ``wind`` is the gust torque's
    RMS in N·m (0 for none).
    """
    if axis not in AXES:
        raise AntidError(f"unknown axis {axis!r}; expected azimuth or elevation")
    try:
        i_cmd, i_wind = (system.input_labels.index(name) for name in ("rate_cmd", "wind_torque"))
        outputs = [system.output_labels.index(name) for name in OUTPUTS]
    except ValueError:
        raise AntidError(f"velocity loop must have inputs rate_cmd, wind_torque and outputs {', '.join(OUTPUTS)}; "
                         f"got {system.input_labels} -> {system.output_labels}") from None
    if not system.isctime(strict=True):
        raise AntidError("the velocity loop to simulate must be a continuous-time system")
    period_ns, n = _validate_options(duration_s, rate_hz, encoder_bits, wind, wind_corner_hz)
    noise = SensorNoise() if noise is None else noise
    if isinstance(excitation, str):
        excitation = Excitation(excitation, DEFAULT_AMPLITUDE if amplitude is None else amplitude, *band)
    dt = period_ns * 1e-9
    fs = 1.0 / dt
    streams = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2 + len(OUTPUTS))]

    sig: ExcitationSignal = excitation.generate(n, fs, streams[0])
    wind_torque = wind_gust(n, fs, wind, wind_corner_hz, streams[1])
    sub = system[outputs, [i_cmd, i_wind]]
    discrete = discretize(sub, dt)
    report = None if progress is None else (lambda f, msg: progress(0.95 * f, msg))
    y = simulate_discrete(discrete.A, discrete.B, discrete.C, discrete.D,
                          np.column_stack([sig.u, wind_torque]), progress=report)
    clean = {name: np.ascontiguousarray(y[:, j]) for j, name in enumerate(OUTPUTS)}
    del y
    signals = {"rate_cmd": sig.u}
    for name, rng in zip(OUTPUTS, streams[2:]):
        measured = clean[name] + noise.std(name) * rng.standard_normal(n)
        signals[name] = quantise(measured, encoder_bits) if name == "encoder" else measured

    test = SimulatedTest(antenna=antenna, axis=axis, rate_hz=rate_hz,
                         period_ns=period_ns, t0_ns=t0_ns, excitation=excitation,
                         excitation_period=sig.period, excitation_lines=sig.lines, signals=signals,
                         clean=clean, wind_torque=wind_torque, continuous=sub, discrete=discrete)
    test.metadata = _metadata(test, seed=seed, noise=noise, encoder_bits=encoder_bits, wind=wind,
                              wind_corner_hz=wind_corner_hz)
    if progress is not None:
        progress(1.0, "simulated")
    return test


def simulate_test(cfg: AntennaConfig, *, rate_hz: float | None = None, **options) -> SimulatedTest:
    """Simulate a field test of the velocity loop of antenna ``cfg``.

    The loop is ``antid.analytical.loop.velocity_loop(cfg)``, sampled at ``rate_hz``, driven
    by an excitation at the rate command and a wind-gust torque, its outputs recorded with
    sensor noise and encoder quantisation (module docstring, 2.33-2.36).

    Parameters
    ----------
    cfg : AntennaConfig
        The antenna axis.
    rate_hz : float, optional
        Log rate (Hz); default ``cfg.sample_rate_hz``.
    **options
        Those of :func:`simulate_loop`: excitation, amplitude, duration_s (default 300 s),
        seed, band, encoder_bits, noise, wind, wind_corner_hz, t0_ns, progress.

    Returns
    -------
    SimulatedTest
        The logged signals (``rate_cmd``, ``encoder``, ``tachometer``, ``current``), the
        noiseless outputs, the wind torque, the true continuous and discrete models and the
        ``antid.test`` metadata :func:`write_test` writes.

    Raises
    ------
    AntidError
        A bad rate, duration, encoder resolution or wind option.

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
    """
    rate = cfg.sample_rate_hz if rate_hz is None else rate_hz
    return simulate_loop(velocity_loop(cfg), antenna=cfg.name, axis=cfg.axis, rate_hz=rate, **options)


def _fmt(x: float) -> str:
    return f"{x:.12g}"


def _metadata(test: SimulatedTest, *, seed: int, noise: SensorNoise, encoder_bits: int | None,
              wind: float, wind_corner_hz: float) -> dict[str, str]:
    """The ``antid.test`` record (fieldlogs-format.md) plus what a reader needs to redo the test."""
    exc = test.excitation
    meta = {
        "antenna": test.antenna,
        "axis": test.axis,
        "loop": "velocity",
        "excitation": exc.kind,
        "input": f"{test.prefix}/rate_cmd",
        "output": f"{test.prefix}/encoder",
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
    ``/<ax>/encoder``, ``/<ax>/tachometer``, ``/<ax>/current``, ``block`` samples a message,
    through ``fieldlogs.write_log``. ``ros2``: a ``std_msgs/msg/Float64`` topic
    ``/<ax>/rate_cmd`` and a ``sensor_msgs/msg/JointState`` topic ``/joint_states`` (joint
    ``azimuth``/``elevation``: position = encoder, velocity = tachometer, effort =
    current), one message per sample; the metadata's output selector then reads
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
    joint = test.axis
    cmd_topic = f"{test.prefix}/rate_cmd"
    meta = dict(test.metadata, output=f"/joint_states:position[{joint}]")
    sig = test.signals
    times = test.t0_ns + test.period_ns * np.arange(test.n_samples, dtype=np.int64)
    with open(path, "wb") as f:
        writer = Ros2Writer(f, compression=kind)
        float64 = writer.register_msgdef("std_msgs/msg/Float64", FLOAT64)
        joint_state = writer.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE)
        writer.add_metadata("antid.test", meta)
        step = max(1, test.n_samples // 100)
        for k, (t, r, p, v, e) in enumerate(zip(times.tolist(), sig["rate_cmd"].tolist(), sig["encoder"].tolist(),
                                                sig["tachometer"].tolist(), sig["current"].tolist())):
            writer.write_message(cmd_topic, float64, {"data": r}, log_time=t, publish_time=t, sequence=k)
            stamp = {"sec": t // 10**9, "nanosec": t % 10**9}
            writer.write_message("/joint_states", joint_state,
                                 {"header": {"stamp": stamp, "frame_id": ""}, "name": [joint],
                                  "position": [p], "velocity": [v], "effort": [e]},
                                 log_time=t, publish_time=t, sequence=k)
            if progress is not None and k % step == 0:
                progress(k / test.n_samples, "writing ROS 2 messages")
        writer.finish()
