#!/usr/bin/env bash
# guised never needs a PipeWire server: with `--sink pipewire` and no server (lib.sh's
# XDG_RUNTIME_DIR is an empty folder) it starts, says so once, keeps trying quietly and
# feeds the other sinks; status shows the sink as "no server". The default output names
# PipeWire in its message when it finds neither a server nor the loopback device.
# (tests/e2e/pipewire runs the sink against a real server.)
. "$(dirname "$0")/lib.sh"

"$GUISED" --source "replay:$CLIP" --sink pipewire --sink "y4m:$T/out.y4m" --size 320x240 \
  --frames 75 2>"$T/log"
rc=$?
if grep -q 'built without PipeWire' "$T/log"; then
  echo "skipped: this guised was built without libpipewire-0.3"
  exit 77
fi
check "guised runs without a PipeWire server (exit 0)" test $rc = 0
check "the y4m sink beside it got every frame" test "$(probe "$T/out.y4m")" = "320,240,yuv420p,30/1,75"
check "one log line names the socket it looked for" \
  test "$(grep -c "no PipeWire server at $XDG_RUNTIME_DIR/pipewire-0" "$T/log")" = 1
check "it says the other sinks go on" grep -q 'the other sinks go on' "$T/log"

# status while it waits for a server
"$GUISED" --source "replay:$CLIP?loop=1" --sink pipewire:Work --size 64x48 2>"$T/run.log" &
pid=$!
status_ok() {
  "$GUISECTL" status --json >"$T/status.json" 2>/dev/null &&
    python3 -c 'import json,sys; o=json.load(open(sys.argv[1]))["outputs"][0]
sys.exit(0 if o["state"] == "no server" and o["consumers"] == 0 and "pipewire:Work" in o["sink"] else 1)' "$T/status.json"
}
check "status: the sink 'pipewire:Work' is waiting (no server, 0 consumers)" wait_for 20 status_ok
check "status (human): a sink line" sh -c "'$GUISECTL' status | grep -q '^sink: *pipewire:Work.*no server, 0 consumers'"
kill -TERM $pid
wait $pid
check "SIGTERM: exit 0" test $? = 0

# The default output: no server and (on this machine) no loopback device.
if ! ls /dev/video* >/dev/null 2>&1; then
  "$GUISED" --source "replay:$CLIP" --frames 1 2>"$T/auto.log"
  check "no output found: a start-up error" test $? != 0
  check "the message names the PipeWire socket and the loopback device" \
    grep -q "no PipeWire server answers at $XDG_RUNTIME_DIR/pipewire-0.*v4l2loopback" "$T/auto.log"
fi
finish
