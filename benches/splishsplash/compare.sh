#!/usr/bin/env bash
# floe and SPlisHSPlasH side by side on one dam break: a column of 9,826
# particles (radius 0.025 m, 17 x 34 x 17 on floe's lattice, centres
# 0.025 ... 0.825 x 1.675 x 0.825 m) in a 3.4 x 2.125 x 0.85 m tank, DFSPH
# at the same tolerances (density 0.05%, divergence 0.1%, 2 to 100
# iterations), XSPH 0.02 and no other viscosity in both.
#
#   benches/splishsplash/compare.sh                        # RUNS=5, 0.5 s
#   RUNS=1 DURATION=0.2 THREADS=2 benches/splishsplash/compare.sh
#
# Runs, in RUNS alternating rounds (floe, SPlisHSPlasH with boundary
# particles [Akinci et al. 2012], SPlisHSPlasH with volume maps [Bender et
# al. 2019]), on 1 and 2 threads (THREADS="1 2"):
#   - each program's own CFL step (0.4 d / |v|, at most 5 ms): seconds
#     per simulated second;
#   - fixed 2 ms and 3 ms steps (SPlisHSPlasH cflMethod 0; floe
#     `bench --scene --dt`, every step exactly that long): ms per step.
# It fails unless both programs start from the same positions (1e-6 m),
# and says where a program's fastest speed per 0.1 s is more than 10% off
# floe's (exit status 3, after the tables). The default 0.5 s is the
# column's collapse and the run to the far wall; from about 0.6 s the
# wave breaks there, and the fastest particle is one drop of its spray:
# over 1 s SPlisHSPlasH's own fastest speed at 0.9 s spreads by 35% from
# one run to the next (7.7 to 10.3 m/s with volume maps, 2 threads), so
# a 10% check says nothing there. Timings: floe's are `floe bench --scene`'s; SPlisHSPlasH's its
# own "SimStep" timer (the time steps only; see run_splishsplash.py).
#
# SPlisHSPlasH comes from PyPI (pySPlisHSPlasH 2.19.0, CPython 3.11,
# x86-64 Linux), installed into target/splishsplash-venv on the first run
# with numpy and meshio. FLOE=path uses that floe binary instead of
# building one.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
runs=${RUNS:-5}
threads_list=${THREADS:-1 2}
duration=${DURATION:-0.5}
venv=${VENV:-$root/target/splishsplash-venv}

# The wheel's own libGLdispatch clashes with the system's libGLX when both
# load (a crash at import); the system's, preloaded, serves both.
preload=""
for lib in /lib/x86_64-linux-gnu/libGLdispatch.so.0 /usr/lib/x86_64-linux-gnu/libGLdispatch.so.0; do
  if [ -e "$lib" ]; then preload=$lib; break; fi
done
py() { LD_PRELOAD=$preload "$venv/bin/python" "$@"; }

if [ ! -x "$venv/bin/python" ] || ! py -c "import pysplishsplash, meshio, numpy" 2>/dev/null; then
  python=$(command -v python3.11 || command -v python3 || true)
  if [ -z "$python" ]; then
    echo "compare.sh: needs Python 3.11 (python3.11 or python3) for SPlisHSPlasH's wheel" >&2
    exit 2
  fi
  echo "installing pySPlisHSPlasH 2.19.0, numpy and meshio into $venv" >&2
  "$python" -m venv "$venv"
  "$venv/bin/pip" install -q "pysplishsplash==2.19.0" numpy meshio
fi

if [ -n "${FLOE:-}" ]; then
  floe=$FLOE
else
  (cd "$root" && cargo build --release -q)
  floe=$root/target/release/floe
fi
floe_bench() { # scene duration threads [dt]
  "$floe" bench --scene "$1" --duration "$2" --threads "$3" --runs 1 ${4:+--dt "$4"} 2>/dev/null
}
step_of() { case $1 in 2ms) echo 0.002 ;; 3ms) echo 0.003 ;; *) echo "" ;; esac; }

