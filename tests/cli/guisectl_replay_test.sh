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
finish
