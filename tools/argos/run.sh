#!/usr/bin/env bash
# ARGoS 3's steps per second on this machine for the swarms `chapar bench` runs
# (tools/argos/README.md). Not part of the build; CI only checks the experiment file it writes
# and the answers to bad arguments (`check.py`).
#
#   tools/argos/run.sh <ARGoS install prefix> [robots:side_m ...]
#   tools/argos/run.sh --experiment <robots> <side_m> <steps> <controller library>
#
# Default sizes: 10 robots in 3 m, 100 in 9.49 m and 1,000 in 30 m (the bench's arenas at the
# paper's density), and 100 in 3 m. Each size runs twice, a short and a long run; steps/s is
# the difference of their steps over the difference of their wall times, so start-up and
# placing the robots cancel out. `--experiment` only prints the experiment file of one run.
# The radio checks no occlusions, as chapar's bench scenarios (`radio.occlusion` false);
# ARGOS_OCCLUSIONS=1 turns ARGoS's occlusion checks on.
set -euo pipefail
usage() {
  echo "usage: $0 <ARGoS install prefix> [robots:side_m ...]" >&2
  echo "       $0 --experiment <robots> <side_m> <steps> <controller library>" >&2
  exit 2
}

# The experiment file for `robots` e-pucks in a walled square of `side` metres, run for
# `steps` steps of 250 ms, its controller from `lib` (a path without the .so).
experiment() {
  local robots=$1 side=$2 steps=$3 lib=$4
  local cells
  # Grid cells of at most the radio's range over the whole arena (the walls' margin included).
  cells=$(awk -v s="$side" 'BEGIN { c = int((s + 1) / 0.5 + 0.999); print (c < 1 ? 1 : c) }')
  awk -v n="$robots" -v s="$side" -v steps="$steps" -v cells="$cells" -v lib="$lib" -v occ="$occlusions" '
  BEGIN {
    h = s / 2
    printf "<?xml version=\"1.0\" ?>\n<argos-configuration>\n"
    printf "  <framework>\n    <system threads=\"0\" />\n"
    printf "    <experiment length=\"%.2f\" ticks_per_second=\"4\" random_seed=\"1\" />\n  </framework>\n", steps / 4
    printf "  <controllers>\n    <chapar_reference id=\"ref\" library=\"%s\">\n", lib
    printf "      <actuators>\n        <differential_steering implementation=\"default\" />\n"
    printf "        <range_and_bearing implementation=\"default\" />\n      </actuators>\n"
    printf "      <sensors>\n        <epuck_proximity implementation=\"default\" show_rays=\"false\" />\n"
    printf "        <range_and_bearing implementation=\"medium\" medium=\"rab\" show_rays=\"false\" />\n"
    printf "        <positioning implementation=\"default\" />\n      </sensors>\n"
    printf "      <params />\n    </chapar_reference>\n  </controllers>\n"
    printf "  <arena size=\"%g, %g, 1\" center=\"%g, %g, 0.5\" positional_index=\"grid\" positional_grid_size=\"%d, %d, 1\">\n", s + 1, s + 1, h, h, cells, cells
    wall("north", h, s, s, 0.05); wall("south", h, 0, s, 0.05)
    wall("east", s, h, 0.05, s); wall("west", 0, h, 0.05, s)
    printf "    <distribute>\n"
    printf "      <position method=\"uniform\" min=\"0.1, 0.1, 0\" max=\"%g, %g, 0\" />\n", s - 0.1, s - 0.1
    printf "      <orientation method=\"uniform\" min=\"0, 0, 0\" max=\"360, 0, 0\" />\n"
    printf "      <entity quantity=\"%d\" max_trials=\"1000\">\n", n
    printf "        <e-puck id=\"ep\" rab_range=\"0.5\" rab_data_size=\"64\">\n"
    printf "          <controller config=\"ref\" />\n        </e-puck>\n      </entity>\n    </distribute>\n"
    printf "  </arena>\n"
    printf "  <physics_engines>\n    <dynamics2d id=\"dyn2d\" />\n  </physics_engines>\n"
    printf "  <media>\n    <range_and_bearing id=\"rab\" check_occlusions=\"%s\" index=\"grid\" grid_size=\"%d, %d, 1\" />\n  </media>\n", occ, cells, cells
    printf "</argos-configuration>\n"
  }
  function wall(name, x, y, w, d) {
    printf "    <box id=\"wall_%s\" size=\"%g, %g, 0.1\" movable=\"false\">\n", name, w, d
    printf "      <body position=\"%g, %g, 0\" orientation=\"0, 0, 0\" />\n    </box>\n", x, y
  }'
}

