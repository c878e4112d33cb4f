# The camera portal and the browsers (sourced by ./run while guised publishes moving
# frames; the node must exist before the portal starts: xdg-desktop-portal 1.16 decides
# IsCameraPresent once, at its start).
chromium_dir=$src/tests/e2e/chromium
# browser_checks NAME RESULT.json: the page's result (tests/e2e/chromium/check-result: the
# "guise" label, frames, none of them the camera image) counted here, and moving frames.
browser_checks() {
  "$chromium_dir/check-result" "$2" --label guise --camera "$work/camera.gray" \
    --max-camera-ncc $MAX_CAMERA_NCC | sed "s/ chromium: / $1: /" | tee "$work/$1-checks.txt"
  passed=$((passed + $(grep -c '^PASS:' "$work/$1-checks.txt")))
  failed=$((failed + $(grep -c '^FAIL:' "$work/$1-checks.txt")))
  local r
  r=$(cat "$2" 2>/dev/null)
  check "$1: the frames move" test "$(jget "$r" frames_differ)" = True
}
if portal_start; then
  portal_up=1
  p=$(timeout "$(scaled 60)" $py "$here/portal-check.py" guise 30 "$work/portal-gst.log")
  echo "portal: ${p:-no answer}"
  check "portal: a camera is present" test "$(jget "$p" present)" = True
  check "portal: AccessCamera granted, 30 frames through OpenPipeWireRemote's fd" \
    test "$(jget "$p" frames)" -ge 30 2>/dev/null

  # Chromium: its PipeWire camera (through the portal) behind a feature flag. Its own
  # capture code has a race (a CHECK in video_capture_pipewire.cc kills the capture process
  # about one run in eight, and no frame comes): one retry, said in the log.
  if command -v chromium >/dev/null; then
    chromium_once() {
      rm -rf "$work/chromium"
      # the page needs 1 to 2 s for its 10 frames: a capture that died gives up soon
      GUISE_CHROMIUM_START_TIMEOUT=$(scaled 60) GUISE_CHROMIUM_TIMEOUT=$(scaled 15) \
        "$chromium_dir/open-page" "$work/chromium" guise 10 --enable-features=WebRtcPipeWireCamera \
        --vmodule='*pipewire*=1,*camera_portal*=1' \
        2>"$work/chromium-open-page.log"
      [ -s "$work/chromium/result.json" ] && grep -q '"ok":true' "$work/chromium/result.json"
    }
    if ! chromium_once; then
      mv "$work/chromium" "$work/chromium-try1"
      echo "pipewire: Chromium's first try got no frame ($(grep -ho 'Check failed[^"]*' "$work/chromium-try1/chromium.log" | head -1 | cut -c1-160)$(cut -c1-200 "$work/chromium-try1/result.json" 2>/dev/null)); retrying once (logs in $work/chromium-try1)"
      chromium_once
    fi
    browser_checks chromium "$work/chromium/result.json"
  else
    echo "pipewire: chromium is missing: its check is skipped"
  fi

  # Firefox ESR: cameras through the portal with media.webrtc.camera.allow-pipewire.
  if command -v firefox-esr >/dev/null; then
    ff=$work/firefox
    firefox_once() {
      rm -rf "$ff"
      mkdir -p "$ff/profile"
      cp "$chromium_dir/page.html" "$ff/page.html"
      cat >"$ff/profile/user.js" <<'EOF'
user_pref("media.webrtc.camera.allow-pipewire", true);
user_pref("media.navigator.permission.disabled", true);
user_pref("media.navigator.streams.fake", false);
user_pref("devtools.console.stdout.content", true);
user_pref("browser.shell.checkDefaultBrowser", false);
user_pref("browser.aboutwelcome.enabled", false);
user_pref("datareporting.policy.dataSubmissionEnabled", false);
user_pref("toolkit.telemetry.reportingpolicy.firstRun", false);
EOF
      firefox-esr --headless --no-remote --profile "$ff/profile" \
        "file://$ff/page.html?label=guise&frames=10" >"$ff/firefox.log" 2>&1 &
      fpid=$!
      track $fpid
      wait_until "$(scaled 60)" grep -q 'GUISE-RESULT' "$ff/firefox.log"
      kill $fpid 2>/dev/null
      wait $fpid 2>/dev/null
      # Firefox prints console.log's argument as a JSON string: console.log: "GUISE-RESULT {...}"
      $py -c 'import json, sys
lines = [l for l in open(sys.argv[1], errors="replace") if "GUISE-RESULT" in l]
if lines:
    text = lines[-1].split("console.log: ", 1)[-1].strip()
    text = json.loads(text) if text.startswith("\"") else text
    print(text.split("GUISE-RESULT ", 1)[1])' "$ff/firefox.log" >"$ff/result.json"
      grep -q '"ok": *true' "$ff/result.json"
    }
    # Firefox's first try listed no camera (NotFoundError) in 2 of 9 runs here though the
    # node was there (docs/testing.md). One retry, said in the log.
    if ! firefox_once; then
      rm -rf "$work/firefox-try1"
      mv "$ff" "$work/firefox-try1"
      echo "pipewire: Firefox's first try failed ($(cut -c1-200 "$work/firefox-try1/result.json")); retrying once (logs in $work/firefox-try1)"
      firefox_once
    fi
    browser_checks firefox "$ff/result.json"
  else
    echo "pipewire: firefox-esr is missing: its check is skipped"
  fi
else
  check "the camera portal starts (see $PW_LOGS/portal.log)" false
fi
