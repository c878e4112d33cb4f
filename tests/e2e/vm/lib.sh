# Helpers of tests/e2e/vm/guest-test (sourced; runs in the guest). bin/vmtool is the test's
# own small V4L2 producer/consumer and frame statistics (vmtool.cpp). Frames are compared
# at 64x48 grey: ref.small (staged by the host) is the sample clip at that size, i.e.
# what the camera shows. Per consumer NAME, results/NAME.times holds one line per frame
# ("unix_time bytes"), NAME.small / NAME.crop the frames squeezed / centre-cropped.
# Every wait here takes its bound from guest-test's waits, which are already scaled by
# the guest's speed factor, and counts from the event it follows; one that runs out says
# what it waited for and how long ("timed out: ...").

passed=0
failed=0
SMALL_W=64 SMALL_H=48
now() { date +%s.%N; }
elapsed() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.1f", b - a }'; }
T0=$(now)
section() { echo; echo "== $* (at $(elapsed "$T0") s)"; }
note() { echo "   $*"; }
timed_out() { note "timed out: waited $2 s for $1"; }  # EVENT SECONDS

# check DESCRIPTION COMMAND...: one PASS:/FAIL: line; the command's output goes to checks.log
check() {
  local what=$1
  shift
  if { echo "-- $what: $*"; "$@"; } >>"$R/checks.log" 2>&1; then
    echo "PASS: $what"
    passed=$((passed + 1))
  else
    echo "FAIL: $what"
    failed=$((failed + 1))
  fi
}
summary() {
  echo
  echo "guest: $passed passed, $failed failed ($(elapsed "$T0") s)"
  [ "$failed" = 0 ]
  exit
}

kv() { awk -v k="$1" '{ for (i = 1; i <= NF; i++) { split($i, a, "="); if (a[1] == k) v = a[2] } } END { print v }' "$2"; }
num_ge() { awk -v a="$1" -v b="$2" 'BEGIN { exit !(a != "" && a + 0 >= b + 0) }'; }
# A < B, both numbers: "none" (nothing measured) or an empty value is not less than anything.
num_lt() { awk -v a="$1" -v b="$2" 'BEGIN { exit !(a ~ /^-?[0-9]+(\.[0-9]+)?$/ && a + 0 < b + 0) }'; }
max_of() { awk -v a="$1" -v b="$2" 'BEGIN { print (a + 0 > b + 0) ? a : b }'; }
grep_fmt() {  # FILE W H FOURCC: v4l2-ctl's format listing shows that size and format
  grep -Eq "Width/Height *: $2/$3" "$1" && grep -Eq "Pixel Format *: '$4'" "$1"
}
wait_capture() {  # DEV TIMEOUT_S
  bin/vmtool caps "$1" "$2" >/dev/null || { timed_out "$1 to offer Video Capture" "$2"; return 1; }
}
wait_log() {  # PATTERN FILE TIMEOUT_S: until a line of FILE matches PATTERN (grep -E)
  local end=$(($(date +%s) + $3))
  until grep -Eq "$1" "$2" 2>/dev/null; do
    [ "$(date +%s)" -lt $end ] || { timed_out "'$1' in $2" "$3"; return 1; }
    sleep 0.2
  done
}

