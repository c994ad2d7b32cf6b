"""The ``--sensor-check LIMIT=VALUE`` option of the commands that run the monitor's core offline
(``loco-vib analyze``, ``loco-vib score --reference``): one parser for both, through the one table
of the sensor check's limits (``loco_vib.monitor.sensor_check.SENSOR_CHECK_SPECS``, the monitor
node's ``sensor_check.*`` parameters)."""

OPTION = '--sensor-check'


def add_sensor_check_option(parser, note=''):
    """Add the repeatable ``--sensor-check LIMIT=VALUE`` option (dest ``sensor_check``, a list) to
    an argparse parser; ``note`` ends its help text."""
    parser.add_argument(OPTION, metavar='LIMIT=VALUE', action='append', default=[],
                        help='a sensor-check limit, as the monitor node\'s sensor_check.<LIMIT> parameter '
                             '(e.g. spike_k=20, enabled=false; repeatable)' + note)


def sensor_check_from_args(items):
    """SensorCheckSettings from the --sensor-check LIMIT=VALUE options (VALUE read as YAML, as ROS reads
    ``-p sensor_check.LIMIT:=VALUE``); a bad one is a CommandError naming the option and the limit."""
    import yaml

    from loco_vib.cli import CommandError
    from loco_vib.config.loader import yaml_load
    from loco_vib.monitor.sensor_check import SENSOR_CHECK_PREFIX, SENSOR_CHECK_SPECS, SensorCheckSettings
    known = {s.name[len(SENSOR_CHECK_PREFIX):] for s in SENSOR_CHECK_SPECS}
    values = {}
    for item in items:
        name, sep, text = item.partition('=')
        if not sep or name not in known:
            raise CommandError(f'{OPTION} {item!r}: need LIMIT=VALUE, LIMIT one of {", ".join(sorted(known))}')
        try:
            values[SENSOR_CHECK_PREFIX + name] = yaml_load(text)
        except yaml.YAMLError:
            raise CommandError(f'{OPTION} {item!r}: the value is not readable YAML') from None
    try:
        return SensorCheckSettings.from_parameters(values)
    except ValueError as exc:
        raise CommandError(f'{OPTION} {exc}') from None
