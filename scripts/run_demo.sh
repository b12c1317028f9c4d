#!/usr/bin/env bash
# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
# The main job: the closed loop as ROS 2 nodes (recorder, controller, plant) in lockstep,
# identification and then --days closed-loop days, recorded into a rosbag2 bag (MCAP).
#
#   scripts/run_demo.sh [--days N] [--method M] [--out DIR] [--ident-steps N] [--managed]
#                       [--weather FILE [--start DATE]]
#                       [--zones N [--composed] [--zone-methods A,B,..] [--zone-sizes X,Y,..]]
#                       [--zones N --architecture distributed [--coupling KAPPA]
#                        [--topology chain|four_room]]
#
#   --days N         closed-loop days after the identification (default 4)
#   --method M       one method for the whole run (every zone), one of `deepc-ros methods`
#                    (arx, op, bl, iv); default: the controller's `schedule` parameter switches
#                    methods at the first step of each closed-loop day in the order of
#                    `deepc-ros methods --schedule` (deterministic: driven by the step index)
#   --out DIR        output folder (default out/demo-<timestamp>): DIR/bag, DIR/logs
#   --ident-steps N  identification steps (default 720 from config/controller.yaml; >= 221)
#   --managed        the controllers start unconfigured (autostart:=false) and the script
#                    configures and activates them through their lifecycle services
#                    (`deepc-ros lifecycle NODE configure activate`) before the plants start
#   --weather FILE   the plants' ambient temperature and solar radiation (GHI) from a TMY3 (.csv)
#                    or EPW (.epw) file (deepc_ros/sim/weather.py; plant parameter weather_file)
#   --start DATE     with --weather: the file's day at step 0, MM-DD or YYYY-MM-DD (default 01-01)
#   --zones N        N zones (1..99), each a plant/controller pair in namespace /zone_NN with
#                    its own clock /zone_NN/clock and seeds (zone i: plant seed i-1, excitation
#                    seed i), zone i's schedule starting at method i-1 (deepc_ros/ros/zones.py; written to
#                    DIR/zones.yaml by `deepc-ros zones`); one recorder for all; the KPI table
#                    has a row per zone and the total. Default 1: the single-zone layout
#                    (no namespace, /clock).
#   --composed       with --zones: all plants and controllers in one process with one executor
#                    (`zones_node`) instead of 2 N processes (and the recorder's)
#   --zone-methods L with --zones: a fixed method per zone from the list L, in turn
#   --zone-sizes L   with --zones: plant size factors from the list L, in turn (a scaled copy
#                    of the building: capacities and conductances x size; default 1)
#   --architecture distributed
#                    with --zones N (2..16): one building of N thermally coupled zones
#                    (`building_node`, every zone's topics in /zone_NN, one lockstep clock) and
#                    one `zone_controller_node` per zone, each taking its neighbours'
#                    planned_output as the forecast of their temperatures (one exchange per
#                    step; docs/coupled.md); the zones' layout, seeds and set points in
#                    DIR/zones.yaml (`deepc-ros zones --coupled`); --method: every zone's
#                    method (default: config/zone_controller.yaml's); no schedule
#   --coupling KAPPA with --architecture: partition conductance relative to a zone's UA
#                    (default 0.3; finite, >= 0)
#   --topology T     with --architecture: chain (default) or four_room (--zones 4)
#
# Each node runs with `ros2 run deepc_ros <exe>` when `ros2` is on PATH, otherwise as the same
# installed executable (PREFIX/lib/deepc_ros/<exe> of an AMENT_PREFIX_PATH entry, else .venv/bin),
# with --ros-args --params-file config/<node>.yaml. `set_method` demonstrates the parameter
# service once (the first method, then a rejected name): before the plant starts, or with
# --composed while identification runs (the method set is the one in force: no change). DDS
# discovery stays on this host; ROS_DOMAIN_ID is fresh unless given. Ends with the `deepc-ros
# kpi` table of the new bag (closed loop and each method segment, or per zone); exits 0 with
# no node left. Exit 3: another run uses the same ROS_DOMAIN_ID (a node found another live node
# of its name serving its topics, deepc_ros/nodes/collision.py); the message names it.
set -euo pipefail
CALLER_PWD="$PWD"
source "$(dirname "${BASH_SOURCE[0]}")/_venv.sh"
cd "$ROOT"

