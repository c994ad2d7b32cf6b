"""`loco-vib diag` line format on real diagnostic_msgs messages (the ROS tests in test_simulator_node
run the command against live nodes). Level names are checked against the message definition's own
constants (DiagnosticStatus.OK/WARN/ERROR/STALE), and diag must read the one level table."""
import pytest
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from loco_vib.commands.diag import DEFAULT_KEYS, format_status
from loco_vib.topics import cdr

NAMES = ('OK', 'WARN', 'ERROR', 'STALE')


def status(level, name='loco_vib_simulator: realtime', message='late', hardware_id='', **values):
    st = DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id)
    st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
    return st


@pytest.mark.parametrize('name', NAMES)
def test_level_names_are_the_message_definitions(name):
    line = format_status(status(getattr(DiagnosticStatus, name)), DEFAULT_KEYS)
    assert line == f'{name:5s} loco_vib_simulator: realtime: late'


def test_keys_hardware_id_and_unknown_level():
    st = status(DiagnosticStatus.WARN, hardware_id='/axle1/loco_vib_simulator', overruns=3, cpu_percent_one_core=41.5,
                not_shown='x')
    assert format_status(st, DEFAULT_KEYS) == ('WARN  loco_vib_simulator: realtime: late  overruns=3 '
                                               'cpu_percent_one_core=41.5  [/axle1/loco_vib_simulator]')
    assert format_status(st, DEFAULT_KEYS, all_keys=True).endswith('overruns=3 cpu_percent_one_core=41.5 not_shown=x'
                                                                   '  [/axle1/loco_vib_simulator]')
    # the hardware id is left out when it is just /<node name>
    assert format_status(status(DiagnosticStatus.OK, hardware_id='/loco_vib_simulator'), ()) == \
        'OK    loco_vib_simulator: realtime: late'
    # a level outside 0..3 is shown as it came
    assert format_status(status(b'\x07'), ()) == "b'\\x07' loco_vib_simulator: realtime: late"


def test_diag_reads_the_one_level_table(monkeypatch):
    """diag keeps no table of its own: a name changed in loco_vib.topics.cdr shows up in its lines."""
    monkeypatch.setitem(cdr.DIAGNOSTIC_LEVELS, 1, 'WARNG')
    assert format_status(status(DiagnosticStatus.WARN), ()).startswith('WARNG loco_vib_simulator')
