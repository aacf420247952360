#!/usr/bin/env bash
# floe and SPlisHSPlasH side by side on the same dam break: a column of
# 9,826 particles (radius 0.025 m, 0.85 x 1.7 x 0.85 m) in a 3.4 x 2.125 x
# 0.85 m tank, DFSPH at the same tolerances (density 0.05%, divergence
# 0.1%, 2 to 100 iterations), each program's own CFL step (factor 0.4,
# at most 5 ms), alternating runs on this machine, medians.
#
#   benches/splishsplash/compare.sh            # 3 runs each, 2 threads, 0.5 s
#   RUNS=5 THREADS=1 DURATION=1 benches/splishsplash/compare.sh
#
# SPlisHSPlasH comes from PyPI (pySPlisHSPlasH 2.19.0, a build for
# CPython 3.11 on x86-64 Linux), installed into target/splishsplash-venv on
# the first run. Its figures are its own timers over the simulation steps
# (set-up left out); floe's are `floe bench`'s. The scene differs in what
# each program does by its own rules: boundary particles sampled on the
# tank's faces (SPlisHSPlasH, Akinci et al. 2012; also run with its volume
# maps) or one layer on a lattice (floe); SPlisHSPlasH's example viscosity (standard, 0.01) or
# water's with XSPH (floe).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
runs=${RUNS:-3}
threads=${THREADS:-2}
duration=${DURATION:-0.5}
venv=${VENV:-$root/target/splishsplash-venv}

# The wheel's own libGLdispatch clashes with the system's libGLX when both
# load (a crash at import); the system's, preloaded, serves both.
preload=""
for lib in /lib/x86_64-linux-gnu/libGLdispatch.so.0 /usr/lib/x86_64-linux-gnu/libGLdispatch.so.0; do
  if [ -e "$lib" ]; then preload=$lib; break; fi
done

if [ ! -x "$venv/bin/python" ] || ! LD_PRELOAD=$preload "$venv/bin/python" -c "import pysplishsplash" 2>/dev/null; then
  py=$(command -v python3.11 || command -v python3 || true)
  if [ -z "$py" ]; then
    echo "compare.sh: needs Python 3.11 (python3.11 or python3) for SPlisHSPlasH's wheel" >&2
    exit 2
  fi
  echo "installing pySPlisHSPlasH 2.19.0 into $venv" >&2
  "$py" -m venv "$venv"
  "$venv/bin/pip" install -q "pysplishsplash==2.19.0"
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cp "$here/dam_break_10k.json" "$work/particles.json"
# The same scene with SPlisHSPlasH's volume maps (Bender et al. 2019), the
# boundary its own dam-break example uses.
sed 's/"boundaryHandlingMethod": 0/"boundaryHandlingMethod": 2/' \
  "$here/dam_break_10k.json" > "$work/volume_maps.json"
cp -r "$venv/bin/data/models" "$work/models"
(cd "$root" && cargo build --release -q)

echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs); $threads threads; $duration simulated s per run"
for k in $(seq "$runs"); do
  "$root/target/release/floe" bench --sizes 10k --only dam-break --runs 1 \
    --threads "$threads" --duration "$duration" 2>/dev/null |
    awk '$2 ~ /^[0-9]+$/ && $1 ~ /^[0-9]+$/ {
      printf "floe particles %s steps %s ms/step %s dt_ms %.2f s_per_simulated_s %.2f pressure_it %s divergence_it %s\n",
        $1, $3, $4, 1e3 * '"$duration"' / $3, $5 / 1e3, $6, $7 }'
  for boundary in particles volume_maps; do
    OMP_NUM_THREADS=$threads LD_PRELOAD=$preload "$venv/bin/python" \
      "$here/run_splishsplash.py" "$work/$boundary.json" "$duration" "splishsplash-$boundary"
  done
done | tee "$work/runs.txt"

"$venv/bin/python" - "$work/runs.txt" <<'PY'
import statistics, sys
rows = {}
for line in open(sys.argv[1]):
    f = line.split()
    rows.setdefault(f[0], []).append({f[i]: float(f[i + 1]) for i in range(1, len(f) - 1, 2)})
keys = ["particles", "steps", "ms/step", "dt_ms", "s_per_simulated_s", "pressure_it", "divergence_it"]
print("medians:")
print(f"{'program':<26}" + "  ".join(f"{k:>17}" for k in keys))
for name, rs in rows.items():
    print(f"{name:<26}" + "  ".join(f"{statistics.median(r[k] for r in rs):>17.2f}" for k in keys))
PY
