#!/usr/bin/env bash
# The peers benchmark (issue 10): armcal against Pinocchio (Python and C++),
# roboticstoolbox-python, pybotics and scipy.optimize.least_squares, on one machine, in one
# run, on the same arms, poses and rows. Writes bench/results.json, bench/RESULTS.md and the
# SVG plots beside it. Not run by CI or the tests.
#
#   bash bench/run.sh            # everything (about 10 minutes on a fresh machine, most of it builds)
#   BENCH_QUICK=1 bash bench/run.sh   # fewer identification sizes (a smoke run)
#   BENCH_VENV=../wt/bench/.venv BENCH_TARGET_DIR=../wt/bench/target bash bench/run.sh   # reuse builds
#
# Steps: (1) a virtual environment bench/.venv with the peers (PyPI wheels, pinned in
# bench/requirements.txt); (2) the armcal wheel and the Rust harness bench/harness (its own
# workspace, built into bench/target); (3) the Pinocchio C++ harness against the pin wheel's
# headers, g++ -O3 -march=native; (4) the poses, written once, read by everyone; the timings;
# (5) bench/render.py: results.json, RESULTS.md, plots. Builds are skipped when up to date.
set -euo pipefail

BENCH="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(dirname "$BENCH")"
# BENCH_VENV / BENCH_TARGET_DIR reuse another checkout's venv and builds (dependencies are
# not rebuilt; armcal itself is, from this checkout's sources)
VENV="${BENCH_VENV:-$BENCH/.venv}"
PY="$VENV/bin/python"
OUT="$BENCH/out"
export CARGO_TARGET_DIR="${BENCH_TARGET_DIR:-$BENCH/target}"
HARNESS="$CARGO_TARGET_DIR/release/armcal-bench-harness"
PIN_FK="$CARGO_TARGET_DIR/pin_fk"
N_POSES=1000000
MACHINES=("arm6:$ROOT/machines/romer-infinite-2.0.toml" "arm7:$ROOT/examples/truth/arm7-errors.toml")
if [[ -n "${BENCH_QUICK:-}" ]]; then ROWS=(300 3000); else ROWS=(300 1000 3000 10000 30000); fi
MC_TRIALS=1000
SCIPY_MC_TRIALS=20
PYBOTICS_ROWS=300  # pybotics' calibration takes about 20 s of CPU for these
# the peers' own numerics on one thread (armcal's one-core figures are one thread too)
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
# the timed steps run at this niceness (root can raise its priority; on a machine shared with
# builds that keeps the scheduler from cutting into most of the timed calls); builds run nice
if [[ "$(id -u)" == 0 ]]; then TIMED="nice -n ${BENCH_NICE:--5}"; else TIMED=""; fi

say() { printf '\n== %s\n' "$*"; }
mkdir -p "$OUT"

say "1. virtual environment ($VENV)"
if [[ ! -x "$PY" ]] || ! "$PY" -c "import pinocchio, roboticstoolbox, pybotics, scipy, matplotlib" 2>/dev/null; then
  python3 -m venv "$VENV"
  "$PY" -m pip install --quiet --only-binary=:all: -r "$BENCH/requirements.txt"
  "$PY" -m pip install --quiet --no-deps pybotics==3.1.2
fi

say "2. the armcal wheel and the Rust harness"
nice "$VENV/bin/maturin" build --release --quiet -m "$ROOT/crates/armcal-py/Cargo.toml" -i "$PY"
WHEEL="$(ls -t "$CARGO_TARGET_DIR"/wheels/armcal-*.whl | head -1)"
"$PY" -m pip install --quiet --force-reinstall --no-deps "$WHEEL"
nice cargo build --release --quiet --manifest-path "$BENCH/harness/Cargo.toml"

say "3. the Pinocchio C++ harness (headers of the pin wheel)"
PREFIX="$("$PY" -c "import sysconfig; print(sysconfig.get_paths()['purelib'])")/cmeel.prefix"
PIN_FLAGS=(-O3 -march=native -DNDEBUG -std=c++17 -I"$PREFIX/include" -I"$PREFIX/include/eigen3"
  -DBOOST_MPL_LIMIT_LIST_SIZE=30 -DBOOST_MPL_LIMIT_VECTOR_SIZE=30
  -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS -DBOOST_FUSION_INVOKE_MAX_ARITY=12)
# rebuilt when the source, the flags or the pin version change (not on a newer mtime alone:
# a checkout or merge touches the file, and the build takes minutes on a busy machine)
PIN_SIG="$( { cat "$BENCH/pin_fk.cpp"; echo "${PIN_FLAGS[*]}"; "$PY" -c "import pinocchio; print(pinocchio.__version__)"; } | sha256sum | cut -c1-32)"
if [[ ! -x "$PIN_FK" || "$(cat "$PIN_FK.sig" 2>/dev/null)" != "$PIN_SIG" ]]; then
  # the definitions are those of the pinocchio CMake target in the wheel; header-only (no
  # PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION), so the whole FK is compiled for this CPU
  nice g++ "${PIN_FLAGS[@]}" "$BENCH/pin_fk.cpp" -o "$PIN_FK"
  echo "$PIN_SIG" > "$PIN_FK.sig"
fi

say "4. poses (written once) and timings"
cd "$BENCH"
stamp() { printf '{"utc": "%s", "load_1_5_15": "%s"}\n' "$(date -u '+%Y-%m-%d %H:%M UTC')" "$(cut -d' ' -f1-3 /proc/loadavg)"; }
stamp > "$OUT/run_start.json"
POSE_ARGS=()
for m in "${MACHINES[@]}"; do POSE_ARGS+=("${m%%:*}" "${m#*:}"); done
"$PY" poses.py "$OUT" "$N_POSES" "${POSE_ARGS[@]}"
$TIMED "$HARNESS" clock > "$OUT/clock.json"
cat "$OUT/clock.json"
for m in "${MACHINES[@]}"; do
  key="${m%%:*}"; toml="${m#*:}"
  echo "-- FK $key: armcal (Rust harness)"
  $TIMED "$HARNESS" fk "$toml" "$OUT/poses_$key.f64" "$OUT/fk_armcal_$key.json"
  echo "-- FK $key: Pinocchio C++"
  "$PY" -c "import sys; sys.path.insert(0, '.'); import model; from pathlib import Path; \
model.write_pinocchio_text(model.load_machine(Path('$toml')), Path('$OUT/pin_$key.txt'))"
  $TIMED "$PIN_FK" "$OUT/pin_$key.txt" "$OUT/poses_$key.f64" 100,1000,10000,100000,1000000 "$OUT/fk_pincpp_$key.json"
  echo "-- FK $key: Python peers"
  $TIMED "$PY" fk_peers.py "$key" "$toml" "$OUT/poses_$key.f64" "$OUT/fk_armcal_$key.json" "$OUT/fk_peers_$key.json"
done
for rows in "${ROWS[@]}"; do
  echo "-- identification, $rows rows"
  $TIMED "$HARNESS" identify "$rows" "$OUT/identify_armcal_$rows.json"
  $TIMED "$PY" identify_scipy.py "$OUT/identify_armcal_$rows.json" "$OUT/identify_scipy_$rows.json"
done
echo "-- scipy lm at 3,000 rows with its BLAS on every CPU (does a second core help scipy?)"
# (`getconf`: `nproc` itself obeys the OMP_NUM_THREADS=1 exported above)
CPUS=$(getconf _NPROCESSORS_ONLN)
OPENBLAS_NUM_THREADS=$CPUS OMP_NUM_THREADS=$CPUS MKL_NUM_THREADS=$CPUS \
  $TIMED "$PY" identify_scipy.py "$OUT/identify_armcal_3000.json" "$OUT/scipy_blas_all_3000.json" --methods lm
echo "-- pybotics' calibration on the problem it fits: $PYBOTICS_ROWS instrument points"
$TIMED "$HARNESS" identify-points "$PYBOTICS_ROWS" "$OUT/points_armcal.json"
$TIMED "$PY" calibrate_pybotics.py "$OUT/points_armcal.json" "$OUT/points_pybotics.json"
echo "-- Monte Carlo, $MC_TRIALS trials (scipy: $SCIPY_MC_TRIALS trials, per trial compared)"
$TIMED "$HARNESS" monte-carlo "$MC_TRIALS" "$OUT/mc_armcal.json"
$TIMED "$PY" identify_scipy.py "$OUT/mc_armcal.json" "$OUT/mc_scipy.json" --monte-carlo "$SCIPY_MC_TRIALS"

stamp > "$OUT/run_end.json"

say "5. results.json, RESULTS.md, plots"
"$PY" render.py "$OUT" "$BENCH"
echo "wrote $BENCH/results.json, $BENCH/RESULTS.md, $BENCH/fk_cost.svg, $BENCH/identify_cost.svg"
