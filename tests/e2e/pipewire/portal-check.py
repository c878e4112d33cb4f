#!/usr/bin/python3
"""Walks the camera portal as a browser does, then reads frames through the fd it gives.

portal-check.py NODE FRAMES LOG
  org.freedesktop.portal.Camera: IsCameraPresent, AccessCamera (waits for the Request's
  Response), OpenPipeWireRemote -> a PipeWire fd that sees only cameras; then
  gst-launch-1.0 pipewiresrc fd=FD target-object=NODE num-buffers=FRAMES on that fd.
Prints one JSON line; exit 0 when the frames arrived.
"""
import json
import os
import subprocess
import sys

import dbus
from dbus.mainloop.glib import DBusGMainLoop
from gi.repository import GLib


def main():
    node, frames, log = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    DBusGMainLoop(set_as_default=True)
    bus = dbus.SessionBus()
    portal = bus.get_object("org.freedesktop.portal.Desktop", "/org/freedesktop/portal/desktop")
    props = dbus.Interface(portal, "org.freedesktop.DBus.Properties")
    camera = dbus.Interface(portal, "org.freedesktop.portal.Camera")
    out = {"present": bool(props.Get("org.freedesktop.portal.Camera", "IsCameraPresent"))}

    loop = GLib.MainLoop()
    answer = {}

    def on_response(code, results):
        answer["code"] = int(code)
        loop.quit()

    sender = bus.get_unique_name()[1:].replace(".", "_")
    token = "guise_e2e"
    path = f"/org/freedesktop/portal/desktop/request/{sender}/{token}"
    bus.add_signal_receiver(on_response, "Response", "org.freedesktop.portal.Request",
                            "org.freedesktop.portal.Desktop", path)
    camera.AccessCamera({"handle_token": token})
    GLib.timeout_add_seconds(20, loop.quit)
    loop.run()
    out["access"] = answer.get("code", "no answer")
    if answer.get("code") != 0:
        print(json.dumps(out))
        return 1
    fd = camera.OpenPipeWireRemote({}).take()
    with open(log, "w") as f:
        r = subprocess.run(["gst-launch-1.0", "-v", "pipewiresrc", f"fd={fd}",
                            f"target-object={node}", f"num-buffers={frames}", "!",
                            "video/x-raw", "!", "fakesink", "silent=false"],
                           pass_fds=(fd,), stdout=f, stderr=subprocess.STDOUT, timeout=60)
    os.close(fd)
    out["gst_rc"] = r.returncode
    out["frames"] = sum(1 for line in open(log, errors="replace") if "chain" in line)
    print(json.dumps(out))
    return 0 if r.returncode == 0 and out["frames"] >= frames else 1


if __name__ == "__main__":
    sys.exit(main())
