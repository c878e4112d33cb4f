# The e2e harness's speed factor (sourced by tests/e2e/vm/run, tests/e2e/vm/guest-test and
# tests/e2e/chromium/run; docs/testing.md). Every wait of the harness is a base figure,
# sized for a machine of normal speed, times the factor of the machine it runs on:
#
#   speed_measure ITERATIONS REFERENCE_S
#     times a fixed small CPU workload once: two shell loops of ITERATIONS steps each,
#     side by side (two, because the guest has two vCPUs: a guest with one, or a host
#     whose cores are busy, runs them at half speed or less). Sets
#       SPEED_S       the workload's wall time, seconds
#       SPEED_REF_S   REFERENCE_S, its time on a machine of normal speed
#       SPEED_FACTOR  SPEED_S / REFERENCE_S, at least 1 (a fast machine keeps the base
#                     waits), two decimals
#   speed_measure_guest / speed_measure_host
#     the same with this file's figures for a qemu guest (TCG) and for the host itself
#   speed_line        "speed factor F (...)" for the logs
#   scaled S          S seconds times SPEED_FACTOR, rounded up to whole seconds
#
# A shell loop, not a tight compiled loop: under qemu's TCG a tight loop is translated
# once and runs near native speed, while what the harness waits for (programs starting,
# ffmpeg, Chromium, the daemon) is branchy code, as the shell's interpreter is.

speed_measure() {
  local n=$1 t0 t1 p1 p2
  SPEED_REF_S=$2
  _speed_loop() { local i=0; while [ $i -lt "$1" ]; do i=$((i + 1)); done; }
  t0=$(date +%s.%N)
  _speed_loop "$n" &
  p1=$!
  _speed_loop "$n" &
  p2=$!
  wait $p1 $p2
  t1=$(date +%s.%N)
  SPEED_S=$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.2f", b - a }')
  SPEED_FACTOR=$(awk -v s="$SPEED_S" -v r="$SPEED_REF_S" 'BEGIN { f = s / r; printf "%.2f", f < 1 ? 1 : f }')
}

# The reference figures: the workload's wall time on a quiet machine of the kind the suite
# runs on (Debian 12, 2 cores), in a guest with 2 vCPUs and natively (docs/testing.md).
GUEST_SPEED_ITERATIONS=30000 GUEST_SPEED_REF_S=3.0
HOST_SPEED_ITERATIONS=100000 HOST_SPEED_REF_S=0.45
speed_measure_guest() { speed_measure $GUEST_SPEED_ITERATIONS $GUEST_SPEED_REF_S; }
speed_measure_host() { speed_measure $HOST_SPEED_ITERATIONS $HOST_SPEED_REF_S; }

speed_line() {
  echo "speed factor $SPEED_FACTOR (a fixed shell workload took $SPEED_S s, $SPEED_REF_S s at normal speed)"
}

scaled() { awk -v s="$1" -v f="${SPEED_FACTOR:-1}" 'BEGIN { v = s * f; r = int(v); print (r < v) ? r + 1 : r }'; }
