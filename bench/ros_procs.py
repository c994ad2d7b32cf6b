"""Node processes for the ROS benchmarks: their environment on a private localhost domain, and a
stop by PID (SIGINT, then SIGKILL after a timeout)."""
import os
import signal
import subprocess
import sys


def ros_env(domain_id):
    """os.environ for a child node on ROS domain ``domain_id``, discovery limited to localhost."""
    venv = os.path.dirname(os.path.dirname(sys.executable))
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               AMENT_PREFIX_PATH=os.environ.get('AMENT_PREFIX_PATH') or venv, PYTHONUNBUFFERED='1')
    env.pop('ROS_LOCALHOST_ONLY', None)
    return env


def stop(proc, timeout=20):
    """SIGINT (a clean shutdown: the recorder closes its bag), SIGKILL after ``timeout`` s; the exit code."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode
