#!/usr/bin/env bash
# PySPH side by side: installs PySPH 1.0b2 from PyPI into a virtual environment,
# runs its 2-D WCSPH dam break (pysph.examples.dam_break_2d, with h and mass set for
# the chosen spacing, see scripts/pysph_dam_break.py) and sphlab's wet-bed dam break
# at a matching resolution (about 15 000 fluid particles each) on the same machine,
# one after the other, and prints both throughputs in particle-steps per second
# ((fluid + boundary particles) x steps / seconds of stepping) and their ratio.
#
# Not part of .ci/run: it needs the network (PyPI) and a C compiler, and its timings
# depend on the machine. Usage:
#
#   scripts/pysph_compare.sh [--threads N] [--end T] [--venv DIR] [--out DIR]
#
# Defaults: 2 threads, 0.05 s simulated in both codes (after a warm-up run of PySPH
# that compiles its generated code), venv in target/pysph-venv, output in
# target/pysph-compare.
set -euo pipefail
cd "$(dirname "$0")/.."
threads=2
end=0.05
venv=target/pysph-venv
out=target/pysph-compare
while [ $# -gt 0 ]; do
  case "$1" in
    --threads) threads=$2; shift 2 ;;
    --end) end=$2; shift 2 ;;
    --venv) venv=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    *) echo "unknown option $1" >&2; exit 2 ;;
  esac
done
mkdir -p "$out"
python=${PYTHON:-python3}

if [ ! -x "$venv/bin/python" ]; then
  echo "== creating $venv and installing PySPH 1.0b2 from PyPI"
  "$python" -m venv "$venv"
  "$venv/bin/pip" install --quiet --upgrade pip 'setuptools<70' wheel
  # PySPH 1.0b2 builds against numpy, Cython, mako, cyarray (its .pxd files) and
  # compyle, and its sdist does not declare them, so they come first. Cython 0.29
  # does not work: PySPH compiles with -DNPY_NO_DEPRECATED_API=NPY_1_7_API_VERSION,
  # which hides the PyArrayObject->data field that Cython 0.29's NumPy declarations
  # use (gpu_nnps_base.cpp fails to compile; seen with NumPy 1.26). Cython 3 reads
  # .data through PyArray_BYTES instead.
  "$venv/bin/pip" install --quiet 'numpy<2' 'cython>=3,<3.1' mako cyarray compyle
  "$venv/bin/pip" install --no-build-isolation 'pysph==1.0b2'
fi

echo "== load before: $(cut -d' ' -f1-3 /proc/loadavg)"
echo "== PySPH dam_break_2d, $threads OpenMP threads, to t = $end s"
export OMP_NUM_THREADS=$threads
# A short run first, so that PySPH compiles its generated code before the timed run.
"$venv/bin/python" scripts/pysph_dam_break.py --tf 0.002 --out "$out/pysph-warmup" \
  --json "$out/pysph-warmup.json" > "$out/pysph-warmup.log" 2>&1
"$venv/bin/python" scripts/pysph_dam_break.py --tf "$end" --out "$out/pysph" \
  --json "$out/pysph.json" > "$out/pysph.log" 2>&1

echo "== sphlab wet-bed dam break, fine preset, 1 m tank, $threads threads, to t = $end s"
cargo build --release --quiet --bin sphlab
target_dir=$(cargo metadata --format-version 1 --no-deps | "$python" -c 'import json,sys; print(json.load(sys.stdin)["target_directory"])')
common=(--quiet --force --threads "$threads" --set resolution.preset=fine --set geometry.tank_length=1.0
  --set time.end="$end" --set output.vtk=false --set output.png=false --set output.surface=false)
# The shipped physics: tensor viscosity and the free-surface treatment, which PySPH's
# WCSPH scheme does not do.
"$target_dir/release/sphlab" run cases/dam_break_wet_bed.toml --out "$out/sphlab" "${common[@]}"
# The work PySPH's scheme does: artificial viscosity only, no surface treatment.
"$target_dir/release/sphlab" run cases/dam_break_wet_bed.toml --out "$out/sphlab-equal" "${common[@]}" \
  --set viscosity=none --set surface.detect=false

echo "== load after: $(cut -d' ' -f1-3 /proc/loadavg)"
"$python" - "$out/pysph.json" "$out/sphlab/summary.json" "$out/sphlab-equal/summary.json" <<'PY'
import json, sys
pysph = json.load(open(sys.argv[1]))
print(f"PySPH 1.0b2: {pysph['fluid_particles']} fluid + {pysph['boundary_particles']} boundary, "
      f"{pysph['steps']} steps in {pysph['seconds']:.2f} s: "
      f"{pysph['particle_steps_per_s'] / 1e6:.3f} M particle-steps/s")
for label, path in [("shipped physics", sys.argv[2]), ("PySPH's work", sys.argv[3])]:
    ours = json.load(open(path))
    print(f"sphlab ({label}): {ours['fluid_particles']} fluid + {ours['boundary_particles']} boundary, "
          f"{ours['steps']} steps in {ours['solver_seconds']:.2f} s, "
          f"{ours['neighbours_per_particle']:.1f} neighbours per particle: "
          f"{ours['particle_steps_per_second'] / 1e6:.3f} M particle-steps/s, "
          f"sphlab / PySPH = {ours['particle_steps_per_second'] / pysph['particle_steps_per_s']:.2f}")
PY
