"""Simulation time on a real ROS graph (domain 81): the simulator drives /clock, a node started with
`use_sim_time:=true` follows it. The simulator runs at 3× real time (the test double, so that the
pace is cheap), so simulation time and wall time drift apart and the two clocks can be told apart."""
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rosgraph_msgs.msg import Clock

from ros_harness import RELIABLE_QOS, RosGraph

NS = 1_000_000_000


def _ns(stamp):
    return stamp.sec * NS + stamp.nanosec


def _monitor_arrays(collector):
    return [m for m in collector.messages if any(s.name.startswith('loco_vib_monitor: ') for s in m.status)]


def _simulator_arrays(collector):
    return [m for m in collector.messages if any(s.name == 'loco_vib_simulator: realtime' for s in m.status)]


@pytest.mark.ros
def test_monitor_with_use_sim_time_stamps_its_diagnostics_on_the_simulators_clock():
    with RosGraph(domain_id=81) as g:
        clock = g.subscribe('/clock', Clock, qos=RELIABLE_QOS)
        diag = g.subscribe('/diagnostics', DiagnosticArray, qos=RELIABLE_QOS)
        sim = g.start(['simulator', '--ros-args', '-p', 'publish_clock:=true', '-p', 'real_time_factor:=3.0'],
                      env={'LOCO_VIB_FAKE_SIM': '1'}, name='simulator')
        mon = g.start(['monitor', '--ros-args', '-p', 'use_sim_time:=true', '-p', 'points:=[bearing_left]'],
                      name='monitor')
        g.wait_for_node('/loco_vib_monitor', timeout=30, process=mon)
        clock.wait_for(1, timeout=60, process=sim)
        # simulation time starts at the wall time of the first block and runs 3× faster: wait until it leads
        g.wait_until(lambda: _ns(clock.messages[-1].clock) - time.time_ns() > 4 * NS, 30,
                     'simulation time 4 s ahead of the wall clock', process=sim)
        n = len(_monitor_arrays(diag))
        g.wait_until(lambda: len(_monitor_arrays(diag)) >= n + 2, 30, 'monitor diagnostics', process=mon)
        latest = _monitor_arrays(diag)[-1]
        stamp = _ns(latest.header.stamp)
        sim_now = _ns(clock.messages[-1].clock)
        wall_now = time.time_ns()
        assert abs(stamp - sim_now) < 1.5 * NS          # on the simulation clock (3 s of it per wall second)
        assert stamp - wall_now > 3 * NS                # not on the wall clock
        # the simulator itself (use_sim_time false) stamps its own diagnostics with its node clock: a fresh
        # status (1 Hz of wall time; the executor thread that sends it competes with the stream threads)
        n = len(_simulator_arrays(diag))
        g.wait_until(lambda: len(_simulator_arrays(diag)) >= n + 1, 30, 'a simulator realtime status', process=sim)
        assert abs(_ns(_simulator_arrays(diag)[-1].header.stamp) - time.time_ns()) < 3 * NS
        assert mon.stop() == 0, mon.stderr
        assert sim.stop() == 0, sim.stderr
