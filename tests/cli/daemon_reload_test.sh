#!/usr/bin/env bash
# A reload (SIGHUP or `guisectl reload`) applies what changed in the file since it was
# last loaded and keeps what the user chose live (`avatar use`, `set`, command-line
# options); it warns only about restart-only keys that really changed.
. "$(dirname "$0")/lib.sh"
CONF=$T/guise.toml
cat >"$CONF" <<'EOF'
[avatar]
name = "mask"

[transfer]
alpha = 0.3
EOF
"$GUISED" --config "$CONF" --source "replay:$CLIP?loop=1" --sink "y4m:$T/out.y4m" \
  --size 320x240 --avatar cartoon 2>>"$T/daemon.log" &
pid=$!
wait_for 30 "$GUISECTL" status --json >/dev/null 2>&1
avatar() { "$GUISECTL" status --json | python3 -c 'import json,sys; print(json.load(sys.stdin)["avatar"])'; }
reloads() { grep -c "reloaded $CONF" "$T/daemon.log"; }
hup() {  # hup N: sends SIGHUP and waits for the N-th reload to be logged
  kill -HUP $pid
  wait_for 20 sh -c "[ \$(grep -c 'reloaded $CONF' '$T/daemon.log') -ge $1 ]"
}

check "the command line's avatar is used" test "$(avatar)" = cartoon
check "SIGHUP reloads" hup 1
check "an unchanged file keeps the command line's --avatar" test "$(avatar)" = cartoon
check "an unchanged file: no restart warning (--size, --sink were not re-applied)" \
  sh -c "! grep -q 'next restart' '$T/daemon.log'"

"$GUISECTL" avatar use robot >/dev/null
"$GUISECTL" set alpha 0.5 >/dev/null
check "SIGHUP again" hup 2
check "the avatar the user chose stays" test "$(avatar)" = robot
check "the alpha the user set stays" test "$("$GUISECTL" get alpha)" = 0.5
"$GUISECTL" reload >/dev/null
check "guisectl reload keeps them too" sh -c "[ \"\$('$GUISECTL' get alpha)\" = 0.5 ]"
check "still no restart warning" sh -c "! grep -q 'next restart' '$T/daemon.log'"

cat >"$CONF" <<'EOF'
[avatar]
name = "mask"

[transfer]
alpha = 0.4

[output]
width = 640
EOF
check "SIGHUP after an edit" hup 4
check "a key the edit changed is applied" test "$("$GUISECTL" get alpha)" = 0.4
check "a key the edit did not change keeps the user's value" test "$(avatar)" = robot
check "the restart warning names just the restart-only key that changed" \
  grep -q "reload: output.width changed; it takes effect at the next restart" "$T/daemon.log"
check "... once" test "$(grep -c 'next restart' "$T/daemon.log")" = 1
kill -TERM $pid; wait $pid
check "SIGTERM: exit 0" test $? = 0
finish
