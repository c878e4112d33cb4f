# A private, headless PipeWire session for the e2e harness (sourced by ./run): its own
# D-Bus session bus, pipewire, wireplumber and (on request) xdg-desktop-portal, all in
# one runtime folder, without systemd. Every process it starts is recorded in
# $PW_RUN/pids; session_stop kills exactly those (newest first), never anything by name.
#
#   session_start WORK        WORK/run becomes XDG_RUNTIME_DIR (0700), WORK/logs the logs
#   server_start / server_stop  pipewire + wireplumber alone (the fault tests restart them)
#   portal_start              xdg-desktop-portal with an Access backend declared (the
#                             camera is pre-granted to unsandboxed apps, app id "", by
#                             session_start)
#   session_stop              everything started here
#   track PID                 records a PID this harness started (guised, consumers)

session_start() {
  PW_WORK=$1
  PW_RUN=$PW_WORK/run
  PW_LOGS=$PW_WORK/logs
  mkdir -p "$PW_RUN" "$PW_LOGS" "$PW_WORK/data" "$PW_WORK/portals" && chmod 0700 "$PW_RUN"
  : >"$PW_RUN/pids"
  export XDG_RUNTIME_DIR=$PW_RUN
  unset PIPEWIRE_REMOTE PIPEWIRE_RUNTIME_DIR
  # D-Bus-activated services (the permission store) get the bus's environment: set first.
  export XDG_DATA_HOME=$PW_WORK/data
  export XDG_CONFIG_HOME=$PW_WORK/config
  export XDG_DESKTOP_PORTAL_DIR=$PW_WORK/portals
  export XDG_CURRENT_DESKTOP=guisetest
  # xdg-desktop-portal 1.16 exports the Camera portal only when some portal file names an
  # Access backend. None runs; the permission is pre-granted in portal_start.
  cat >"$PW_WORK/portals/guisetest.portal" <<'EOF'
[portal]
DBusName=org.freedesktop.impl.portal.desktop.guisetest
Interfaces=org.freedesktop.impl.portal.Access;
UseIn=guisetest
EOF
  local out
  out=$(dbus-daemon --session --fork --nopidfile --print-address=1 --print-pid=1 \
    --address="unix:path=$PW_RUN/bus") || return 1
  DBUS_SESSION_BUS_ADDRESS=$(echo "$out" | sed -n 1p)
  export DBUS_SESSION_BUS_ADDRESS
  track "$(echo "$out" | sed -n 2p)"
  # Unsandboxed callers have app id "": grant them the camera (table devices, id camera)
  # before WirePlumber starts: it reads the entry at its start to give the portal's
  # clients the camera nodes. This also starts the permission store (D-Bus activation).
  gdbus call --session --dest org.freedesktop.impl.portal.PermissionStore \
    --object-path /org/freedesktop/impl/portal/PermissionStore \
    --method org.freedesktop.impl.portal.PermissionStore.SetPermission \
    devices true camera '' "['yes']" >/dev/null || return 1
  server_start
}

track() { echo "$1" >>"$PW_RUN/pids"; }

# wait_until SECONDS CMD...: polls CMD every 0.1 s until it succeeds or SECONDS pass.
wait_until() {
  local end=$(($(date +%s%N) + $1 * 1000000000))
  shift
  while ! "$@" >/dev/null 2>&1; do
    [ "$(date +%s%N)" -lt "$end" ] || return 1
    sleep 0.1
  done
}

server_start() {
  pipewire >>"$PW_LOGS/pipewire.log" 2>&1 &
  PW_PID=$!
  track $PW_PID
  wait_until 10 test -S "$PW_RUN/pipewire-0" || { echo "pipewire did not start: $PW_LOGS/pipewire.log"; return 1; }
  wireplumber >>"$PW_LOGS/wireplumber.log" 2>&1 &
  WP_PID=$!
  track $WP_PID
  wait_until 10 pw-cli info 0 || { echo "pipewire does not answer: $PW_LOGS/pipewire.log"; return 1; }
}

# Kills this session's pipewire (SIGKILL: a crash, not a clean exit) and its wireplumber.
server_stop() {
  kill -9 "$PW_PID" 2>/dev/null
  kill "$WP_PID" 2>/dev/null
  wait "$PW_PID" "$WP_PID" 2>/dev/null
  rm -f "$PW_RUN/pipewire-0" "$PW_RUN/pipewire-0.lock"
}

portal_start() {
  /usr/libexec/xdg-desktop-portal -r -v >"$PW_LOGS/portal.log" 2>&1 &
  track $!
  _portal_has_camera() {
    gdbus introspect --session --dest org.freedesktop.portal.Desktop \
      --object-path /org/freedesktop/portal/desktop | grep -q org.freedesktop.portal.Camera
  }
  wait_until 10 _portal_has_camera
}

session_stop() {
  [ -f "$PW_RUN/pids" ] || return 0
  local pid
  for pid in $(tac "$PW_RUN/pids"); do kill "$pid" 2>/dev/null; done
  for pid in $(tac "$PW_RUN/pids"); do
    wait_until 2 sh -c "! kill -0 $pid" || kill -9 "$pid" 2>/dev/null
  done
  rm -f "$PW_RUN/pids"
}