# Scenes in a kept folder: SPlisHSPlasH caches its boundary sampling and
# volume map (minutes to build) in Cache/ beside the scene file.
scenes=$root/target/splishsplash-scenes
mkdir -p "$scenes"
rm -rf "$scenes/models"
cp -r "$venv/bin/data/models" "$scenes/models"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# floe: the scene as it is (its fixed steps are `--dt`). SPlisHSPlasH:
# own CFL, 2 ms and 3 ms fixed, each with boundary particles and with
# volume maps (the tank's faces moved out for those: see the JSON's note).
py - "$here" "$scenes" <<'PY'
import json, re, sys
here, scenes = sys.argv[1], sys.argv[2]
toml = open(f"{here}/dam_break_10k.toml").read()
base = json.load(open(f"{here}/dam_break_10k.json"))
lo, hi = base["Tank"]["min"], base["Tank"]["max"]
open(f"{scenes}/floe.toml", "w").write(toml)
for mode, dt in (("cfl", None), ("2ms", 0.002), ("3ms", 0.003)):
    for boundary, method in (("particles", 0), ("volume_maps", 2)):
        s = json.loads(json.dumps(base))
        del s["Tank"]
        c = s["Configuration"]
        c["boundaryHandlingMethod"] = method
        if dt:
            c["cflMethod"] = 0
            c["timeStepSize"] = dt
        off = base["Tank"]["wall_offset"][boundary]
        a = [v - off for v in lo]
        b = [v + off for v in hi]
        body = s["RigidBodies"][0]
        body["translation"] = [(x + y) / 2 for x, y in zip(a, b)]
        body["scale"] = [y - x for x, y in zip(a, b)]
        json.dump(s, open(f"{scenes}/{boundary}_{mode}.json", "w"), indent=1)
PY

cpu=$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)
echo "machine: $(nproc) cores, $cpu; threads: $threads_list; $duration simulated s per run; $runs rounds"

# Same start: floe's frame 0 and SPlisHSPlasH's positions before its first step.
"$floe" run "$scenes/floe.toml" --frames 0 --out "$work/floe0" --force >/dev/null 2>&1
for boundary in particles volume_maps; do
  py "$here/run_splishsplash.py" "$scenes/${boundary}_cfl.json" 0 "check" \
    --positions "$work/$boundary.npy" --threads 1 >/dev/null
done
py - "$work" <<'PY'
import sys, meshio, numpy as np
work = sys.argv[1]
def canon(x):
    # sorted by position rounded to 0.1 mm: equal lattices pair up, and
    # any pairing of unequal ones shows a gap
    k = np.round(x * 1e4).astype(np.int64)
    return x[np.lexsort((k[:, 2], k[:, 1], k[:, 0]))]
a = canon(meshio.read(f"{work}/floe0/frames/frame_00000.vtu").points.astype(np.float64))
bad = False
for boundary in ("particles", "volume_maps"):
    b = canon(np.load(f"{work}/{boundary}.npy"))
    if len(a) != len(b):
        print(f"FAIL: floe has {len(a)} particles at t = 0, SPlisHSPlasH ({boundary}) {len(b)}")
        bad = True
        continue
    gap = np.abs(a - b).max(axis=1)
    i = int(gap.argmax())
    print(f"t = 0 positions, floe vs SPlisHSPlasH ({boundary}): {len(a)} particles, "
          f"largest gap {gap[i]:.2e} m (floe {a[i].round(6).tolist()})")
    if gap[i] > 1e-6:
        print(f"FAIL: the two programs do not start from the same positions (limit 1e-6 m)")
        bad = True
sys.exit(1 if bad else 0)
PY

for k in $(seq "$runs"); do
  for threads in $threads_list; do
    for mode in cfl 2ms 3ms; do
      tag="\"round\": $k, \"threads\": $threads, \"mode\": \"$mode\""
      floe_bench "$scenes/floe.toml" "$duration" "$threads" "$(step_of $mode)" | sed "s/^{/{$tag, /"
      for boundary in particles volume_maps; do
        py "$here/run_splishsplash.py" "$scenes/${boundary}_$mode.json" "$duration" \
          "splishsplash-$boundary" --threads "$threads" 2>/dev/null | sed "s/^{/{$tag, /"
      done
    done
  done
done | tee "$work/runs.jsonl"

