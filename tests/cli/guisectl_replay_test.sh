#!/usr/bin/env bash
# guisectl replay: one output frame per input frame, deterministic, clear errors.
. "$(dirname "$0")/lib.sh"

"$GUISECTL" replay "$CLIP" --avatar cartoon --out "$T/a.y4m" --size 320x240 -q
check "replay exits 0" test $? = 0
check "one frame per input frame" test "$(probe "$T/a.y4m")" = "320,240,yuv420p,30/1,120"
"$GUISECTL" replay "$CLIP" --avatar cartoon --out "$T/b.y4m" --size 320x240 -q
check "deterministic: two runs are byte-identical" cmp -s "$T/a.y4m" "$T/b.y4m"
"$GUISECTL" replay "$CLIP" --avatar robot --framing keep --size 176x144 --out "$T/k.y4m" -q
check "--framing keep at the clip's size" test "$(probe "$T/k.y4m" | cut -d, -f1,2)" = "176,144"
"$GUISECTL" replay /nonexistent.mp4 --out "$T/x.y4m" 2>"$T/err"
rc=$?
check "missing input: non-zero exit with the path" test $rc -ne 0 -a $rc -lt 128
check "missing input: message names the file" grep -q "/nonexistent.mp4" "$T/err"
"$GUISECTL" replay "$CLIP" --framing zoom --out "$T/x.y4m" 2>"$T/err"
check "bad --framing is refused" grep -q "use portrait, letterbox or keep" "$T/err"
check "nothing written on error" test ! -e "$T/x.y4m"
"$GUISECTL" replay --help >"$T/help"
check "replay --help" grep -q -- "--framing" "$T/help"
# Outputs that are not regular files: written in place, never renamed onto.
"$GUISECTL" replay "$CLIP" --avatar mask --size 64x48 --out /dev/null -q
check "--out /dev/null exits 0" test $? = 0
check "/dev/null is still a character device" test -c /dev/null
"$GUISECTL" replay "$CLIP" --avatar mask --size 64x48 --out - -q >"$T/stdout.y4m"
check "--out - writes the stream to standard output" test "$(probe "$T/stdout.y4m")" = "64,48,yuv420p,30/1,120"
"$GUISECTL" replay "$CLIP" --avatar mask --size 64x48 --out - -q | head -c 9 >"$T/head"
check "--out - into a pipe that closes early" test "$(cat "$T/head")" = YUV4MPEG2
mkfifo "$T/fifo.y4m"
cat "$T/fifo.y4m" >"$T/from-fifo.y4m" &
reader=$!
"$GUISECTL" replay "$CLIP" --avatar mask --size 64x48 --out "$T/fifo.y4m" -q
rc=$?
wait $reader
check "--out FIFO exits 0" test $rc = 0
check "--out FIFO: the reader gets frames" test "$(probe "$T/from-fifo.y4m" | cut -d, -f1-4)" = "64,48,yuv420p,30/1"
check "the FIFO is still a FIFO" test -p "$T/fifo.y4m"
"$GUISECTL" replay "$CLIP" --avatar mask --size 64x48 --out /dev/full -q 2>"$T/err"
rc=$?
check "--out /dev/full fails with a clear message" test $rc -ne 0 -a $rc -lt 128
check "--out /dev/full: names the device" grep -q "/dev/full" "$T/err"
check "/dev/full is still a character device" test -c /dev/full
mkdir "$T/folder"
"$GUISECTL" replay "$CLIP" --avatar mask --size 64x48 --out "$T/folder" -q 2>"$T/err"
check "--out FOLDER is refused" test $? -ne 0
check "--out FOLDER: says it is a folder" grep -q "a folder" "$T/err"
check "--out FOLDER: nothing left beside it" test -z "$(ls -A "$T" | grep partial)"
finish
