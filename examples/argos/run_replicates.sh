#!/usr/bin/env bash
# Build the endocrine ARGoS example and run an experiment for N seeds, headless.
#
#   examples/argos/run_replicates.sh [-n SEEDS] [-x EXPERIMENT.argos] [-a AVOID_RANGE_M]
#                                    [-r ROBOTS] [-o OUTDIR] [-s FIRST_SEED]
#
# Defaults: 10 seeds from 1, sleep_octagon.argos, the file's avoid_range and swarm size,
# OUTDIR examples/argos/results/<experiment>. ARGoS is found on PATH, or under ARGOS_PREFIX
# (an install prefix: ARGOS_PREFIX/bin/argos3). endocrine must be on PATH (the project's venv).
# It runs from any directory: it finds the example's files next to itself, and the models in
# the repository around it or, for a copy outside one, in the installed endocrine package.
# Writes OUTDIR/summary.csv (one row per run), OUTDIR/timeseries_<seed>.csv,
# OUTDIR/positions_<seed>.csv and OUTDIR/log_<seed>.txt. The hand-written controllers run the
# model's defaults (or what the .argos file's <model .../> sets); to run with other model
# parameters (a reading), use run_reading.py. ARGoS itself: build_argos.sh.
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/../.." && pwd)"
SEEDS=10; FIRST=1; EXP="$HERE/sleep_octagon.argos"; AVOID=""; ROBOTS=""; OUT=""
while getopts "n:x:a:r:o:s:h" opt; do
  case "$opt" in
    n) SEEDS="$OPTARG" ;;
    x) EXP="$(cd "$(dirname "$OPTARG")" && pwd)/$(basename "$OPTARG")" ;;
    a) AVOID="$OPTARG" ;;
    r) ROBOTS="$OPTARG" ;;
    o) OUT="$OPTARG" ;;
    s) FIRST="$OPTARG" ;;
    h) sed -n '2,15p' "$0"; exit 0 ;;
    *) echo "run_replicates.sh: unknown option (try -h)" >&2; exit 2 ;;
  esac
done
[ -f "$EXP" ] || { echo "run_replicates.sh: no experiment file $EXP" >&2; exit 2; }
NAME="$(basename "$EXP" .argos)"
OUT="${OUT:-$HERE/results/$NAME}"

if [ -n "${ARGOS_PREFIX:-}" ]; then
  export PATH="$ARGOS_PREFIX/bin:$PATH"
  export LD_LIBRARY_PATH="$ARGOS_PREFIX/lib/argos3${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
  export ARGOS_PLUGIN_PATH="$ARGOS_PREFIX/lib/argos3"
  export CMAKE_PREFIX_PATH="$ARGOS_PREFIX/share/argos3/cmake:$ARGOS_PREFIX${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
fi
command -v endocrine >/dev/null || { echo "run_replicates.sh: endocrine not found: activate the project's venv" >&2; exit 2; }
MODELS="$REPO/models"
if [ ! -f "$MODELS/ch4/sleep.endo" ]; then      # a copy outside the repository: the package's models
  PY="$(head -1 "$(command -v endocrine)" | sed -n 's|^#!\(.*python[0-9.]*\).*|\1|p')"
  MODELS="$("${PY:-python3}" -c 'from endocrine._resources import models_dir; print(models_dir())' 2>/dev/null || true)"
  [ -f "$MODELS/ch4/sleep.endo" ] || { echo "run_replicates.sh: cannot find the models (models/ch4/sleep.endo) in $REPO or in the installed endocrine" >&2; exit 2; }
fi
command -v argos3 >/dev/null || { echo "run_replicates.sh: argos3 not found: put it on PATH or set ARGOS_PREFIX" >&2; exit 2; }

# 1. the C headers from the models
BUILD="$HERE/build"
mkdir -p "$BUILD/generated"
endocrine compile "$MODELS/ch4/sleep.endo" --target c -o "$BUILD/generated/sleep_arbitration.h"
endocrine compile "$MODELS/ch5/hibas.endo" --target c -o "$BUILD/generated/hibas.h"

# 2. the plugin
cmake -S "$HERE" -B "$BUILD" -DCMAKE_BUILD_TYPE=Release > "$BUILD/cmake.log" 2>&1 || { cat "$BUILD/cmake.log" >&2; exit 1; }
cmake --build "$BUILD" -j "${JOBS:-2}" > "$BUILD/make.log" 2>&1 || { cat "$BUILD/make.log" >&2; exit 1; }

# 3. one run per seed, each from its own copy of the experiment file
mkdir -p "$OUT"
OUT="$(cd "$OUT" && pwd)"
rm -f "$OUT/summary.csv"
for ((seed = FIRST; seed < FIRST + SEEDS; seed++)); do
  cfg="$OUT/run_$seed.argos"
  sed -e "s|random_seed=\"[0-9]*\"|random_seed=\"$seed\"|" \
      -e "s|library=\"build/libendocrine_argos\"|library=\"$BUILD/libendocrine_argos\"|" \
      -e "s|label=\"$NAME\"|label=\"${NAME}_$seed\"|" \
      -e "s|summary=\"[^\"]*\"|summary=\"$OUT/summary.csv\"|" \
      -e "s|timeseries=\"[^\"]*\"|timeseries=\"$OUT/timeseries_$seed.csv\"|" \
      -e "s|positions=\"[^\"]*\"|positions=\"$OUT/positions_$seed.csv\"|" \
      "$EXP" > "$cfg"
  [ -n "$AVOID" ] && sed -i -e "s|avoid_range=\"[0-9.]*\"|avoid_range=\"$AVOID\"|" "$cfg"
  [ -n "$ROBOTS" ] && sed -i -e "s|<entity quantity=\"[0-9]*\"|<entity quantity=\"$ROBOTS\"|" "$cfg"
  start=$(date +%s%N)
  (cd "$OUT" && argos3 -n -c "$cfg" > "$OUT/log_$seed.txt" 2>&1) || { echo "seed $seed failed:" >&2; tail -20 "$OUT/log_$seed.txt" >&2; exit 1; }
  end=$(date +%s%N)
  printf 'seed %d: %d ms wall, %s\n' "$seed" "$(( (end - start) / 1000000 ))" "$(grep -h 'endocrine_foraging:' "$OUT/log_$seed.txt" | tail -1)"
done

# 4. means over the runs
python3 - "$OUT/summary.csv" <<'PY'
import csv, statistics, sys
rows = list(csv.DictReader(open(sys.argv[1])))
print(f"{len(rows)} runs, {sys.argv[1]}")
for k in rows[0]:
    if k in ("label", "seed"):
        continue
    v = [float(r[k]) for r in rows]
    sd = statistics.stdev(v) if len(v) > 1 else 0.0
    print(f"  {k:28s} mean {statistics.mean(v):12.4f}  sd {sd:10.4f}  min {min(v):10.4f}  max {max(v):10.4f}")
PY
