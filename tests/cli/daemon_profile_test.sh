#!/usr/bin/env bash
# The user profile with the real daemon and guisectl (docs/profile.md): `calibrate` saves
# it, a restart uses it (status shows it), a broken one is refused with its JSON path while
# guised goes on as without one, `calibrate --reset` removes it, a folder in its place is
# never replaced, and `guisectl replay --profile` uses one offline.
. "$(dirname "$0")/lib.sh"
PROFILE=$XDG_DATA_HOME/guise/profile.json
export GUISECTL PROFILE

start_daemon() {
  "$GUISED" --source "replay:$CLIP?loop=1" --sink "y4m:$T/out.y4m" --size 320x240 \
    2>>"$T/daemon.log" &
  pid=$!
  wait_for 20 "$GUISECTL" status --json >/dev/null 2>&1
}
stop_daemon() {
  kill -TERM "$pid"
  wait "$pid"
}
# profile FIELD: the status's profile.FIELD ("" when absent)
profile() {
  "$GUISECTL" status --json | python3 -c \
    'import json, sys; print(json.load(sys.stdin)["profile"].get(sys.argv[1], ""))' "$1"
}
export -f profile
state_is() { bash -c '[ "$(profile state)" = "$1" ]' _ "$1"; }
frames_out() { "$GUISECTL" status --json | python3 -c 'import json, sys; print(json.load(sys.stdin)["frames_out"])'; }

start_daemon
check "no profile yet: status says none" state_is none
"$GUISECTL" status >"$T/status.txt"
check "guisectl status has a profile line" grep -q "^profile: *none ($PROFILE)" "$T/status.txt"
"$GUISECTL" subscribe --json >"$T/events" 2>"$T/sub.err" &
sub=$!
check "subscribe registers" wait_for 10 grep -q "subscribed to" "$T/sub.err"
"$GUISECTL" calibrate >/dev/null
check "calibrate is accepted" test $? = 0
check "the completed capture is saved in the profile" wait_for 30 test -f "$PROFILE"
check "event calibrated, saved" wait_for 10 grep -q '"saved":true},"event":"calibrated"' "$T/events"
kill "$sub"; wait "$sub" 2>/dev/null
check "status: in use" wait_for 5 state_is "in use"
check "the profile is version 1 with a 68-point neutral and a date" python3 -c "
import json, sys
p = json.load(open('$PROFILE'))
assert p['version'] == 1 and len(p['neutral']['shape']) == 68, p.keys()
assert all(len(q) == 3 for q in p['neutral']['shape'])
assert p['captured'].endswith('Z') and len(p['captured']) == 20, p['captured']"
captured=$(python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["captured"])' "$PROFILE")
check "nothing else is left beside the profile" test "$(ls -A "$(dirname "$PROFILE")")" = profile.json
cp "$PROFILE" "$T/good.json"
stop_daemon

# A restart uses it from the start.
start_daemon
check "after a restart the profile is in use" state_is "in use"
check "... the one captured before ($captured)" test "$(profile captured)" = "$captured"
check "the log names the profile at start" \
  grep -qF "profile: $PROFILE (neutral face of $captured, 0 expressions)" "$T/daemon.log"
"$GUISECTL" status >"$T/status.txt"
check "guisectl status: profile in use, its path and date" \
  grep -qF "profile:    in use ($PROFILE, captured $captured, 0 expressions)" "$T/status.txt"
stop_daemon

# A broken profile: refused with the file and the JSON path; guised runs as without one.
python3 - "$PROFILE" <<'EOF'
import json, sys
p = json.load(open(sys.argv[1]))
p["neutral"]["shape"][12] = "nose"
json.dump(p, open(sys.argv[1], "w"))
EOF
cp "$PROFILE" "$T/broken.json"
start_daemon
check "a broken profile is refused" state_is refused
check "status names the JSON path" sh -c "\"\$GUISECTL\" status --json | grep -q '/neutral/shape/12: expected \[x, y, z\]'"
check "the warning names the file, the JSON path and what to do" \
  grep -qF "profile: $PROFILE: /neutral/shape/12: expected [x, y, z], finite numbers of millimetres; fix the file" "$T/daemon.log"
n=$(frames_out)
check "frames still go out" wait_for 20 bash -c "[ \$(\"\$GUISECTL\" status --json | python3 -c 'import json,sys; print(json.load(sys.stdin)[\"frames_out\"])') -gt $((n + 30)) ]"
check "the broken profile is left as it was" cmp -s "$PROFILE" "$T/broken.json"

"$GUISECTL" calibrate --reset >"$T/reset.out"
check "calibrate --reset succeeds" test $? = 0
check "calibrate --reset removes the profile" test ! -e "$PROFILE"
check "status: none after the reset" state_is none

