"""The value the integrator hands to its consumers (ROS node, `loco-vib simulate`, tests).

Axis convention (used everywhere in loco_vib): x = axial (along the axle, left→right), y = lateral
(horizontal, perpendicular to the axle), z = vertical (up). Published accelerations are (axial,
lateral, vertical) = (x, y, z), in m/s².
"""
from dataclasses import dataclass, field

import numpy as np


@dataclass
class SampleBlock:
    """One block of output samples at a fixed rate.

    t0_s: simulation time of the first sample, s (samples are at t0_s + k / sample_rate_hz).
    accel: measurement point name -> (n, 3) float array of (axial, lateral, vertical) acceleration, m/s².
    shaft_angle_rad / shaft_speed_rad_s / shaft_torque_nm: shaft name ('motor_shaft', 'axle') -> (n,)
        arrays: angle (rad, unwrapped), spin speed (rad/s), applied torque (N·m).
    contact_forces: name -> (n,) arrays of contact forces in N at the samples' instants (those of ``accel``):
        '<bearing>.vertical' the rollers' vertical load, '<wheel>.normal' the rail's force on the wheel (with
        the random force), 'mesh' the mesh force (for tests and diagnostics).
    faults: the active faults as ground truth: list of dicts {kind, point, severity..., onset_s}.
    excitation: the active excitation settings (random force, track irregularity, ...).
    published: point -> False when the sensor chain drops that point's message (dropout, lost block);
        a missing point is published.
    stamp_offset_ns: point -> shift of that point's stamps, ns (DAQ clock skew); missing = 0.
    sensor_faults: the active sensor/data faults as ground truth (dicts like ``faults``, with onset_s).
    sensor_state: point -> {model, sensitivity_error, ...}: the sensor chain drawn for this run.
    """

    t0_s: float
    sample_rate_hz: float
    accel: dict
    shaft_angle_rad: dict
    shaft_speed_rad_s: dict
    shaft_torque_nm: dict
    contact_forces: dict = field(default_factory=dict)
    faults: list = field(default_factory=list)
    excitation: dict = field(default_factory=dict)
    published: dict = field(default_factory=dict)
    stamp_offset_ns: dict = field(default_factory=dict)
    sensor_faults: list = field(default_factory=list)
    sensor_state: dict = field(default_factory=dict)

    @property
    def size(self) -> int:
        return len(next(iter(self.shaft_speed_rad_s.values())))

    @property
    def times_s(self) -> np.ndarray:
        return self.t0_s + np.arange(self.size) / self.sample_rate_hz


class IntegratorDiverged(RuntimeError):
    """Raised by the integrator when a block produced NaN/inf or a runaway amplitude.

    The integrator's state is left untouched at the start of the failed block; the caller recovers
    with ``reset()`` (back to the static equilibrium).
    """
