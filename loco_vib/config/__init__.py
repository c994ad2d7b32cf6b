"""Machine description (YAML) → validated dataclasses. No ROS import."""
from .loader import ConfigError, default_config_path, load_config, parse_config  # noqa: F401
from .schema import MachineConfig  # noqa: F401