py - "$work/runs.jsonl" "$cpu" > "$work/report.txt" <<'PY'
import json, statistics, sys
rows = [json.loads(l) for l in open(sys.argv[1]) if l.startswith("{")]
progs = ["floe", "splishsplash-particles", "splishsplash-volume_maps"]
short = {"floe": "floe", "splishsplash-particles": "SPH particles", "splishsplash-volume_maps": "SPH volume maps"}
med = statistics.median
print()
print(f"CPU: {sys.argv[2]}")

# Fastest speed per 0.1 s: each SPlisHSPlasH run against floe's of its round.
off = []
for r in rows:
    if r["program"] == "floe":
        continue
    f = next((q for q in rows if q["program"] == "floe" and
              (q["round"], q["threads"], q["mode"]) == (r["round"], r["threads"], r["mode"])), None)
    if f is None:
        continue
    for (tf, vf), (ts, vs) in zip(f["max_speed"], r["max_speed"]):
        if vf > 0 and abs(vs - vf) > 0.1 * vf:
            off.append(f"  {short[r['program']]}, {r['mode']}, {r['threads']} thread(s), round {r['round']}: "
                       f"{vs:.2f} m/s at {ts:.3f} s, floe {vf:.2f} m/s at {tf:.3f} s ({100 * (vs / vf - 1):+.0f}%)")
first = {}
for r in rows:
    first.setdefault((r["program"], r["mode"]), r)
print("\nfastest speed per 0.1 s (m/s), first round, 1st thread count:")
for mode in ("cfl", "2ms", "3ms"):
    for p in progs:
        r = first.get((p, mode))
        if r:
            print(f"  {mode:>3} {short[p]:<16}" + " ".join(f"{v:5.2f}" for _, v in r["max_speed"]))
if off:
    print("CHECK FAILED: more than 10% off floe's fastest speed (the flows differ there; the timings below are still of the same start and steps):")
    print("\n".join(off))
else:
    print("check: every fastest speed per 0.1 s within 10% of floe's")

def table(title, modes, key, unit):
    print(f"\n{title} ({unit}; median [min–max] over rounds; ratio floe/SPlisHSPlasH per round, < 1: floe faster):")
    head = f"{'step':<6}{'thr':>4}  " + "".join(f"{short[p]:>22}" for p in progs) + \
        f"{'floe/particles':>24}{'floe/volume maps':>24}"
    print(head)
    for mode in modes:
        for th in sorted({r["threads"] for r in rows}):
            sel = {p: {r["round"]: r[key] for r in rows if (r["program"], r["mode"], r["threads"]) == (p, mode, th)} for p in progs}
            if not sel["floe"]:
                continue
            cells = []
            for p in progs:
                v = list(sel[p].values())
                cells.append(f"{med(v):.3g} [{min(v):.3g}–{max(v):.3g}]" if v else "-")
            for p in progs[1:]:
                rat = [sel["floe"][k] / sel[p][k] for k in sel["floe"] if k in sel[p]]
                if rat:
                    claim = " *" if min(rat) > 1 or max(rat) < 1 else ""
                    cells.append(f"{med(rat):.2f} [{min(rat):.2f}–{max(rat):.2f}]{claim}")
                else:
                    cells.append("-")
            print(f"{mode:<6}{th:>4}  " + "".join(f"{c:>22}" for c in cells[:3]) + "".join(f"{c:>24}" for c in cells[3:]))

table("fixed step", ["2ms", "3ms"], "ms_per_step", "ms per step")
table("own CFL step", ["cfl"], "s_per_simulated_s", "s per simulated s")
print("\n* a ratio is claimed only where the range does not overlap 1 (marked *); the rest is a tie on this machine.")

print("\nmedians of steps and solver iterations per step (pressure / divergence):")
for mode in ("cfl", "2ms", "3ms"):
    for p in progs:
        sel = [r for r in rows if (r["program"], r["mode"]) == (p, mode)]
        if sel:
            print(f"  {mode:>3} {short[p]:<16} steps {med(r['steps'] for r in sel):>6.0f}  "
                  f"pressure {med(r['pressure_iterations'] for r in sel):5.2f}  "
                  f"divergence {med(r['divergence_iterations'] for r in sel):5.2f}")
PY
cat "$work/report.txt"
# The speed check's verdict is the exit status (3: a speed more than 10%
# off), after every table is printed.
if grep -q "^CHECK FAILED" "$work/report.txt"; then exit 3; fi
