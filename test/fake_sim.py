"""Test-only stand-in for ``loco_vib.sim.integrator.TransmissionSimulator`` (same public API).

Loaded by the simulator node when ``LOCO_VIB_FAKE_SIM=1`` (or a path to this file) is set, so the
ROS plumbing can be tested without the finite-element core. The signal is a closed form the tests
can check independently: every point carries a gear-mesh tone at z1 * n_motor / 60 Hz (z1 =
PINION_TEETH) plus random noise scaled by ``excitation.random_force_n``; the motor speed ramps to the
set-point at ``speed_ramp_rpm_per_s``; the shaft angles restart at 0 on reset().

Test hooks (environment of the node process):
  LOCO_VIB_FAKE_DIVERGE_AT_BLOCK=k  -- the k-th call of step_block (0-based) raises IntegratorDiverged once
  LOCO_VIB_FAKE_BLOCK_COST_S=x      -- each step_block sleeps x seconds (to make the node fall behind)
"""
import math
import os
import time

import numpy as np

from loco_vib.sim.block import IntegratorDiverged, SampleBlock
from loco_vib.sim.settings import SimulationSettings

PINION_TEETH = 23
GEAR_TEETH = 107
MESH_AMPLITUDE_M_S2 = 5.0
NOISE_PER_N = 1e-3  # m/s² rms per N of random force


class TransmissionSimulator:
    points = ['bearing_left', 'bearing_right', 'wheel_left', 'wheel_right']
    shaft_names = ['motor_shaft', 'axle']

    def __init__(self, sample_rate_hz=20000.0, seed=0):
        self.sample_rate_hz = float(sample_rate_hz)
        self.settings = SimulationSettings()
        self._seed = seed
        self._calls = 0
        self._t_s = 0.0
        self._n_samples = 0
        self._diverge_at = int(os.environ.get('LOCO_VIB_FAKE_DIVERGE_AT_BLOCK', '-1'))
        self._cost_s = float(os.environ.get('LOCO_VIB_FAKE_BLOCK_COST_S', '0'))
        self.resets = 0
        self.reset(seed)
        self._speed_rpm = self.settings['speed_rpm']

    @classmethod
    def from_config_file(cls, path, sample_rate_hz=20000.0, seed=0):
        # The package default may not exist while the core is being written; other paths must.
        if path and not os.path.exists(path) and os.path.basename(path) != 'crh_default.yaml':
            raise FileNotFoundError(f'config file not found: {path}')
        return cls(sample_rate_hz=sample_rate_hz, seed=seed)

    def apply_settings(self, settings):
        self.settings = settings

    def reset(self, seed=None):
        if seed is not None:
            self._seed = seed
        self._rng = np.random.default_rng(self._seed)
        self._angle = {name: 0.0 for name in self.shaft_names}
        self._speed_rpm = self.settings['speed_rpm']
        self.resets += 1

    def step_block(self, n):
        call = self._calls
        self._calls += 1
        if self._cost_s:
            time.sleep(self._cost_s)
        if call == self._diverge_at:
            raise IntegratorDiverged(f'fake divergence at block call {call}')
        fs = self.sample_rate_hz
        target = self.settings['speed_rpm']
        ramp = self.settings['speed_ramp_rpm_per_s']
        k = np.arange(1, n + 1)
        step = ramp / fs
        if target >= self._speed_rpm:
            rpm = np.minimum(self._speed_rpm + step * k, target)
        else:
            rpm = np.maximum(self._speed_rpm - step * k, target)
        rpm = np.concatenate(([self._speed_rpm], rpm[:-1]))
        omega = rpm * 2 * math.pi / 60.0
        angle = self._angle['motor_shaft'] + np.concatenate(([0.0], np.cumsum(omega[:-1]) / fs))
        ratio = PINION_TEETH / GEAR_TEETH
        axle_angle = self._angle['axle'] + (angle - angle[0]) * ratio
        mesh = MESH_AMPLITUDE_M_S2 * np.sin(PINION_TEETH * angle)
        noise_rms = NOISE_PER_N * self.settings['excitation.random_force_n']
        accel = {}
        for i, p in enumerate(self.points):
            a = np.empty((n, 3))
            a[:, 0] = 0.2 * mesh
            a[:, 1] = 0.5 * mesh
            a[:, 2] = mesh * (1.0 + 0.1 * i)
            a += noise_rms * self._rng.standard_normal((n, 3))
            accel[p] = a
        torque = self.settings['torque_nm']
        blk = SampleBlock(
            t0_s=self._n_samples / fs, sample_rate_hz=fs, accel=accel,
            shaft_angle_rad={'motor_shaft': angle, 'axle': axle_angle},
            shaft_speed_rad_s={'motor_shaft': omega, 'axle': omega * ratio},
            shaft_torque_nm={'motor_shaft': np.full(n, torque), 'axle': np.full(n, torque / ratio)},
            faults=[dict(f, onset_s=0.0) for f in self.settings.active_faults()],
            excitation={'random_force_n': self.settings['excitation.random_force_n'],
                        'track_irregularity': self.settings['excitation.track_irregularity']})
        self._speed_rpm = rpm[-1] + (min(step, abs(target - rpm[-1])) * (1 if target > rpm[-1] else -1))
        self._angle = {'motor_shaft': angle[-1] + omega[-1] / fs, 'axle': axle_angle[-1] + omega[-1] * ratio / fs}
        self._n_samples += n
        return blk
