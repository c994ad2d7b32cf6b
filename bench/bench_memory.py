"""Memory of long-running nodes: the simulator (speed changed twice) and a looping replay, as processes.

Both run for SECONDS on ROS domain 75. Each RSS (/proc/<pid>/status VmRSS) is sampled every 10 s.
The baseline, measured in the same run, is each process's RSS after warm-up. Reported: that
baseline, the final RSS and their ratio, and the growth rate over the second half of the run. The
speed changes (re-basings) come in the first half, so the second half is
steady state, where a leak shows as a steady rate.
Run: python -m bench.bench_memory   (BENCH_MEMORY_SECONDS to change the length, default 120)
"""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

SECONDS = float(os.environ.get('BENCH_MEMORY_SECONDS', '120'))
DOMAIN = 75 + int(os.environ.get('LOCO_VIB_TEST_DOMAIN_OFFSET', '0'))
WARMUP_S = 15.0
SAMPLE_S = 10.0


def _rss_mb(pid):
    for line in open(f'/proc/{pid}/status'):
        if line.startswith('VmRSS'):
            return int(line.split()[1]) / 1024.0
    return float('nan')


def run():
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    bindir = os.path.dirname(sys.executable)
    sample_bag = Path(__file__).resolve().parents[1] / 'bags' / 'sample'
    procs = {
        'simulator': subprocess.Popen([os.path.join(bindir, 'simulator')], env=env,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL),
        'replay --loop (rate 4)': subprocess.Popen([os.path.join(bindir, 'loco-vib'), 'replay', str(sample_bag),
                                                    '--loop', '--rate', '4'], env=env,
                                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL),
    }
    samples = {k: [] for k in procs}
    try:
        time.sleep(WARMUP_S)
        t0 = time.monotonic()
        steer = [(20.0, 2400.0), (40.0, 3200.0)]         # steered in the first half only
        while time.monotonic() - t0 < SECONDS:
            t = time.monotonic() - t0
            for name, p in procs.items():
                if p.poll() is not None:
                    raise RuntimeError(f'{name} exited with {p.returncode}')
                samples[name].append((t, _rss_mb(p.pid)))
            while steer and t >= steer[0][0]:
                _, rpm = steer.pop(0)
                subprocess.run([os.path.join(bindir, 'loco-vib'), 'param', 'set', '/loco_vib_simulator', 'speed_rpm',
                                str(rpm)], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=30)
            time.sleep(SAMPLE_S)
    finally:
        for p in procs.values():
            p.send_signal(signal.SIGINT)
        for p in procs.values():
            try:
                p.wait(15)
            except subprocess.TimeoutExpired:
                p.kill()
    rows = []
    for name, s in samples.items():
        base, final = s[0][1], s[-1][1]
        half = [x for x in s if x[0] >= s[-1][0] / 2]
        rate = (half[-1][1] - half[0][1]) / max(half[-1][0] - half[0][0], 1e-9) * 60.0
        rows.append({'process': name, 'rss_after_warmup_mb': base, 'rss_final_mb': final, 'ratio': final / base,
                     'growth_second_half_mb_per_min': rate, 'seconds': s[-1][0]})
        print(f'   {name}: RSS {base:.1f} MB after warm-up (baseline) -> {final:.1f} MB after {s[-1][0]:.0f} s '
              f'(ratio {final / base:.3f}); growth over the second half {rate:+.2f} MB/min')
    return rows


if __name__ == '__main__':
    run()