# A robot count (1 to 40,000: the short run needs a step) and a side in metres above 0.2 (the
# robots are placed 0.1 m from the walls).
valid() {
  [[ $1 =~ ^[1-9][0-9]*$ ]] && [ "$1" -le 40000 ] && [[ $2 =~ ^[0-9]+(\.[0-9]+)?$ ]] \
    && awk -v s="$2" 'BEGIN { exit !(s > 0.2) }'
}
case "${ARGOS_OCCLUSIONS:-0}" in
  0) occlusions=false ;;
  1) occlusions=true ;;
  *) echo "$0: ARGOS_OCCLUSIONS=${ARGOS_OCCLUSIONS}: 0 or 1" >&2; exit 2 ;;
esac
if [ -n "${ARGOS_LOGS:-}" ] && [ ! -d "$ARGOS_LOGS" ]; then
  echo "$0: ARGOS_LOGS=$ARGOS_LOGS: not a folder" >&2
  exit 2
fi
if [ "${1:-}" = "--experiment" ]; then
  [ $# -eq 5 ] && valid "$2" "$3" && [[ $4 =~ ^[1-9][0-9]*$ ]] || usage
  experiment "$2" "$3" "$4" "$5"
  exit 0
fi
[ $# -ge 1 ] && [ -d "$1" ] || usage
prefix=$(cd "$1" && pwd)
shift
for size in "$@"; do
  [[ $size == *:* ]] && valid "${size%%:*}" "${size#*:}" \
    || { echo "$0: $size: not robots:side_m (1 to 40,000 robots, a side above 0.2; e.g. 100:9.487)" >&2; exit 2; }
done
here=$(cd "$(dirname "$0")" && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
export LD_LIBRARY_PATH="$prefix/lib/argos3:${LD_LIBRARY_PATH:-}"
export ARGOS_PLUGIN_PATH="$prefix/lib/argos3"
cmake -S "$here" -B "$work/build" -DARGOS_PREFIX="$prefix" > "$work/cmake.log" 2>&1 \
  || { cat "$work/cmake.log" >&2; exit 1; }
cmake --build "$work/build" > "$work/build.log" 2>&1 || { cat "$work/build.log" >&2; exit 1; }

# Run `steps` steps of `robots` in `side` m; sets `elapsed` to its wall seconds. (Not called in
# a command substitution, where `set -e` would not stop the script on a failure.)
timed() {
  local robots=$1 side=$2 steps=$3 file="$work/run.argos"
  experiment "$robots" "$side" "$steps" "$work/build/libchapar_reference" > "$file"
  local start end
  start=$(date +%s.%N)
  "$prefix/bin/argos3" -c "$file" > "$work/argos.log" 2>&1 || { cat "$work/argos.log" >&2; exit 1; }
  end=$(date +%s.%N)
  if [ -n "${ARGOS_LOGS:-}" ]; then cp "$work/argos.log" "$ARGOS_LOGS/argos-$robots-${side}m-$steps.log"; fi
  elapsed=$(awk -v a="$start" -v b="$end" 'BEGIN { printf "%.4f", b - a }')
}

echo "ARGoS 3, one thread, occlusion checks: $occlusions"
echo "| robots | arena | steps/s | short run | long run |"
echo "|---|---|---|---|---|"
for size in ${*:-10:3 100:9.487 1000:30 100:3}; do
  robots=${size%%:*}
  side=${size##*:}
  long=$(( 400000 / robots ))
  short=$(( long / 10 ))
  timed "$robots" "$side" "$short"
  t_short=$elapsed
  timed "$robots" "$side" "$long"
  t_long=$elapsed
  awk -v n="$robots" -v s="$side" -v a="$short" -v b="$long" -v ta="$t_short" -v tb="$t_long" \
    'BEGIN { printf "| %d | %g m | %.1f | %d steps, %.2f s | %d steps, %.2f s |\n", n, s, (b - a) / (tb - ta), a, ta, b, tb }'
done