DAYS=4
METHOD=""
OUT=""
IDENT=""
ZONES=1
COMPOSED=0
ZONE_METHODS=""
ZONE_SIZES=""
MANAGED=0
WEATHER=""
START=""
ARCH=""
COUPLING=""
TOPOLOGY=""
usage() { sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; }
while [ $# -gt 0 ]; do
  case "$1" in
    --days) DAYS="${2:?--days needs a value}"; shift 2 ;;
    --method) METHOD="${2:?--method needs a value}"; shift 2 ;;
    --out) OUT="${2:?--out needs a value}"; shift 2 ;;
    --ident-steps) IDENT="${2:?--ident-steps needs a value}"; shift 2 ;;
    --zones) ZONES="${2:?--zones needs a value}"; shift 2 ;;
    --composed) COMPOSED=1; shift ;;
    --managed) MANAGED=1; shift ;;
    --zone-methods) ZONE_METHODS="${2:?--zone-methods needs a value}"; shift 2 ;;
    --zone-sizes) ZONE_SIZES="${2:?--zone-sizes needs a value}"; shift 2 ;;
    --weather) WEATHER="${2:?--weather needs a value}"; shift 2 ;;
    --start) START="${2:?--start needs a value}"; shift 2 ;;
    --architecture) ARCH="${2:?--architecture needs a value}"; shift 2 ;;
    --coupling) COUPLING="${2:?--coupling needs a value}"; shift 2 ;;
    --topology) TOPOLOGY="${2:?--topology needs a value}"; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    *) echo "run_demo: unknown option $1" >&2; usage >&2; exit 2 ;;
  esac
