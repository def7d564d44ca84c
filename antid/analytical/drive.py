"""Drive model of one antenna axis (antenna-model.md 2.43-2.47, Table 2.1).

Equations (SI units; motor quantities on the motor shaft, the rest at the axis)::

    armature   L_a di/dt = v_a - R_a i - k_b w_m                          (2.43)
    motor      J_m dw_m/dt = k_m i - T / N                                 (2.44-2.45)
    reducer    T = k_g (theta_m / N - theta_p),  d/dt (theta_m/N - theta_p) = w_m / N - w_p   (2.46-2.47)

The summary writes the motor balance as ``T_o = J_m theta_m'' + T``; with ``T`` the gear
output torque at the pinion it reaches the motor shaft divided by ``N``, which is what
we use. The gear deformation ``delta = theta_m/N - theta_p`` is a state driven by the
motor rate and the *pinion rate* fed back from the structure, so the drive never needs
absolute angles (the structure's rigid-body angle stays an exact integrator).

The reference does not print its block diagram; ours, connection by connection:

1. Tachometer on the motor shaft, k_t V·s/rad, amplified by k_f and filtered by
   tau_1: calibrated to the axis, the tachometer channel is ``w_t = (w_m / N) / (1 + tau_1 s)``
   rad/s. The tach voltage is ``k_f k_t w_m``; k_f k_t N = 734 V·s/rad is the command
   scale k_1 = 716.2 V·s/rad (12.5 V per deg/s: +-10 V for +-0.8 deg/s) to the table's
   rounding, so we form the rate error from the calibrated tach and the loop's DC gain is
   exactly 1 (k_f and k_t only scale the tach voltage and do not enter the dynamics).
2. Rate error ``e = w_r - w_t`` (rad/s at the axis) scaled by k_1 to volts.
3. Rate-loop compensator, PI built from the tau_2/tau_6 lead-lag with an integrator:
   ``C_r(s) = (1 + tau_2 s) / (tau_6 s)`` (V/V): integral action makes the DC gain 1.
4. Current command scaling k_s (V/V); current feedback k_c V/A; current-loop amplifier
   ``k_r (1 + tau_4 s) / (1 + tau_3 s)`` (lead) on the error ``k_s u - k_c i``. The table
   gives k_r in "V/s/V"; as a proportional gain (V/V) it closes the current loop at about
   150 Hz, which is what a current loop of this drive should do.
5. Power amplifier lag ``1 / (1 + tau_5 s)`` gives the armature voltage v_a.

Inputs ``rate_cmd`` (rad/s) and ``pinion_rate`` (rad/s, from the structure); outputs
``gear_torque`` (N·m on the structure at the pinion), ``tachometer`` (rad/s at the axis),
``current`` (A). The interconnection uses python-control's named signals.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING

import numpy as np

from antid.errors import AntidError

UNITS = {
    "k_1": "V·s/rad", "k_f": "1", "k_m": "N·m/A", "k_g": "N·m/rad", "k_b": "V·s/rad",
    "J_m": "N·m·s²", "k_s": "1", "R_a": "Ω", "k_t": "V·s/rad", "L_a": "H", "k_r": "V/V",
    "N": "1", "k_c": "V/A", "tau_1": "s", "tau_2": "s", "tau_3": "s", "tau_4": "s",
    "tau_5": "s", "tau_6": "s",
}

if TYPE_CHECKING:
    import control


@dataclass(frozen=True)
class DriveParams:
    """Drive parameters named as in Table 2.1 (values there are the defaults)."""

    k_1: float = 716.2
    k_f: float = 54.0
    k_m: float = 1.787
    k_g: float = 1.7e6
    k_b: float = 1.79
    J_m: float = 0.14
    k_s: float = 0.8
    R_a: float = 0.456
    k_t: float = 0.0384
    L_a: float = 0.011
    k_r: float = 80.0
    N: float = 354.0
    k_c: float = 0.1266
    tau_1: float = 0.00637
    tau_2: float = 0.094
    tau_3: float = 0.002
    tau_4: float = 0.00484
    tau_5: float = 0.0021
    tau_6: float = 0.7304

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise AntidError(f"drive parameter {f.name} must be a positive number, got {v!r}")

    @classmethod
    def from_mapping(cls, values: Mapping[str, object], where: str = "drive") -> "DriveParams":
        """Table 2.1 values overridden by ``values``; unknown keys are an error naming ``where``."""
        unknown = sorted(set(values) - {f.name for f in fields(cls)})
        if unknown:
            raise AntidError(f"{where}: unknown drive parameter {unknown[0]!r} "
                             f"(known: {', '.join(f.name for f in fields(cls))})")
        try:
            return cls(**{k: float(v) for k, v in values.items()})  # type: ignore[arg-type]
        except (TypeError, ValueError) as exc:
            raise AntidError(f"{where}: {exc}") from None

    def as_dict(self) -> dict[str, float]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


def drive_system(p: DriveParams) -> control.StateSpace:
    """The drive of the module docstring as one state space (7 states).

    Inputs ``["rate_cmd", "pinion_rate"]``, outputs ``["gear_torque", "tachometer", "current"]``.
    """
    import control  # python-control (and matplotlib) only when a model is built

    tf = control.tf
    blocks = [
        control.summing_junction(["rate_cmd", "-tachometer"], "rate_error", name="rate_sum"),
        control.tf2ss(tf([p.k_1 * p.tau_2, p.k_1], [p.tau_6, 0.0]), inputs="rate_error",
                      outputs="rate_ctrl", name="rate_pi"),
        control.summing_junction(["current_ref", "-current_fb"], "current_error", name="current_sum"),
        control.ss([], [], [], [[p.k_s]], inputs="rate_ctrl", outputs="current_ref", name="k_s"),
        control.ss([], [], [], [[p.k_c]], inputs="current", outputs="current_fb", name="k_c"),
        control.tf2ss(p.k_r * tf([p.tau_4, 1.0], [p.tau_3, 1.0]) * tf([1.0], [p.tau_5, 1.0]),
                      inputs="current_error", outputs="v_a", name="current_amp"),
        # armature (2.43) and motor (2.44-2.45): states i, w_m
        control.ss([[-p.R_a / p.L_a, -p.k_b / p.L_a], [p.k_m / p.J_m, 0.0]],
                   [[1.0 / p.L_a, 0.0], [0.0, -1.0 / (p.N * p.J_m)]],
                   [[1.0, 0.0], [0.0, 1.0]], 0.0, inputs=["v_a", "gear_torque"],
                   outputs=["current", "motor_rate"], states=["i", "w_m"], name="motor"),
        # reducer (2.46-2.47): state delta = theta_m/N - theta_p
        control.ss([[0.0]], [[1.0 / p.N, -1.0]], [[p.k_g]], 0.0, inputs=["motor_rate", "pinion_rate"],
                   outputs="gear_torque", states=["delta"], name="gear"),
        control.tf2ss(tf([1.0 / p.N], [p.tau_1, 1.0]), inputs="motor_rate", outputs="tachometer",
                      name="tach"),
    ]
    return control.interconnect(blocks, inputs=["rate_cmd", "pinion_rate"],
                                outputs=["gear_torque", "tachometer", "current"], name="drive")


def current_loop(p: DriveParams) -> control.TransferFunction:
    """Closed current loop, current reference (V, after k_s) to current (A), motor shaft held."""
    import control  # python-control (and matplotlib) only when a model is built

    amp = p.k_r * control.tf([p.tau_4, 1.0], [p.tau_3, 1.0]) * control.tf([1.0], [p.tau_5, 1.0])
    armature = control.tf([1.0], [p.L_a, p.R_a])
    return control.feedback(amp * armature, p.k_c)


def drive_natural_frequency(p: DriveParams, J_structure: float) -> float:
    """Two-inertia natural frequency of motor and structure on the gear spring, rad/s.

    ``w_d = sqrt(k_g (1 / (J_m N^2) + 1 / J_structure))``: the reference's rule is that this
    should be at least the structure's fundamental frequency.
    """
    return float(np.sqrt(p.k_g * (1.0 / (p.J_m * p.N**2) + 1.0 / J_structure)))
