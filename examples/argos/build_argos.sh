#!/usr/bin/env bash
# Build ARGoS 3 (ilpincy/argos3) headless, with only the robots the endocrine example needs.
#
#   examples/argos/build_argos.sh PREFIX [SOURCE] [WORKDIR]
#
# PREFIX   install prefix (for example /opt/argos3); the script does nothing when
#          PREFIX/bin/argos3 already runs (set FORCE=1 to rebuild).
# SOURCE   a checkout of the argos3 repository, or a (bare) git directory of it; default
#          $ARGOS_SOURCE. From a git directory the tree at REV (default HEAD) is exported
#          without the one large binary mesh src/plugins/robots/drone/simulator/models/drone.obj,
#          which a copy may lack; the drone robot is not built anyway.
# WORKDIR  where the sources are copied and built (default /tmp/argos3-build); the build log
#          is WORKDIR/build.log.
#
# What it does (the steps recorded in the project's notes on building ARGoS on a 2-core box):
#   - Debian packages: cmake g++ libfreeimage-dev libfreeimageplus-dev liblua5.3-dev lua5.3
#     (installed with apt-get when missing and running as root; INSTALL_DEPS=0 skips this);
#   - robots: only `generic` and `foot-bot` are built; the dynamics3d engine and src/testing
#     (whose tests need the removed robots) are skipped;
#   - cmake -DCMAKE_BUILD_TYPE=Release -DARGOS_BUILD_FOR=simulator -DARGOS_FORCE_NO_QTOPENGL=ON
#     -DARGOS_DOCUMENTATION=OFF -DARGOS_INSTALL_LDSOCONF=OFF -DCMAKE_INSTALL_PREFIX=PREFIX;
#   - a unity build (CMAKE_UNITY_BUILD, batches of ${UNITY_BATCH:-8} sources; UNITY=0 turns it
#     off) where the sources allow one: not for the dynamics2d engine (Chipmunk's C files share
#     static names) and the foot-bot (its models share file-level constants), and not for the
#     four generic sensors that each define a static UNIT range; on a shared 2-core machine
#     this is what makes the build finish in reasonable time;
#   - nice -n ${NICE:-19} make -j${JOBS:-2} && make install.
#
# Use the result with
#   export PATH=PREFIX/bin:$PATH LD_LIBRARY_PATH=PREFIX/lib/argos3 ARGOS_PLUGIN_PATH=PREFIX/lib/argos3
#   export CMAKE_PREFIX_PATH=PREFIX/share/argos3/cmake:PREFIX
# or pass ARGOS_PREFIX=PREFIX to examples/argos/run_replicates.sh / run_reading.py.
set -euo pipefail

