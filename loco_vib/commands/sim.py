"""`loco-vib sim [--ros-args ...]`: run the ROS 2 simulator node (same as `ros2 run loco_vib simulator`)."""
HELP = 'Run the ROS 2 simulator node loco_vib_simulator (accelerations, shaft speeds, /clock, /diagnostics)'


def register(parser):
    parser.epilog = ('ROS arguments follow --ros-args, e.g. `loco-vib sim --ros-args -p speed_rpm:=2500.0 '
                     '-r __ns:=/axle1 --params-file config/simulator.yaml`.')


def run(args):
    from loco_vib.ros.simulator_node import main
    return main(['loco-vib-sim', *args.ros_args])
