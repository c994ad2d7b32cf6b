"""The ``--sensor-check LIMIT=VALUE`` and ``--long-record LIMIT=VALUE`` options of the commands that
run the monitor's core offline (``loco-vib analyze``, ``loco-vib score --reference``): one parser for
every table of the monitor's limits. Each table is a ``SpecLimits`` class (``PREFIX``, ``SPECS``);
an option takes exactly the monitor node's parameters of it (``sensor_check.*``:
``SENSOR_CHECK_SPECS``, ``long_record.*``: ``LONG_RECORD_SPECS``), so an option and a parameter take
the same names, ranges and errors."""
from dataclasses import dataclass

from loco_vib.monitor.long_record import LONG_RECORD_SPECS, LongRecordSettings
from loco_vib.monitor.sensor_check import SENSOR_CHECK_SPECS, SensorCheckSettings


@dataclass(frozen=True)
class LimitsOption:
    """One repeatable ``FLAG LIMIT=VALUE`` option; ``settings_class``: a SpecLimits subclass;
    ``parameters``: the monitor node's parameters of that table (its internal limits are not options:
    the node does not declare them); ``example``: shown in the help."""
    flag: str
    settings_class: type
    parameters: tuple
    example: str

    @property
    def dest(self):
        """The argparse destination: '--sensor-check' -> 'sensor_check'."""
        return self.flag.lstrip('-').replace('-', '_')

    def add_to(self, parser, note=''):
        """Add the option (a list of strings, default empty) to an argparse parser; ``note`` ends its help."""
        prefix = self.settings_class.PREFIX
        parser.add_argument(self.flag, metavar='LIMIT=VALUE', action='append', default=[], dest=self.dest,
                            help=f"a limit as the monitor node's {prefix}<LIMIT> parameter "
                                 f'(e.g. {self.example}; repeatable){note}')

    def parse(self, items):
        """The settings from the options' items (VALUE read as YAML, as ROS reads ``-p PREFIX.LIMIT:=VALUE``);
        a bad item is a CommandError naming the option and the limit."""
        import yaml

        from loco_vib.cli import CommandError
        from loco_vib.config.loader import yaml_load
        prefix = self.settings_class.PREFIX
        known = {s.name[len(prefix):] for s in self.parameters}
        values = {}
        for item in items:
            name, sep, text = item.partition('=')
            if not sep or name not in known:
                raise CommandError(f'{self.flag} {item!r}: need LIMIT=VALUE, LIMIT one of {", ".join(sorted(known))}')
            try:
                values[prefix + name] = yaml_load(text)
            except yaml.YAMLError:
                raise CommandError(f'{self.flag} {item!r}: the value is not readable YAML') from None
        try:
            return self.settings_class.from_parameters(values)
        except ValueError as exc:
            raise CommandError(f'{self.flag} {exc}') from None


SENSOR_CHECK = LimitsOption('--sensor-check', SensorCheckSettings, SENSOR_CHECK_SPECS, 'spike_k=20, enabled=false')
LONG_RECORD = LimitsOption('--long-record', LongRecordSettings, LONG_RECORD_SPECS, 'windows=0')
MONITOR_LIMITS = (SENSOR_CHECK, LONG_RECORD)


def add_monitor_limit_options(parser, note=''):
    """Both options, as analyze and score --reference take them."""
    for option in MONITOR_LIMITS:
        option.add_to(parser, note)


def monitor_limits_from_args(args):
    """{'sensor': SensorCheckSettings, 'long_record': LongRecordSettings} from parsed arguments: the
    MonitorSettings fields the options set."""
    return {'sensor': SENSOR_CHECK.parse(getattr(args, SENSOR_CHECK.dest)),
            'long_record': LONG_RECORD.parse(getattr(args, LONG_RECORD.dest))}
