"""Run SPlisHSPlasH (the pySPlisHSPlasH wheel) on a scene without GUI and
print one line, under a label: particles, steps, ms per step, seconds per simulated second
and the solver iterations, from SPlisHSPlasH's own timers (the simulation
steps only, not the set-up)."""
import os
import re
import sys
import tempfile

import pysplishsplash as sph

scene, stop, label = sys.argv[1], float(sys.argv[2]), sys.argv[3]
out = tempfile.mkdtemp(prefix="splishsplash-")
log = os.path.join(out, "log.txt")
# SPlisHSPlasH prints its timers to stdout at exit: catch them in a file.
fd = os.open(log, os.O_WRONLY | os.O_CREAT)
saved = os.dup(1)
os.dup2(fd, 1)
base = sph.Exec.SimulatorBase()
base.init(useGui=False, outputDir=out, sceneFile=scene, stopAt=stop)
base.run()
sys.stdout.flush()
os.dup2(saved, 1)
text = open(log).read()


def number(pattern):
    m = re.search(pattern + r":\s*([0-9.eE+-]+)", text)
    if not m:
        sys.exit(f"no '{pattern}' in SPlisHSPlasH's output ({log})")
    return float(m.group(1))


particles = int(number("Number of fluid particles"))
step_sum = number("Time sum: SimStep")
step_avg = number("Average time: SimStep")
dt = number("Average number: Time step size")
simulated = number("Total number: Time step size")
steps = round(step_sum / step_avg)
print(
    f"{label} particles {particles} steps {steps} ms/step {step_avg:.2f} "
    f"dt_ms {dt * 1e3:.2f} s_per_simulated_s {step_sum / 1e3 / simulated:.2f} "
    f"pressure_it {number('Average number: DFSPH - iterations'):.2f} "
    f"divergence_it {number('Average number: DFSPH - iterationsV'):.2f}"
)
