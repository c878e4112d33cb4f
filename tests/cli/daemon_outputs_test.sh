#!/usr/bin/env bash
# guised's y4m sinks: devices and standard output written in place, bad targets refused
# at start (not at exit), a lost output failing the run.
. "$(dirname "$0")/lib.sh"

run() { "$GUISED" --source "replay:$CLIP" --size 64x48 --frames 5 "$@"; }

run --sink y4m:/dev/null 2>"$T/log"
check "y4m:/dev/null exits 0" test $? = 0
check "/dev/null is still a character device" test -c /dev/null

run --sink y4m:- 2>"$T/log" >"$T/stdout.y4m"
check "y4m:- writes the stream to standard output" test "$(probe "$T/stdout.y4m")" = "64,48,yuv420p,30/1,5"

mkdir "$T/folder"
run --sink "y4m:$T/folder" 2>"$T/log"
rc=$?
check "y4m:FOLDER is refused at start" test $rc -ne 0 -a $rc -lt 128
check "y4m:FOLDER: the message says it is a folder" grep -q "is a folder" "$T/log"
check "y4m:FOLDER: nothing left beside it" test -z "$(ls -A "$T" | grep partial)"

run --sink "y4m:$T/same.y4m" --sink "y4m:$T/./same.y4m" 2>"$T/log"
rc=$?
check "one y4m file named twice is refused" test $rc -ne 0 -a $rc -lt 128
check "one y4m file twice: the message says so" grep -q "same file" "$T/log"
check "one y4m file twice: nothing written" test ! -e "$T/same.y4m"

run --sink y4m:/dev/full 2>"$T/log"
rc=$?
check "y4m:/dev/full fails the run" test $rc -ne 0 -a $rc -lt 128
check "y4m:/dev/full: the log names the device" grep -q "/dev/full" "$T/log"
check "/dev/full is still a character device" test -c /dev/full
finish
