"""`loco-vib sim [--axles N] [--ros-args ...]`: run the ROS 2 simulator node (same as `ros2 run loco_vib
simulator`), or N axle simulators of one locomotive under /axle1 ... /axleN (loco_vib.ros.multi_axle)."""
HELP = 'Run the ROS 2 simulator node loco_vib_simulator (accelerations, shaft speeds, /clock, /diagnostics)'


def register(parser):
    parser.add_argument('--axles', type=int, default=None, metavar='N',
                        help='run N axle simulators in one process, namespaces /axle1 ... /axleN, sharing the '
                             'machine config and the modal bases (default: one node, no namespace)')
    parser.add_argument('--seed', type=int, default=0,
                        help='with --axles: axle i gets seed SEED + i - 1 unless its parameters set one')
    parser.add_argument('--namespace', default='', metavar='NS',
                        help='with --axles: the axles run under NS/axle1 ... (default: /axle1 ...)')
    parser.epilog = ('ROS arguments follow --ros-args, e.g. `loco-vib sim --ros-args -p speed_rpm:=2500.0 '
                     '-r __ns:=/axle1 --params-file config/simulator.yaml`. With --axles, a params file entry '
                     '/axle2/loco_vib_simulator sets axle 2 alone (faults, seed), /** all axles.')


def run(args):
    if args.axles is not None:
        from loco_vib.ros.multi_axle import main as multi_main
        return multi_main(['loco-vib-sim', *args.ros_args], args.axles, seed=args.seed, namespace=args.namespace)
    from loco_vib.ros.simulator_node import main
    return main(['loco-vib-sim', *args.ros_args])
