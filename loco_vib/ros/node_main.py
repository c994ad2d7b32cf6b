"""Start-up shared by the loco_vib nodes: one-line errors for bad start-up input, exit code 2."""
import sys

import rclpy.exceptions

PARAMETER_EXCEPTIONS = (rclpy.exceptions.InvalidParameterValueException,
                        rclpy.exceptions.InvalidParameterTypeException,
                        rclpy.exceptions.ParameterException)


class StartupError(Exception):
    """Bad configuration at start-up: reported as one line, exit code 2."""


def construct_node(prog, factory):
    """``factory()`` → node, or None after printing why (a refused parameter or a StartupError).

    The caller returns exit code 2 when None comes back.
    """
    try:
        return factory()
    except StartupError as exc:
        print(f'{prog}: {exc}', file=sys.stderr)
    except PARAMETER_EXCEPTIONS as exc:
        print(f'{prog}: refused parameter: {" ".join(str(exc).split())}', file=sys.stderr)
    return None
