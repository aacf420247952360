"""Run SPlisHSPlasH (the pySPlisHSPlasH 2.19.0 wheel) on a scene without GUI
for DURATION simulated seconds and print ONE JSON line:

  {"program": LABEL, "particles": N, "steps": S, "simulated_s": D,
   "wall_s": W, "ms_per_step": .., "s_per_simulated_s": ..,
   "pressure_iterations": .., "divergence_iterations": ..,
   "max_speed": [[t, v], ...]}

the same keys as `floe bench --scene`. `max_speed` is the fastest fluid
particle (m/s) at t = 0 and at the end of the step nearest each multiple
of 0.1 s (the first to come within half a step of it; its time is given).

  run_splishsplash.py SCENE.json DURATION LABEL [--threads N] [--positions OUT.npy]

Timing: W is the sum of SPlisHSPlasH's own "SimStep" timer, which brackets
exactly TimeStep::step() (neighbour search and z-sort, both DFSPH solves,
the non-pressure forces, integration) and nothing else: not the scene set-up,
not the boundary's volume-map or sampling set-up (done in runSimulation's
deferredInit, before the first step, where a perf_counter around Python's
callbacks cannot separate it from step 1), not the per-0.1 s readout (in
the step callback, outside the timer). A perf_counter cross-check over
steps 2..S (callback to callback, readout subtracted) goes to stderr.

The step count is ours: the callback stops the run (STOP_AT) after
round(DURATION / h) steps with cflMethod 0, or at the first step that
reaches DURATION with its CFL step.

--threads N sets OMP_NUM_THREADS before the library loads (OpenMP reads
it once). --positions writes the fluid particles' t = 0 positions
(float64 array N x 3, SPlisHSPlasH's own order) before the first step;
with DURATION 0 the script stops there. SPlisHSPlasH keeps its boundary
sampling and volume map in Cache/ beside the scene file (it uses the cache
when the model file and the map's settings are unchanged).
"""
import argparse
import json
import os
import sys
import tempfile
import time

ap = argparse.ArgumentParser()
ap.add_argument("scene")
ap.add_argument("duration", type=float)
ap.add_argument("label")
ap.add_argument("--threads", type=int)
ap.add_argument("--positions")
args = ap.parse_args()
if args.threads:
    os.environ["OMP_NUM_THREADS"] = str(args.threads)

import numpy as np  # noqa: E402
import pysplishsplash as sph  # noqa: E402

scene = os.path.abspath(args.scene)
duration = args.duration
out = tempfile.mkdtemp(prefix="splishsplash-")

# SPlisHSPlasH logs to stdout; keep our stdout for the one JSON line.
saved = os.dup(1)
log = os.open(os.path.join(out, "log.txt"), os.O_WRONLY | os.O_CREAT)
os.dup2(log, 1)

base = sph.Exec.SimulatorBase()
# stopAt is a placeholder (needed without GUI); the callback ends the run.
base.init(useGui=False, outputDir=out, sceneFile=scene, stopAt=2.0 * duration + 1.0,
          initialPause=False)


def fluid_velocities():
    fm = sph.Simulation.getCurrent().getFluidModel(0)
    n = fm.numActiveParticles()
    return np.array(fm.getFieldBuffer("velocity"), copy=True)[:n]


state = {"steps": 0, "pit": 0, "dit": 0, "mark": 1, "cb_end": None, "between": 0.0, "readout": 0.0}
max_speed = []
fixed_steps = None


def step_done():
    t0 = time.perf_counter()
    if state["cb_end"] is not None:
        state["between"] += t0 - state["cb_end"]
    sim = sph.Simulation.getCurrent()
    tm = sph.TimeManager.getCurrent()
    ts = sim.getTimeStep()
    state["steps"] += 1
    state["pit"] += ts.getValueInt(sph.TimeStepDFSPH.SOLVER_ITERATIONS)
    state["dit"] += ts.getValueInt(sph.TimeStepDFSPH.SOLVER_ITERATIONS_V)
    t = tm.getTime()
    # The step nearest the mark (the next step, of about h, would be farther).
    if t >= 0.1 * state["mark"] - 0.5 * tm.getTimeStepSize() - 1e-6:
        v = fluid_velocities()
        max_speed.append([round(float(t), 6), float(np.sqrt((v * v).sum(axis=1).max()))])
        state["mark"] += 1
    done = (state["steps"] >= fixed_steps) if fixed_steps else (t >= duration - 1e-5)
    if done:
        # timeStepNoGUI returns False once 0 < STOP_AT < time: the loop ends.
        base.setValueFloat(base.STOP_AT, 1e-9)
    t1 = time.perf_counter()
    state["readout"] += t1 - t0
    state["cb_end"] = t1


base.setTimeStepCB(step_done)
base.initSimulation()
sim = sph.Simulation.getCurrent()
fm = sim.getFluidModel(0)
n = fm.numActiveParticles()
if sim.getValueInt(sim.CFL_METHOD) == 0:
    h = sph.TimeManager.getCurrent().getTimeStepSize()
    fixed_steps = int(round(duration / h))
x0 = np.array(fm.getFieldBuffer("position"), copy=True)[:n].astype(np.float64)
if args.positions:
    np.save(args.positions, x0)
if duration == 0:
    os.dup2(saved, 1)
    os._exit(0)
v0 = fluid_velocities()
max_speed.append([0.0, float(np.sqrt((v0 * v0).sum(axis=1).max()))])

base.runSimulation()

timers = {v.name: v for v in sph.Utilities.Timing.m_averageTimes.values()}
step_timer = timers["SimStep"]
sys.stdout.flush()
os.dup2(saved, 1)

steps = state["steps"]
if step_timer.counter != steps:
    sys.exit(f"SimStep timer counted {step_timer.counter} steps, the callback {steps}")
wall = step_timer.totalTime / 1e3
simulated = float(sph.TimeManager.getCurrent().getTime())
print(json.dumps({
    "program": args.label,
    "particles": n,
    "steps": steps,
    "simulated_s": round(simulated, 6),
    "wall_s": wall,
    "ms_per_step": 1e3 * wall / steps,
    "s_per_simulated_s": wall / simulated,
    "pressure_iterations": state["pit"] / steps,
    "divergence_iterations": state["dit"] / steps,
    "max_speed": max_speed,
}), flush=True)
if steps > 1:
    # perf_counter over steps 2..S, callback end to next callback start.
    own = step_timer.totalTime / step_timer.counter
    print(f"{args.label}: perf_counter {1e3 * state['between'] / (steps - 1):.3f} ms/step over steps 2..{steps}, "
          f"SimStep {own:.3f} ms/step; readout {1e3 * state['readout']:.1f} ms in all (not timed)",
          file=sys.stderr)
os._exit(0)  # skip SPlisHSPlasH's own timer dump at exit