# --- the camera: vmtool writes the clip's frames (made on the host), looped -----------
CAM_PID=
start_camera() {  # yuyv|mjpeg W H [vmtool camera options]
  local kind=$1 w=$2 h=$3
  shift 3
  if [ "$kind" = mjpeg ]; then
    ( exec bin/vmtool camera "$@" $CAM mjpeg "$w" "$h" $CAM_FPS /tmp/cam-mjpeg/*.jpg ) 2>>"$R/camera.log" &
  else
    ( exec bin/vmtool camera "$@" $CAM yuyv "$w" "$h" $CAM_FPS "/tmp/cam-${w}x$h.yuyv" ) 2>>"$R/camera.log" &
  fi
  CAM_PID=$!
  note "camera producer: $kind ${w}x$h at $CAM_FPS fps (pid $CAM_PID)"
}
switch_camera() {  # W H RETRY_S: a new producer at another size. v4l2loopback keeps the
  # format while anyone holds the device open, so the producer asks for the new size again
  # (closing the device between tries) until the daemon has let go of the stalled camera
  # (3 stall timeouts); it says so in its --ready file once it streams at the new size.
  local ready=/tmp/camera.ready t0
  t0=$(now)
  rm -f $ready
  CAM_SWITCHED=0
  start_camera yuyv "$1" "$2" --retry "$3" --ready $ready
  # the retries start once the frames are loaded: seconds under TCG on a loaded host
  local end=$(($(date +%s) + $3 + SWITCH_LOAD_S))
  while [ "$(date +%s)" -lt $end ]; do
    if [ -f $ready ]; then
      CAM_SWITCHED=1
      note "camera producer streams $(cat $ready) after $(elapsed "$t0") s"
      return 0
    fi
    kill -0 "$CAM_PID" 2>/dev/null || break
    sleep 0.2
  done
  if kill -0 "$CAM_PID" 2>/dev/null; then
    timed_out "the producer to stream $1x$2 (--retry $3 s + $SWITCH_LOAD_S s to load its frames)" \
      $(($3 + SWITCH_LOAD_S))
  else
    note "the camera producer exited after $(elapsed "$t0") s"
  fi
  kill "$CAM_PID" 2>/dev/null
  wait "$CAM_PID" 2>/dev/null
  note "camera producer could not switch to $1x$2 ($(tail -1 "$R/camera.log"))"
  CAM_PID=
  return 1
}
wait_camera_ready() {  # FILE: until the producer started with --ready FILE streams
  local end=$(($(date +%s) + DEVICE_WAIT_S))
  until [ -f "$1" ]; do
    kill -0 "$CAM_PID" 2>/dev/null || { note "the camera producer exited"; return 1; }
    [ "$(date +%s)" -lt $end ] || { timed_out "the camera producer to stream" $DEVICE_WAIT_S; return 1; }
    sleep 0.2
  done
  note "camera producer streams $(cat "$1")"
}
stop_camera() {
  [ -n "$CAM_PID" ] || return 0
  kill "$CAM_PID" 2>/dev/null
  wait "$CAM_PID" 2>/dev/null
  CAM_PID=
}

# --- the daemon -------------------------------------------------------------------------
DAEMON_PID=
DAEMON_RUNS=0
if [ -x bin/guised ]; then
  DAEMON_DESC="guised --config guise-vm.toml --source v4l2:$CAM --sink v4l2:$OUT --avatar $AVATAR"
else
  # STAND-IN until daemon/guised is built: an ffmpeg pattern that ignores the camera.
  DAEMON_DESC="STAND-IN ffmpeg testsrc2 -> $OUT (no bin/guised staged)"
fi
start_daemon() {
  DAEMON_RUNS=$((DAEMON_RUNS + 1))
  local log=$R/guised.$DAEMON_RUNS.log t0
  t0=$(now)
  if [ -x bin/guised ]; then
    ( exec bin/guised --config guise-vm.toml --source "v4l2:$CAM" --sink "v4l2:$OUT" \
        --avatar $AVATAR --stats "$R/guised.$DAEMON_RUNS.stats.json" ) >"$log" 2>&1 &
  else
    ( exec ffmpeg -hide_banner -nostdin -loglevel warning -re \
        -f lavfi -i "testsrc2=s=${OUT_W}x${OUT_H}:r=$OUT_FPS" -pix_fmt yuyv422 -f v4l2 $OUT ) >"$log" 2>&1 &
  fi
  DAEMON_PID=$!
  DAEMON_READY=0
  wait_capture $OUT $DAEMON_READY_S && DAEMON_READY=1
  DAEMON_UP_S=$(elapsed "$t0")
  DAEMON_READY_AT=$(now)
  note "daemon run $DAEMON_RUNS (pid $DAEMON_PID): guise device ready=$DAEMON_READY after $DAEMON_UP_S s"
}
stop_daemon() {
  DAEMON_RC=none
  [ -n "$DAEMON_PID" ] || return 0
  kill -TERM "$DAEMON_PID" 2>/dev/null
  local i
  local end=$(($(date +%s) + STOP_S))
  while kill -0 "$DAEMON_PID" 2>/dev/null && [ "$(date +%s)" -lt $end ]; do sleep 0.2; done
  kill -0 "$DAEMON_PID" 2>/dev/null && {
    timed_out "the daemon to exit on SIGTERM" $STOP_S
    note "daemon: SIGKILL"
    kill -9 "$DAEMON_PID"
  }
  wait "$DAEMON_PID" 2>/dev/null
  DAEMON_RC=$?
  [ -x bin/guised ] || DAEMON_RC=0  # the stand-in (ffmpeg) exits 255 on SIGTERM
  note "daemon run $DAEMON_RUNS ended (rc $DAEMON_RC): $(tail -1 "$R/guised.$DAEMON_RUNS.log")"
  DAEMON_PID=
}
check_daemon_alive() { check "the daemon still runs" kill -0 "$DAEMON_PID"; }
check_camera_followed() {  # WHAT: the daemon reads the camera again (guisectl status)
  [ -x bin/guisectl ] || { note "no guisectl staged: camera state not checked"; return; }
  local state end=$(($(date +%s) + FOLLOW_S))
  while :; do
    bin/guisectl status --json >"$R/status.json" 2>&1
    state=$(sed -n 's/.*"camera": *"\([^"]*\)".*/\1/p' "$R/status.json")
    [ "$state" = ok ] && break
    [ "$(date +%s)" -lt $end ] || { timed_out "guisectl status to say camera: ok" $FOLLOW_S; break; }
    sleep 1
  done
  check "the daemon follows the camera again $1 (guisectl status: camera ${state:-?})" test "$state" = ok
  [ "$state" = ok ] ||
    note "the daemon's last camera lines: $(grep 'camera' "$R/guised.$DAEMON_RUNS.log" | tail -4 | tr '\n' '|')"
}

# --- consumers --------------------------------------------------------------------------
# ffmpeg, as OBS-like applications read a camera: framecrc with wall-clock timestamps
# gives the size and arrival time of every frame; every 3rd frame is kept small and grey.
ffmpeg_consume() {  # NAME N (N a multiple of 3)
  local graph="[0:v]split[raw][a];[a]select=not(mod(n\\,3)),split[s][c]"
  graph+=";[s]scale=$SMALL_W:$SMALL_H,format=gray[small]"
  graph+=";[c]crop=min(iw\\,ih*4/3):ih,scale=$SMALL_W:$SMALL_H,format=gray[crop]"
  timeout $CONSUMER_S ffmpeg -hide_banner -nostdin -loglevel info -use_wallclock_as_timestamps 1 \
    -copyts -f v4l2 -i $OUT -filter_complex "$graph" \
    -map "[raw]" -frames:v "$2" -fps_mode passthrough -f framecrc "$R/$1.crc" \
    -map "[small]" -frames:v $(($2 / 3)) -fps_mode passthrough -f rawvideo "$R/$1.small" \
    -map "[crop]" -frames:v $(($2 / 3)) -fps_mode passthrough -f rawvideo "$R/$1.crop" >"$R/$1.log" 2>&1
  CONSUMER_RC=$?
  [ $CONSUMER_RC = 124 ] && timed_out "ffmpeg to read $2 frames from its start" $CONSUMER_S
  awk -F', *' '/^#tb 0:/ { split($0, t, "[: /]+"); tb = t[3] / t[4] }
               !/^#/ { printf "%.6f %d\n", $3 * tb, $5 }' "$R/$1.crc" >"$R/$1.times" 2>/dev/null
  note "ffmpeg consumer $1: rc $CONSUMER_RC, $(frames "$1") frames"
}
# vmtool grab: mmap streaming, as browsers and call clients read a camera
grab() {  # NAME N: in the foreground
  timeout $CONSUMER_S bin/vmtool grab $OUT "$2" "$R/$1" >"$R/$1.fmt" 2>"$R/$1.log"
  CONSUMER_RC=$?
  [ $CONSUMER_RC = 124 ] && timed_out "consumer $1 to read $2 frames from its start" $CONSUMER_S
  note "consumer $1: rc $CONSUMER_RC, $(frames "$1") frames, $(head -1 "$R/$1.fmt")"
}
grab_bg() {  # NAME: in the background until wait_consumer stops it
  ( exec bin/vmtool grab $OUT 1000000 "$R/$1" ) >"$R/$1.fmt" 2>"$R/$1.log" &
  CONSUMER_PID=$!
  CONSUMER_NAME=$1
}
wait_consumer() {  # [SIGNAL]: send SIGNAL first, then wait (at most CONSUMER_STOP_S)
  [ -n "${1:-}" ] && kill -"$1" "$CONSUMER_PID" 2>/dev/null
  local end=$(($(date +%s) + CONSUMER_STOP_S))
  while kill -0 "$CONSUMER_PID" 2>/dev/null && [ "$(date +%s)" -lt $end ]; do sleep 0.2; done
  kill -0 "$CONSUMER_PID" 2>/dev/null && {
    timed_out "consumer $CONSUMER_NAME to exit${1:+ on SIG$1}" $CONSUMER_STOP_S
    note "consumer hangs: SIGKILL"
    kill -9 "$CONSUMER_PID"
  }
  wait "$CONSUMER_PID"
  CONSUMER_RC=$?
  note "consumer $CONSUMER_NAME: rc $CONSUMER_RC, $(frames "$CONSUMER_NAME") frames"
}
frames() { wc -l <"$R/$1.times" 2>/dev/null || echo 0; }
wait_frames() {  # N: until the background consumer has N frames (at most FRAMES_WAIT_S)
  local end=$(($(date +%s) + FRAMES_WAIT_S))
  while [ "$(date +%s)" -lt $end ]; do
    [ "$(frames "$CONSUMER_NAME")" -ge "$1" ] && return 0
    kill -0 "$CONSUMER_PID" 2>/dev/null || { note "consumer $CONSUMER_NAME exited"; return 1; }
    sleep 0.2
  done
  timed_out "consumer $CONSUMER_NAME to reach $1 frames (has $(frames "$CONSUMER_NAME"))" $FRAMES_WAIT_S
  return 1
}
more_frames() {  # N DESCRIPTION: checks that N more frames arrive
  local target=$(($(frames "$CONSUMER_NAME") + $1))
  check "$CONSUMER_NAME: $2 ($1 more frames arrive within $FRAMES_WAIT_S s)" wait_frames $target
}

check_stream() {  # NAME MIN_FRAMES: count and size of the frames the consumer got
  local n sizes want=$((OUT_W * OUT_H * 2))
  n=$(frames "$1")
  sizes=$(awk '{ print $2 }' "$R/$1.times" 2>/dev/null | sort -u | tr '\n' ' ')
  check "$1: $n frames (>= $2)" test "$n" -ge "$2"
  check "$1: every frame is $want bytes, ${OUT_W}x${OUT_H} YUYV (got: ${sizes:-none})" \
    test "$sizes" = "$want "
  if [ -f "$R/$1.fmt" ]; then
    check "$1: the device's format is ${OUT_W}x${OUT_H} YUYV ($(head -1 "$R/$1.fmt"))" \
      grep -q "format=YUYV width=$OUT_W height=$OUT_H " "$R/$1.fmt"
  fi
}
check_not_camera() {  # NAME: no output frame looks like any camera frame
  bin/vmtool ncc $SMALL_W $SMALL_H "$R/$1.small" ref.small >"$R/$1.ncc-small" 2>&1
  bin/vmtool ncc $SMALL_W $SMALL_H "$R/$1.crop" ref.small >"$R/$1.ncc-crop" 2>&1
  local m
  m=$(max_of "$(kv max "$R/$1.ncc-small")" "$(kv max "$R/$1.ncc-crop")")
  check "$1: not the camera image (max NCC with the clip $m < $MAX_CAMERA_NCC)" num_lt "$m" $MAX_CAMERA_NCC
}
gaps() {  # NAME: "max=S at=INDEX n=N"; the first two intervals are the consumer's start-up
  awk '{ if (NR > 3 && $1 - last > max) { max = $1 - last; at = NR - 1 }; last = $1 }
       END { printf "max=%.3f at=%d n=%d\n", max, at, NR }' "$R/$1.times"
}
check_gaps() {  # NAME MAX_S
  gaps "$1" >"$R/$1.gaps"
  local g
  g=$(kv max "$R/$1.gaps")
  check "$1: the output never pauses longer than $2 s (longest gap $g s)" num_lt "$g" "$2"
}
check_frames_after() {  # NAME EPOCH: frames keep arriving after that moment
  local n
  n=$(awk -v t="$2" '$1 > t { n++ } END { print n + 0 }' "$R/$1.times")
  check "$1: frames arrive after the restart ($n)" test "$n" -ge 5
}
check_motion() {  # NAME: the output moves if and only if the avatar moves offline too
  bin/vmtool motion $SMALL_W $SMALL_H "$R/$1.small" >"$R/$1.motion" 2>&1
  local mad distinct
  mad=$(kv max_mad "$R/$1.motion")
  distinct=$(kv distinct "$R/$1.motion")
  if [ ! -f motion-ref.txt ]; then
    note "$1: motion max_mad=$mad distinct=$distinct; not checked (no offline reference: stand-in daemon)"
  elif [ "$(kv moves motion-ref.txt)" = 1 ]; then
    check "$1: the avatar moves, as it does offline on the clip (max change $mad, $distinct distinct frames)" \
      num_ge "$mad" $MIN_MOTION_MAD
  else
    check "$1: the avatar is still, as it is offline on the clip (max change $mad grey levels)" \
      num_lt "$mad" $STILL_MAD
  fi
}

# --- the project's own tests that need real V4L2 devices --------------------------------
run_unit_tests() {  # the V4L2 cases of tests/io skip on a host without v4l2loopback
  local t name rc skipped feeder
  for t in tests/*_test; do
    [ -x "$t" ] || continue
    name=$(basename "$t")
    section "unit tests on the real devices: $name (idle /dev/video12, fed /dev/video13)"
    ( exec bin/vmtool camera /dev/video13 yuyv $CAM_W $CAM_H $CAM_FPS "/tmp/cam-${CAM_W}x${CAM_H}.yuyv" ) \
      2>>"$R/camera.log" &
    feeder=$!
    wait_capture /dev/video13 $DEVICE_WAIT_S
    # the preview tests need Xvfb and llvmpipe: a minute under TCG for nothing V4L2
    GUISE_CACHE=$share GUISE_TEST_LOOPBACK_OUT=/dev/video12 GUISE_TEST_LOOPBACK_IN=/dev/video13 \
      timeout $UNIT_TEST_S "$t" --gtest_brief=1 --gtest_filter=-Preview* >"$R/$name.log" 2>&1
    rc=$?
    [ $rc = 124 ] && timed_out "$name to finish from its start" $UNIT_TEST_S
    kill $feeder
    wait $feeder 2>/dev/null
    skipped=$(sed -n 's/.*\[  SKIPPED \] \([0-9]*\) test.*/\1/p' "$R/$name.log" | head -1)
    grep -E '^\[  (PASSED|FAILED|SKIPPED) ' "$R/$name.log" | sed 's/^/   /'
    grep -E '^\[  SKIPPED \] [A-Za-z]' "$R/$name.log" | sed 's/^/   /'
    check "$name passes in the guest (rc $rc, ${skipped:-0} skipped)" test $rc = 0
  done
}

# --- the browser ----------------------------------------------------------------------
# Chromium takes minutes to start under emulation, so it starts in the background once
# the guise camera is up; its page waits for go.txt before it opens the camera, which
# finish_chromium writes when no other consumer reads (see page.html: v4l2loopback 0.12
# breaks a reader's streaming when another reader starts or stops).
CHROMIUM_PID=
start_chromium() {
  [ "$BROWSER" = 1 ] || return 0
  command -v chromium >/dev/null || return 0
  # the guest's /var is an empty tmpfs: the host's font cache saves Chromium a rebuild
  [ -d fc-cache ] && mkdir -p /var/cache/fontconfig && cp fc-cache/* /var/cache/fontconfig/
  CHROMIUM_T0=$(now)
  mkdir -p /tmp/chromium
  GUISE_CHROMIUM_START_TIMEOUT=$CHROMIUM_START_S GUISE_CHROMIUM_GO_TIMEOUT=$CHROMIUM_GO_S \
  GUISE_CHROMIUM_TIMEOUT=$CHROMIUM_RESULT_S GUISE_CHROMIUM_WAIT=go.txt \
    chromium/open-page /tmp/chromium guise 5 --ipc-connection-timeout=$CHROMIUM_IPC_S \
    2>"$R/chromium-open-page.log" &
  CHROMIUM_PID=$!
  note "chromium started in the background (pid $CHROMIUM_PID)"
}
finish_chromium() {
  section "browser: headless Chromium opened 'guise' with getUserMedia"
  if [ "$BROWSER" != 1 ]; then
    note "NOTE: skipped (GUISE_VM_BROWSER=0); tests/e2e/chromium/run checks the page on the host"
    return
  fi
  if [ -z "$CHROMIUM_PID" ]; then
    check "chromium is installed on the host (apt-get install chromium)" false
    return
  fi
  # nothing else reads the guise device now: let the page open it
  local go_t0
  go_t0=$(now)
  echo go >/tmp/chromium/go.txt
  wait "$CHROMIUM_PID"
  local rc=$?
  note "chromium: result $(elapsed "$CHROMIUM_T0") s after its start, $(elapsed "$go_t0") s after 'go' (rc $rc)"
  # open-page's own account: when the page loaded, when it saw 'go', what timed out
  grep -E '^open-page: (the page|.go.|timed out|chromium exited)' "$R/chromium-open-page.log" |
    sed 's/^/   /'
  cp -r /tmp/chromium "$R/" 2>/dev/null
  python3 chromium/check-result /tmp/chromium/result.json --label guise \
    --size ${OUT_W}x${OUT_H} --camera ref.thumb --max-camera-ncc $MAX_CAMERA_NCC >"$R/chromium-checks.txt" 2>&1
  local line
  while IFS= read -r line; do
    case "$line" in
      PASS:*) echo "$line"; passed=$((passed + 1)) ;;
      FAIL:*) echo "$line"; failed=$((failed + 1)) ;;
      *) note "$line" ;;
    esac
  done <"$R/chromium-checks.txt"
}
