"""`loco-vib monitor [--ros-args ...]`: run the ROS 2 condition-monitoring node (= `ros2 run loco_vib monitor`)."""
HELP = 'Run the ROS 2 condition-monitoring node loco_vib_monitor (band detection on /diagnostics)'


def register(parser):
    parser.epilog = ('ROS arguments follow --ros-args, e.g. `loco-vib monitor --ros-args -p '
                     "points:='[bearing_left, wheel_left]' -p false_alarm_probability:=1e-4 -p speed_rpm:=3200.0`. "
                     'Parameters: points, window_s, update_period_s, false_alarm_probability, speed_rpm, axis, config, '
                     'demod_band, slip_tolerance, persistence_k, persistence_n, baseline_windows, stale_timeout_s, '
                     'publish_spectra, baseline_file, bearing_resonance_hz, resonance_bandwidth_hz, bearing.*, gear.*, '
                     'thresholds.<band>.warn|alarm.')


def run(args):
    from loco_vib.ros.monitor_node import main
    return main(['loco-vib-monitor', *args.ros_args])