usage() { sed -n '2,34p' "$0"; }
[ $# -ge 1 ] || { usage >&2; exit 2; }
[ "$1" = "-h" ] || [ "$1" = "--help" ] && { usage; exit 0; }
PREFIX="$1"
SOURCE="${2:-${ARGOS_SOURCE:-}}"
WORK="${3:-/tmp/argos3-build}"
REV="${REV:-HEAD}"
JOBS="${JOBS:-2}"
NICE="${NICE:-19}"   # the build is long: leave the CPUs to others first

env_for() {
  PATH="$PREFIX/bin:$PATH" LD_LIBRARY_PATH="$PREFIX/lib/argos3" ARGOS_PLUGIN_PATH="$PREFIX/lib/argos3" "$@"
}

if [ "${FORCE:-0}" != 1 ] && [ -x "$PREFIX/bin/argos3" ] && env_for argos3 --version >/dev/null 2>&1; then
  stamp="$PREFIX/share/argos3/endocrine-build.txt"
  echo "build_argos.sh: $PREFIX/bin/argos3 is already installed$( [ -f "$stamp" ] && echo " ($(head -1 "$stamp"))"); FORCE=1 rebuilds"
  exit 0
fi
[ -n "$SOURCE" ] || { echo "build_argos.sh: no SOURCE given (a checkout or git directory of ilpincy/argos3; or set ARGOS_SOURCE)" >&2; exit 2; }
[ -e "$SOURCE" ] || { echo "build_argos.sh: SOURCE $SOURCE does not exist" >&2; exit 2; }

# 1. Debian packages
DEPS="cmake g++ make libfreeimage-dev libfreeimageplus-dev liblua5.3-dev lua5.3"
missing=""
for p in $DEPS; do dpkg -s "$p" >/dev/null 2>&1 || missing="$missing $p"; done
if [ -n "$missing" ]; then
  if [ "${INSTALL_DEPS:-1}" = 1 ] && [ "$(id -u)" = 0 ]; then
    echo "build_argos.sh: installing$missing"
    apt-get update -q >/dev/null
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q $missing >/dev/null
  else
    echo "build_argos.sh: missing Debian packages:$missing (apt-get install them)" >&2; exit 2
  fi
fi

# 2. the sources, fresh in WORKDIR/src-tree
mkdir -p "$WORK"
WORK="$(cd "$WORK" && pwd)"
TREE="$WORK/src-tree"
rm -rf "$TREE"; mkdir -p "$TREE"
if [ -f "$SOURCE/src/CMakeLists.txt" ]; then
  cp -a "$SOURCE/." "$TREE/"
  rm -rf "$TREE/build"
else
  # a git directory (bare or not): export everything except the large drone mesh (git archive
  # still reports the mesh's blob as invalid when it is absent, and exits 0; that line is dropped)
  git --git-dir="$SOURCE" archive --format=tar "$REV" -- . \
      ':(exclude)src/plugins/robots/drone/simulator/models/drone.obj' \
      2> >(grep -v 'drone/simulator/models/drone.obj' >&2) | tar -x -C "$TREE"
  COMMIT="$(git --git-dir="$SOURCE" rev-parse "$REV")"
  echo "build_argos.sh: exported ${COMMIT:0:8} from $SOURCE"
fi
COMMIT="${COMMIT:-$(git -C "$SOURCE" rev-parse HEAD 2>/dev/null || echo unknown)}"
[ -f "$TREE/src/CMakeLists.txt" ] || { echo "build_argos.sh: $SOURCE holds no src/CMakeLists.txt: not an argos3 tree" >&2; exit 2; }

# 3. trim the build: robots generic + foot-bot, no dynamics3d, no testing
cat > "$TREE/src/plugins/robots/CMakeLists.txt" <<'EOF'
# trimmed by endocrine's examples/argos/build_argos.sh: only the robots the example needs
add_subdirectory(generic)
if(ARGOS_BUILD_FOR_SIMULATOR OR ARGOS_BUILD_FOR STREQUAL "foot-bot")
  add_subdirectory(foot-bot)
endif(ARGOS_BUILD_FOR_SIMULATOR OR ARGOS_BUILD_FOR STREQUAL "foot-bot")
EOF
sed -i -e 's|^\([[:space:]]*\)add_subdirectory(dynamics3d)|\1# add_subdirectory(dynamics3d)|' \
    "$TREE/src/plugins/simulator/physics_engines/CMakeLists.txt"
sed -i -e 's|^\([[:space:]]*\)add_subdirectory(testing)|\1# add_subdirectory(testing)|' \
    "$TREE/src/CMakeLists.txt"

if [ "${UNITY:-1}" = 1 ]; then
  cat >> "$TREE/src/CMakeLists.txt" <<'EOF'

# added by endocrine's examples/argos/build_argos.sh: a unity build where the sources allow it
foreach(t argos3plugin_${ARGOS_BUILD_FOR}_dynamics2d argos3plugin_${ARGOS_BUILD_FOR}_footbot)
  if(TARGET ${t})
    set_target_properties(${t} PROPERTIES UNITY_BUILD OFF)
  endif()
endforeach()
set(_generic ${CMAKE_SOURCE_DIR}/plugins/robots/generic/simulator)
set_source_files_properties(${_generic}/ground_rotzonly_sensor.cpp ${_generic}/proximity_default_sensor.cpp
  ${_generic}/battery_default_sensor.cpp ${_generic}/light_default_sensor.cpp
  DIRECTORY ${CMAKE_SOURCE_DIR}/plugins/robots/generic PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
EOF
  UNITY_FLAGS="-DCMAKE_UNITY_BUILD=ON -DCMAKE_UNITY_BUILD_BATCH_SIZE=${UNITY_BATCH:-8}"
else
  UNITY_FLAGS=""
fi

# 4. configure, build, install
B="$TREE/build"
mkdir -p "$B"
LOG="$WORK/build.log"
: > "$LOG"
start=$(date +%s)
echo "build_argos.sh: building in $B (log $LOG)"
(cd "$B" && cmake ../src -DCMAKE_BUILD_TYPE=Release -DARGOS_BUILD_FOR=simulator \
    -DARGOS_FORCE_NO_QTOPENGL=ON -DARGOS_DOCUMENTATION=OFF -DARGOS_INSTALL_LDSOCONF=OFF \
    -DCMAKE_INSTALL_PREFIX="$PREFIX" $UNITY_FLAGS) >> "$LOG" 2>&1 \
  || { tail -30 "$LOG" >&2; echo "build_argos.sh: cmake failed (log $LOG)" >&2; exit 1; }
(cd "$B" && nice -n "$NICE" make -j"$JOBS") >> "$LOG" 2>&1 \
  || { tail -30 "$LOG" >&2; echo "build_argos.sh: make failed (log $LOG)" >&2; exit 1; }
(cd "$B" && make install) >> "$LOG" 2>&1 \
  || { tail -30 "$LOG" >&2; echo "build_argos.sh: make install failed (log $LOG)" >&2; exit 1; }
end=$(date +%s)
printf 'argos3 %s, built %s by examples/argos/build_argos.sh (unity %s, %d min %d s)\n' "$COMMIT" \
  "$(date -u +%Y-%m-%dT%H:%MZ)" "${UNITY:-1}" $(( (end - start) / 60 )) $(( (end - start) % 60 )) \
  > "$PREFIX/share/argos3/endocrine-build.txt"
env_for argos3 --version >/dev/null 2>&1 || { echo "build_argos.sh: installed, but $PREFIX/bin/argos3 --version fails" >&2; exit 1; }
echo "build_argos.sh: ARGoS installed in $PREFIX in $(( (end - start) / 60 )) min $(( (end - start) % 60 )) s"
