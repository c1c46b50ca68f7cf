#!/usr/bin/env bash
# Fly the generated ARVA search in PX4 SITL (SIH quadrotor, headless, lockstep) and print
# t_box5 / t_box1 / final centre error and the dig-point error of the onboard localisation
# for reference-only and full-control mode.
#
#   tools/px4_sitl_check.sh PX4_DIR [--modes "reference full"] [--duration S] [--speed F]
#
# PX4_DIR is a PX4-Autopilot source tree.  If it does not exist it is unpacked from the
# offline snapshot (ARVA_ES_PX4_SNAPSHOT, default ../shared/px4-sitl beside this checkout).
# Beside it the script keeps, so that a second run rebuilds only what changed:
#   PX4_DIR-venv/     Python venv with PX4's build requirements and pyulog
#   PX4_DIR-modules/  EXTERNAL_MODULES_LOCATION: arva_search + arva_search_sim + the message
#   PX4_DIR-ccache/   compiler cache (if ccache is installed)
#   PX4_DIR-runs/     working folders and ULogs of the flights
# Before flying, the module's gtest runs with the build's compile commands (tools/px4_gtest.py;
# it must pass, and fail with a constant changed by hand).
# Exit status 0 only if every mode converged (loiter centre in the 1x1 m box around p*
# within the paper's 300 s), found the dig point (the module's last arva_dig_point within
# 0.5 m of the simulated victim's projection, no sample lost on the way to the fit) and its
# ULog (kept as PX4_DIR-runs/MODE.ulg, every tick of the module logged) replays through the
# host build of the library with 0 mismatched output words over every tick; the last line
# is "px4_sitl_check: N passed, M failed".
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(cd "$here/.." && pwd)"
[ $# -ge 1 ] || { sed -n 2,22p "$0" >&2; exit 2; }
px4_dir="$(realpath -m "$1")"; shift
modes="reference full"; duration=300; speed=4; config="$repo/configs/paper.toml"
while [ $# -gt 0 ]; do
  case "$1" in
    --modes) modes="$2"; shift 2 ;;
    --duration) duration="$2"; shift 2 ;;
    --speed) speed="$2"; shift 2 ;;
    --config) config="$2"; shift 2 ;;
    *) echo "px4_sitl_check: unknown option $1" >&2; exit 2 ;;
  esac
done
venv="$px4_dir-venv"; ext="$px4_dir-modules"; runs="$px4_dir-runs"
snapshot="${ARVA_ES_PX4_SNAPSHOT:-$repo/../shared/px4-sitl}"
log() { echo "px4_sitl_check: $*" >&2; }

# 1. PX4 source tree (offline snapshot) and its Python venv
if [ ! -d "$px4_dir" ]; then
  [ -x "$snapshot/prepare.sh" ] || { log "no $px4_dir and no snapshot at $snapshot"; exit 2; }
  mkdir -p "$(dirname "$px4_dir")"
  tmp="$px4_dir.partial"; rm -rf "$tmp"
  "$snapshot/prepare.sh" "$tmp" >&2
  mv "$tmp" "$px4_dir"
fi
if [ ! -x "$venv/bin/python" ] || ! cmp -s "$here/px4_sitl_requirements.txt" "$venv/requirements.txt"; then
  rm -rf "$venv"
  python3 -m venv --system-site-packages "$venv"
  "$venv/bin/pip" install --quiet -r "$here/px4_sitl_requirements.txt"
  cp "$here/px4_sitl_requirements.txt" "$venv/requirements.txt"
fi
# The helper runs with the project's python3 (arva_es and pyulog from `pip install -e
# '.[test]'`, as .ci/install does; the user's venv, if one is active); PX4's build with the
# venv above (step 3).
py=python3

# 2. The modules, as an EXTERNAL_MODULES_LOCATION (PX4's tree is not edited).  Files are
#    replaced only when their content changed: a rewritten .msg regenerates every uORB header.
"$py" "$here/px4_sitl.py" modules --config "$config" --out "$ext"

# 3. Build px4_sitl_default (a warm tree rebuilds only the modules)
if command -v ccache >/dev/null 2>&1; then
  export CCACHE_DIR="${CCACHE_DIR:-$px4_dir-ccache}" CCACHE_MAXSIZE="${CCACHE_MAXSIZE:-2G}"
fi
log "building px4_sitl_default in $px4_dir ($(date +%T))"
start=$(date +%s)
# PX4's build runs on the PX4 venv's interpreter even when the user's venv is active: PX4's
# Makefile takes PYTHON_EXECUTABLE from VIRTUAL_ENV and CMake's FindPython3 prefers
# VIRTUAL_ENV over PATH, and the user's venv has no kconfiglib.  Hide it and name the venv's.
px4_py="$venv/bin/python"
(cd "$px4_dir" && env -u VIRTUAL_ENV PATH="$venv/bin:$PATH" GIT_SUBMODULES_ARE_EVIL=1 \
   make px4_sitl_default EXTERNAL_MODULES_LOCATION="$ext" PYTHON_EXECUTABLE="$px4_py" \
        CMAKE_ARGS="-DPython3_EXECUTABLE=$px4_py" > "$px4_dir-build.log" 2>&1) || {
  tail -40 "$px4_dir-build.log" >&2; log "PX4 build failed (log: $px4_dir-build.log)"; exit 1; }
log "build done in $(( $(date +%s) - start )) s"

# 4. The module's gtest (ArvaLibraryTest.cpp), built with this build's compile commands: PX4's
#    own `make tests` configuration fetches googletest and fuzztest from the network
"$py" "$here/px4_gtest.py" --build "$px4_dir/build/px4_sitl_default" \
  --module-dir "$ext/src/arva_search" --mutate-check >&2 || { log "module gtest failed"; exit 1; }

# 5. Fly each mode and read its ULog
exec "$py" "$here/px4_sitl.py" fly --config "$config" --build "$px4_dir/build/px4_sitl_default" \
  --runs "$runs" --modes $modes --duration "$duration" --speed "$speed"
