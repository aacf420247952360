"""A stand-in for `floe bench --scene FILE --duration D --threads N --runs 1`
(which is being added to floe), used by compare.sh only when FLOE_STANDIN=1.
It runs `$FLOE run` on a copy of the scene and turns stats.jsonl into the one
JSON line `floe bench --scene` is to print (the keys of
run_splishsplash.py's line, program "floe").

  floe_bench_standin.py FLOE SCENE.toml DURATION THREADS

Frames: every 0.1 s, where floe fits its steps between frames; with a
dt_max that does not divide 0.1 s (3 ms), floe would shorten every step to
fit (34 steps of 2.94 ms), so frames come every whole number of steps near
0.033 s instead and `max_speed` takes the frame nearest each 0.1 s mark.
wall_s sums stats.jsonl's wall_ms (wall time between frames, which
includes writing the frame: good enough for testing this script, not for
a benchmark).
"""
import json
import math
import os
import re
import subprocess
import sys
import tempfile

floe, scene, duration, threads = sys.argv[1], sys.argv[2], float(sys.argv[3]), int(sys.argv[4])
text = open(scene).read()


def key(name):
    m = re.search(rf"^{name}\s*=\s*([0-9.eE+-]+)", text, re.M)
    return float(m.group(1)) if m else None


dt_max = key("dt_max") or 0.005
per_frame = 0.1
if abs(0.1 / dt_max - round(0.1 / dt_max)) > 1e-6:
    per_frame = dt_max * max(1, round(0.1 / 3 / dt_max))  # whole steps, ~0.033 s
frames = int(math.ceil(duration / per_frame - 1e-6))  # at least DURATION
for k, v in (("frame_rate", repr(1.0 / per_frame)), ("frames", str(frames))):
    text, n = re.subn(rf"^{k}\s*=.*$", f"{k} = {v}", text, flags=re.M)
    if n == 0:
        text = text.replace("[simulation]\n", f"[simulation]\n{k} = {v}\n", 1)
work = tempfile.mkdtemp(prefix="floe-standin-")
path = os.path.join(work, "scene.toml")
open(path, "w").write(text)
out = os.path.join(work, "out")
subprocess.run([floe, "run", path, "--out", out, "--force", "--threads", str(threads)],
               check=True, stdout=subprocess.DEVNULL)
rows = [json.loads(line) for line in open(os.path.join(out, "stats.jsonl"))]
run = rows[1:]
steps = sum(r["steps"] for r in run)
wall = sum(r["wall_ms"] for r in run) / 1e3
simulated = rows[-1]["time"]
marks = [0.1 * k for k in range(int(math.floor(simulated / 0.1 + 1e-6)) + 1)]
speeds = []
for m in marks:
    r = min(rows, key=lambda r: abs(r["time"] - m))
    speeds.append([round(r["time"], 6), r["max_speed"]])
print(json.dumps({
    "program": "floe",
    "particles": rows[0]["liquid"],
    "steps": steps,
    "simulated_s": round(simulated, 6),
    "wall_s": wall,
    "ms_per_step": 1e3 * wall / steps,
    "s_per_simulated_s": wall / simulated,
    "pressure_iterations": sum(r["solver_iterations"] * r["steps"] for r in run) / steps,
    "divergence_iterations": sum(r["divergence_iterations"] * r["steps"] for r in run) / steps,
    "max_speed": speeds,
}), flush=True)