done
PLANT_WEATHER=()  # plant parameters for --weather/--start
if [ -n "$WEATHER" ]; then
  case "$WEATHER" in /*) ;; *) WEATHER="$CALLER_PWD/$WEATHER" ;; esac
  [ -f "$WEATHER" ] || { echo "run_demo: --weather $WEATHER: no such file (expected a TMY3 .csv or EPW .epw)" >&2; exit 2; }
  PLANT_WEATHER=(-p "weather_file:=$WEATHER" -p "weather_start:=${START:-01-01}")
elif [ -n "$START" ]; then
  echo "run_demo: --start needs --weather FILE" >&2; exit 2
fi
if [ -n "$WEATHER" ] && [ "$COMPOSED" -eq 1 ]; then
  echo "run_demo: --weather with --composed: not supported (zones_node takes no weather file); use separate processes" >&2; exit 2
fi
case "$DAYS" in ''|*[!0-9]*) echo "run_demo: --days $DAYS: expected a whole number >= 1" >&2; exit 2 ;; esac
DAYS=$((10#$DAYS))  # 08 is eight, not an octal error
[ "$DAYS" -ge 1 ] || { echo "run_demo: --days $DAYS: expected a whole number >= 1" >&2; exit 2; }
if [ -n "$METHOD" ]; then  # the method table (deepc_ros/control/methods.py) decides; its message names the registered ones
  "$VENV/bin/deepc-ros" methods --check "$METHOD" 2>/dev/null \
    || { echo "run_demo: --method $METHOD: $("$VENV/bin/deepc-ros" methods --check "$METHOD" 2>&1 | sed 's/^deepc-ros methods: //')" >&2; exit 2; }
fi
case "$ZONES" in ''|*[!0-9]*) echo "run_demo: --zones $ZONES: expected a whole number in 1..99" >&2; exit 2 ;; esac
ZONES=$((10#$ZONES))
if [ "$ZONES" -lt 1 ] || [ "$ZONES" -gt 99 ]; then echo "run_demo: --zones $ZONES: expected a whole number in 1..99" >&2; exit 2; fi
if [ "$ZONES" -eq 1 ] && { [ "$COMPOSED" -eq 1 ] || [ -n "$ZONE_METHODS$ZONE_SIZES" ]; }; then
  echo "run_demo: --composed, --zone-methods and --zone-sizes need --zones N (N >= 2)" >&2; exit 2
fi
if [ -z "$ARCH" ] && [ -n "$COUPLING$TOPOLOGY" ]; then
  echo "run_demo: --coupling and --topology need --architecture distributed" >&2; exit 2
fi
if [ -n "$ARCH" ]; then
  if [ "$ARCH" != distributed ]; then
    echo "run_demo: --architecture $ARCH: expected distributed (one controller node per zone exchanging plans; the centralized and decentralized architectures run in the offline study, deepc-ros study --coupled)" >&2; exit 2
  fi
  if [ "$ZONES" -lt 2 ] || [ "$ZONES" -gt 16 ]; then
    echo "run_demo: --architecture distributed needs --zones N with N in 2..16 (a coupled building)" >&2; exit 2
  fi
  if [ "$COMPOSED" -eq 1 ] || [ "$MANAGED" -eq 1 ] || [ -n "$ZONE_METHODS$ZONE_SIZES" ]; then
    echo "run_demo: --architecture distributed: --composed, --managed, --zone-methods and --zone-sizes are not offered" >&2; exit 2
  fi
fi
if [ -n "$ZONE_METHODS" ] && [ -n "$METHOD" ]; then
  echo "run_demo: --method and --zone-methods exclude each other" >&2; exit 2
fi
if [ -z "$IDENT" ]; then
  IDENT="$("$VENV/bin/python" -c 'import yaml,sys; print(yaml.safe_load(open(sys.argv[1]))["/**"]["ros__parameters"]["ident_steps"])' "config/$([ -n "$ARCH" ] && echo zone_controller || echo controller).yaml")"
fi
case "$IDENT" in ''|*[!0-9]*) echo "run_demo: --ident-steps $IDENT: expected a whole number" >&2; exit 2 ;; esac
N_STEPS=$(( IDENT + DAYS * 144 ))
OUT="${OUT:-$ROOT/out/demo-$(date +%Y%m%d-%H%M%S)}"
case "$OUT" in /*) ;; *) OUT="$CALLER_PWD/$OUT" ;; esac  # --out is relative to the caller
if [ -e "$OUT/bag" ]; then echo "run_demo: $OUT/bag already exists" >&2; exit 2; fi
mkdir -p "$OUT/logs"
BAG="$OUT/bag"
LOGS="$OUT/logs"

# Loopback-only discovery (docs/ros2_from_pip.md) and a domain of our own.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( $(od -An -N2 -tu2 /dev/urandom) % 100 + 1 ))}"

if [ -n "$METHOD" ]; then FIRST="$METHOD"; SCHEDULE=""
else SCHEDULE="$("$VENV/bin/deepc-ros" methods --schedule)"; FIRST="${SCHEDULE%%,*}"; fi

# What `ros2 run deepc_ros EXE` would execute, for machines without ros2.
resolve() {
  local exe="$1" prefix
  local IFS=:
  for prefix in ${AMENT_PREFIX_PATH:-}; do
    if [ -x "$prefix/lib/deepc_ros/$exe" ]; then echo "$prefix/lib/deepc_ros/$exe"; return; fi
  done
  echo "$VENV/bin/$exe"
}
node_cmd() {
  if command -v ros2 >/dev/null 2>&1; then echo "ros2 run deepc_ros $1"; else resolve "$1"; fi
}

# --managed: the controllers wait unconfigured for their lifecycle transitions.
MANAGED_ARGS=()
[ "$MANAGED" -eq 1 ] && MANAGED_ARGS=(-p "autostart:=false")

PIDS=()
# Each node leads its own process group, so a signal reaches it even under `ros2 run`.
start() {  # start NAME EXE ROS-ARGS... (logs to $LOGS/NAME.log)
  local name="$1" exe="$2"; shift 2
  start_exe "$name" "$exe" --ros-args "$@"
}
start_exe() {  # start_exe NAME EXE ARGS...: the arguments as given
  local name="$1" exe="$2"; shift 2
  # shellcheck disable=SC2046
  setsid $(node_cmd "$exe") "$@" >"$LOGS/$name.log" 2>&1 &
  PIDS+=("$!")
  eval "PID_$name=$!"
}
stop_group() {  # stop_group PID SIGNAL TIMEOUT_S: signal the group, wait, escalate to SIGKILL
  local pid="$1" sig="$2" t="$3" i
  kill -0 "$pid" 2>/dev/null || return 0
  kill "-$sig" -- "-$pid" 2>/dev/null || true
  for ((i = 0; i < t * 10; i++)); do kill -0 "$pid" 2>/dev/null || return 0; sleep 0.1; done
  echo "run_demo: pid $pid did not stop on SIG$sig within ${t}s; killing it" >&2
  kill -KILL -- "-$pid" 2>/dev/null || true
}
collision() {  # collision NAME: if node NAME exited 3 (another node of its name on this domain), say so
  local log="$LOGS/$1.log"
  if grep -q "error: another" "$log" 2>/dev/null; then
    echo "run_demo: ROS_DOMAIN_ID=$ROS_DOMAIN_ID is in use by another run: $(grep -h -m1 "error: another" "$log")" >&2
    return 0
  fi
  return 1
}
recorder_refused() {  # the recorder refuses to start (exit 3) when another recorder of its name is on the domain
  if ! kill -0 "$PID_recorder" 2>/dev/null; then
    set +e; wait "$PID_recorder"; local code=$?; set -e
    if [ "$code" -eq 3 ] && collision recorder; then exit 3; fi
    echo "run_demo: recorder exited $code at start (see $LOGS/recorder.log)" >&2; exit 1
  fi
}
recorder_started() {  # wait until the recorder passed its name check and opened its bag, or exited
  local i
  for ((i = 0; i < 1200; i++)); do  # 120 s: only a hung recorder uses it up
    grep -q "recording .* into " "$LOGS/recorder.log" 2>/dev/null && return 0
    recorder_refused
    sleep 0.1
  done
  echo "run_demo: the recorder did not open its bag within 120 s (see $LOGS/recorder.log)" >&2
  exit 1
}
cleanup() {
  local pid
  for pid in "${PIDS[@]:-}"; do
    if [ -n "$pid" ]; then stop_group "$pid" TERM 10; fi
  done
  return 0  # the script's own exit code stands
}
trap cleanup EXIT
trap 'exit 130' INT TERM

if [ -n "$ARCH" ]; then
  # One coupled building: its layout, each zone's number, seed and set points (deepc_ros/ros/zones.py).
  CARGS=(--coupling "${COUPLING:-0.3}" --topology "${TOPOLOGY:-chain}")
  [ -n "$METHOD" ] && CARGS+=(--method "$METHOD")
  "$VENV/bin/deepc-ros" zones "$ZONES" --coupled --out "$OUT/zones.yaml" "${CARGS[@]}" \
    >"$LOGS/zones.txt" 2>&1 || { sed 's/^/run_demo: /' "$LOGS/zones.txt" >&2; exit 2; }
  echo "run_demo: ROS_DOMAIN_ID=$ROS_DOMAIN_ID, $(cat "$LOGS/zones.txt"), distributed ($((ZONES + 1)) processes), $IDENT identification + $DAYS x 144 closed-loop steps, out $OUT"
  start recorder recorder_node --params-file config/recorder.yaml -p "out:=$BAG"
  recorder_started  # (as above: a second run stops before its loop's nodes)
  FIRST="${METHOD:-$("$VENV/bin/python" -c 'import yaml,sys; print(yaml.safe_load(open(sys.argv[1]))["/**"]["ros__parameters"]["method"])' config/zone_controller.yaml)}"
  CONTROLLER=/zone_01/controller
  for ((z = 1; z <= ZONES; z++)); do
    ns="$(printf 'zone_%02d' "$z")"
    start "controller_$z" zone_controller_node --params-file config/zone_controller.yaml \
      --params-file "$OUT/zones.yaml" -r "__ns:=/$ns" -r "/clock:=/$ns/clock" \
      -p "ident_steps:=$IDENT"
  done
elif [ "$ZONES" -eq 1 ]; then
  echo "run_demo: ROS_DOMAIN_ID=$ROS_DOMAIN_ID, $IDENT identification + $DAYS x 144 closed-loop steps," \
       "method ${METHOD:-schedule $SCHEDULE}, out $OUT"
  start recorder recorder_node --params-file config/recorder.yaml -p "out:=$BAG"
  # A second run on this domain stops here, at its recorder's name check, before any node of
  # its loop exists: the run already there goes on undisturbed.
  recorder_started
  # With --method no schedule is given: rcl refuses an empty `-p schedule:=` override.
  SCHED_ARGS=()
  [ -n "$SCHEDULE" ] && SCHED_ARGS=(-p "schedule:=$SCHEDULE")
  start controller controller_node --params-file config/controller.yaml \
    -p "ident_steps:=$IDENT" -p "method:=$FIRST" ${SCHED_ARGS[@]+"${SCHED_ARGS[@]}"} \
    ${MANAGED_ARGS[@]+"${MANAGED_ARGS[@]}"}
  CONTROLLER=/controller
  CONTROLLERS=/controller
else
  # One namespace, clock and set of seeds per zone: deepc_ros/ros/zones.py, written as a params file.
  ZARGS=()
  [ -n "$METHOD" ] && ZARGS+=(--method "$METHOD")
  [ -n "$ZONE_METHODS" ] && ZARGS+=(--zone-methods "$ZONE_METHODS")
  [ -n "$ZONE_SIZES" ] && ZARGS+=(--zone-sizes "$ZONE_SIZES")
  "$VENV/bin/deepc-ros" zones "$ZONES" --out "$OUT/zones.yaml" "${ZARGS[@]}" >"$LOGS/zones.txt" \
    || { cat "$LOGS/zones.txt" >&2; exit 2; }
  echo "run_demo: ROS_DOMAIN_ID=$ROS_DOMAIN_ID, $ZONES zones ($([ "$COMPOSED" -eq 1 ] && echo "one composed process" || echo "$((2 * ZONES)) processes")), $IDENT identification + $DAYS x 144 closed-loop steps each, out $OUT"
  cat "$LOGS/zones.txt"
  start recorder recorder_node --params-file config/recorder.yaml -p "out:=$BAG"
  recorder_started  # (as above: a second run stops before its loop's nodes)
  FIRST="$("$VENV/bin/python" -c 'import yaml,sys; print(yaml.safe_load(open(sys.argv[1]))["/zone_01/controller"]["ros__parameters"]["method"])' "$OUT/zones.yaml")"
  CONTROLLER=/zone_01/controller
  CONTROLLERS="$(for ((z = 1; z <= ZONES; z++)); do printf '/zone_%02d/controller,' "$z"; done)"
  CONTROLLERS="${CONTROLLERS%,}"
  if [ "$COMPOSED" -eq 1 ]; then
    ZSET=()
    [ "$MANAGED" -eq 1 ] && ZSET=(--controller-set "autostart:=false")
    start_exe zones zones_node --zones "$ZONES" \
      --plant-params config/plant.yaml --controller-params config/controller.yaml \
      --zones-params "$OUT/zones.yaml" --plant-set "n_steps:=$N_STEPS" \
      --plant-set "wait_for_nodes:=[recorder]" --controller-set "ident_steps:=$IDENT" \
      ${ZSET[@]+"${ZSET[@]}"}
  else
    for ((z = 1; z <= ZONES; z++)); do
      ns="$(printf 'zone_%02d' "$z")"
      start "controller_$z" controller_node --params-file config/controller.yaml \
        --params-file "$OUT/zones.yaml" -r "__ns:=/$ns" -r "/clock:=/$ns/clock" \
        -p "ident_steps:=$IDENT" ${MANAGED_ARGS[@]+"${MANAGED_ARGS[@]}"}
    done
  fi
fi

controllers_died() {  # after a failed call to the controllers: which of them exited, and why
  local name pid
  recorder_refused
  for name in controller controller_1 zones; do  # whichever hosts $CONTROLLER: did it die?
    eval "pid=\${PID_$name:-}"
    if [ -n "$pid" ] && ! kill -0 "$pid" 2>/dev/null; then
      echo "run_demo: $name exited at start; the end of $LOGS/$name.log:" >&2
      tail -n 5 "$LOGS/$name.log" >&2
    fi
  done
}
if [ "$MANAGED" -eq 1 ]; then
  # The lifecycle services, as `ros2 lifecycle set /controller configure` would use them:
  # configure every controller (parameters, identification set up), then activate every one.
  if ! "$VENV/bin/deepc-ros" lifecycle "$CONTROLLERS" configure activate --timeout 60 \
      | sed 's/^/run_demo: /'; then
    controllers_died; exit 1
  fi
fi
# The parameter service, as `ros2 param set /controller method NAME` would use it.
if ! "$VENV/bin/set_method" --node "$CONTROLLER" --timeout 60 "$FIRST"; then
  controllers_died; exit 1
fi
if "$VENV/bin/set_method" --node "$CONTROLLER" --timeout 10 no_such_method 2>"$LOGS/set_method.err"; then
  echo "run_demo: the controller accepted an unknown method" >&2; exit 1
fi
echo "run_demo: rejected as expected: $(cat "$LOGS/set_method.err")"
recorder_refused  # (it waited collision_check s for discovery meanwhile)

WAIT_FOR=()    # the processes that end by themselves (plants, or the composed process)
STOP_AFTER=()  # the processes stopped with SIGINT once those ended
if [ -n "$ARCH" ]; then
  start building building_node --params-file config/coupled_building.yaml \
    --params-file "$OUT/zones.yaml" -p "n_steps:=$N_STEPS" -p "wait_for_nodes:=[recorder]" \
    ${PLANT_WEATHER[@]+"${PLANT_WEATHER[@]}"}
  WAIT_FOR=(building)
  for ((z = 1; z <= ZONES; z++)); do STOP_AFTER+=("controller_$z"); done
  STOP_AFTER+=(recorder)
elif [ "$ZONES" -eq 1 ]; then
  start plant plant_node --params-file config/plant.yaml -p "n_steps:=$N_STEPS" \
    -p "wait_for_nodes:=[recorder]" ${PLANT_WEATHER[@]+"${PLANT_WEATHER[@]}"}
  WAIT_FOR=(plant); STOP_AFTER=(controller recorder)
elif [ "$COMPOSED" -eq 1 ]; then
  WAIT_FOR=(zones); STOP_AFTER=(recorder)
else
  for ((z = 1; z <= ZONES; z++)); do
    ns="$(printf 'zone_%02d' "$z")"
    start "plant_$z" plant_node --params-file config/plant.yaml --params-file "$OUT/zones.yaml" \
      -r "__ns:=/$ns" -r "/clock:=/$ns/clock" -p "n_steps:=$N_STEPS" \
      -p "wait_for_nodes:=[recorder]" ${PLANT_WEATHER[@]+"${PLANT_WEATHER[@]}"}
    WAIT_FOR+=("plant_$z"); STOP_AFTER+=("controller_$z")
  done
  STOP_AFTER+=(recorder)
fi
# Until the loop's processes end; a controller or the recorder that stops meanwhile (another
# run on this domain: exit 3) ends the run, or the plants would hold every step to the end.
loop_alive() {
  local name pid
  for name in "${WAIT_FOR[@]}"; do
    eval "pid=\$PID_$name"; kill -0 "$pid" 2>/dev/null && return 0
  done
  return 1
}
while loop_alive; do
  for name in "${STOP_AFTER[@]}"; do
    eval "pid=\$PID_$name"
    if ! kill -0 "$pid" 2>/dev/null; then
      echo "run_demo: $name stopped while the loop ran; stopping the loop" >&2
      for w in "${WAIT_FOR[@]}"; do eval "wpid=\$PID_$w"; stop_group "$wpid" INT 30; done
      break 2
    fi
  done
  sleep 0.5
done
RC=0
for name in "${WAIT_FOR[@]}"; do
  eval "pid=\$PID_$name"
  set +e; wait "$pid"; code=$?; set -e
  [ "$code" -eq 3 ] && collision "$name" && RC=3
  [ "$code" -eq 0 ] || { echo "run_demo: $name exited $code (see $LOGS/$name.log)" >&2; [ "$RC" -eq 3 ] || RC=1; }
done
for name in "${STOP_AFTER[@]}"; do
  eval "pid=\$PID_$name"
  stop_group "$pid" INT 75  # a controller waits up to ack_timeout (60 s) for the recorder
  set +e; wait "$pid"; code=$?; set -e
  [ "$code" -eq 3 ] && collision "$name" && RC=3
  [ "$code" -eq 0 ] || { echo "run_demo: $name exited $code (see $LOGS/$name.log)" >&2; [ "$RC" -eq 3 ] || RC=1; }
done
if [ "$RC" -eq 3 ]; then  # another run crossed this one: its bag is not one loop's
  echo "run_demo: stopped: another run shares ROS_DOMAIN_ID=$ROS_DOMAIN_ID; bag $BAG is not one loop's record" >&2
  exit 3
fi
grep -h -E "^([a-z_0-9]+/)?plant: " "$LOGS"/plant*.log "$LOGS"/zones.log 2>/dev/null || true
grep -h -E "^(building|zone_[0-9]+): " "$LOGS"/building.log 2>/dev/null || true
grep -h "^zones_node: .* steps/s" "$LOGS"/zones.log 2>/dev/null || true
grep -h -E "^([a-z_0-9]+/)?controller:" "$LOGS"/controller*.log "$LOGS"/zones.log 2>/dev/null || true
grep -h "^recorder: total" "$LOGS/recorder.log" || true
PIDS=()
echo "run_demo: bag $BAG"
# The KPIs of the bag just recorded: closed loop and every method segment, or per zone and the
# total (no rclpy needed).
"$VENV/bin/python" -m deepc_ros.cli kpi "$BAG" || RC=1
exit "$RC"