# A folder where the profile goes is never replaced nor removed.
mkdir "$PROFILE"
"$GUISECTL" calibrate --reset 2>"$T/err"
check "calibrate --reset of a folder: exit 1" test $? = 1
check "... says it is a folder" grep -qF "$PROFILE: is a folder, not a profile file" "$T/err"
"$GUISECTL" calibrate >/dev/null
check "a capture that cannot be saved: status unsaved, with the reason" wait_for 30 state_is unsaved
check "... the error is logged" wait_for 5 grep -qF "not saved: $PROFILE: is a folder" "$T/daemon.log"
check "the folder is still there, and nothing beside it" \
  sh -c "[ -d '$PROFILE' ] && [ \"\$(ls -A '$(dirname "$PROFILE")')\" = profile.json ]"
check "guised still runs" kill -0 "$pid"
stop_daemon
rmdir "$PROFILE"

# The guided capture: a second one is refused while it runs; Ctrl-C in guisectl cancels it
# and the old profile stays, byte for byte.
cp "$T/good.json" "$PROFILE"
start_daemon
# (A background job of a script ignores SIGINT: the wrapper gives guisectl the terminal's
# default, so that kill -INT is a real Ctrl-C.)
python3 -c 'import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_DFL); os.execv(sys.argv[1], sys.argv[1:])' \
  "$GUISECTL" calibrate --expressions joy surprise >"$T/capture.out" 2>"$T/capture.err" &
capture=$!
check "the guided capture prompts for the neutral face first" \
  wait_for 20 grep -qF "[1/3] neutral: look at the camera with a relaxed, neutral face" "$T/capture.err"
check "... with a countdown" wait_for 10 grep -qE "^  in [0-9]+\.\.\.$" "$T/capture.err"
check "status: capturing" state_is capturing
"$GUISECTL" calibrate --expressions joy 2>"$T/err"
check "a second capture meanwhile: exit 1" test $? = 1
check "... busy, saying why" grep -qF "busy: calibrate --expressions: a capture is already running" "$T/err"
"$GUISECTL" calibrate --expressions neutral 2>"$T/err"
check "a bad expression name is refused at once" grep -qF "'neutral' is not an expression name" "$T/err"
kill -INT "$capture"
wait "$capture" 2>/dev/null
check "Ctrl-C: guised cancels the capture" \
  wait_for 10 grep -qF "calibrate --expressions: cancelled (the client went); the profile is unchanged" "$T/daemon.log"
check "... the old profile is left byte for byte" cmp -s "$PROFILE" "$T/good.json"
check "... and in use again" state_is "in use"
check "guised still runs" kill -0 "$pid"
stop_daemon
rm "$PROFILE"

# Offline: replay --profile. guisectl replay runs no engine thread: under ThreadSanitizer
# (tests/sanitize/run.sh tsan, which runs this test for the daemon's threads above) there
# is nothing for it to check there, and its four replays took about 90 s; AddressSanitizer
# and the plain build run them.
if [ "${GUISE_SANITIZED:-}" = tsan ]; then
  echo "note: the offline replays are left to the asan and plain runs (single-threaded)"
  finish
  exit
fi
"$GUISECTL" replay "$CLIP" --size 160x120 --quiet --out "$T/plain.y4m"
"$GUISECTL" replay "$CLIP" --size 160x120 --quiet --profile "$T/good.json" --out "$T/profiled.y4m"
check "replay --profile renders" test $? = 0
check "... not what a capture from the recording gives" sh -c "! cmp -s '$T/plain.y4m' '$T/profiled.y4m'"
"$GUISECTL" replay "$CLIP" --size 160x120 --quiet --profile "$T/broken.json" --out "$T/bad.y4m" 2>"$T/err"
check "replay --profile with a broken one: exit 64" test $? = 64
check "... naming the JSON path" grep -qF "/neutral/shape/12" "$T/err"
check "... and writing nothing" test ! -e "$T/bad.y4m"
"$GUISECTL" replay "$CLIP" --quiet --profile "$T/none.json" --out "$T/bad.y4m" 2>"$T/err"
check "replay --profile with a missing file: refused ($(cat "$T/err"))" \
  sh -c "grep -qF 'none.json' '$T/err' && [ ! -e '$T/bad.y4m' ]"
# A profile made from a recording: the neutral face, or the guided capture timed on the
# recording's frames (the 4 s clip ends before a second step could complete).
"$GUISECTL" replay "$CLIP" --size 160x120 --quiet --out "$T/r.y4m" --save-profile "$T/from-clip.json"
check "replay --save-profile saves the recording's neutral face" \
  python3 -c "import json; p = json.load(open('$T/from-clip.json')); assert len(p['neutral']['shape']) == 68 and p['expressions'] == {}"
"$GUISECTL" replay "$CLIP" --size 160x120 --quiet --out "$T/r.y4m" --save-profile "$T/short.json" \
  --capture-expressions joy 2>"$T/err"
check "replay --capture-expressions on a clip too short: exit 65" test $? = 65
check "... saying the recording ended first" grep -qF "the recording ended before the capture completed; nothing was saved" "$T/err"
check "... and saving nothing" test ! -e "$T/short.json"
finish
