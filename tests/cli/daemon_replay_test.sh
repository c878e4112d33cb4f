#!/usr/bin/env bash
# guised replays the sample clip through the whole pipeline into a y4m file that the
# real ffprobe reads back; SIGTERM stops it cleanly with a complete file.
. "$(dirname "$0")/lib.sh"

"$GUISED" --source "replay:$CLIP" --sink "y4m:$T/out.y4m" --frames 90 --stats "$T/stats.json" \
  2>"$T/log"
check "guised --frames 90 exits 0" test $? = 0
check "ffprobe: 90 frames of 1280x720 yuv420p at 30 fps" test "$(probe "$T/out.y4m")" = "1280,720,yuv420p,30/1,90"
check "no partial file left" test -z "$(ls -A "$T" | grep partial)"
check "stats count 90 output frames" test "$(json "$T/stats.json" frames_out)" = 90
check "the log names the source and the sink" grep -q "sink: y4m:$T/out.y4m" "$T/log"

"$GUISED" --source "replay:$CLIP" --sink "y4m:$T/small.y4m" --frames 10 --size 320x240 --fps 15 2>/dev/null
check "--size and --fps are honoured" test "$(probe "$T/small.y4m")" = "320,240,yuv420p,15/1,10"

# SIGTERM: a looping replay runs until stopped, then publishes whole frames only.
"$GUISED" --source "replay:$CLIP?loop=1" --sink "y4m:$T/term.y4m" --size 64x48 2>"$T/term.log" &
pid=$!
grows() { local f; for f in "$T"/.term.y4m.*.partial; do [ -s "$f" ] && return 0; done; return 1; }
check "output grows while running (in a temporary file beside it)" wait_for 20 grows
kill -TERM $pid
wait $pid
check "SIGTERM: exit 0" test $? = 0
check "SIGTERM: the log says why it stopped" grep -q "stopping (SIGTERM)" "$T/term.log"
header=$(head -c 100 "$T/term.y4m" | head -n 1 | wc -c)
size=$(stat -c %s "$T/term.y4m")
frame=$((6 + 64 * 48 * 3 / 2))
check "SIGTERM: the file holds whole frames" test $(( (size - header) % frame )) = 0
finish
