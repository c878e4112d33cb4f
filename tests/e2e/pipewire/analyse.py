#!/usr/bin/python3
"""The pipewire harness's measurements (./run calls it; numpy from Debian's python3).

analyse.py node NAME < pw-dump.json
    the node's props and offered formats as JSON (exit 1 when there is no such node)
analyse.py stream LOG SECONDS
    fakesink -v lines of a pipewiresrc consumer: frames, fps over the pts span, frames
    lost (gaps in the buffer offset, which pipewiresrc takes from spa_meta_header.seq)
analyse.py thumbs FILE W H [--ref REF] [--neutral NEUTRAL]
    raw 8-bit grey thumbnails, W*H bytes each: how many distinct, the highest NCC with any
    of REF's thumbnails (the camera's clip), the NCC of the last one with NEUTRAL's first
    (the neutral avatar) and whether the last ones are still
y4m-clock FIFO OUT
    reads a y4m stream from FIFO and writes the monotonic time of each frame to OUT
gaps OUT FROM TO
    the longest gap between two frames of OUT (y4m-clock) between FROM and TO
bench JSON
    bench/pipewire_bench's medians (--benchmark_format=json) and their ratio
"""
import json
import sys
import time

import numpy as np


def node(name):
    objs = json.load(sys.stdin)
    for o in objs:
        if not o.get("type", "").endswith("Node"):
            continue
        info = o.get("info") or {}
        props = info.get("props") or {}
        if props.get("node.name") != name:
            continue
        formats, sizes, rates = [], [], []
        for f in (info.get("params") or {}).get("EnumFormat") or []:
            fmt = f.get("format")
            if isinstance(fmt, dict):
                formats += [v for k, v in fmt.items() if k != "default"]
            elif fmt:
                formats.append(fmt)
            s, r = f.get("size"), f.get("framerate")
            if isinstance(s, dict) and "width" in s:
                sizes.append(f"{s['width']}x{s['height']}")
            if isinstance(r, dict) and "num" in r:
                rates.append(f"{r['num']}/{r['denom']}")
        print(json.dumps({
            "id": o.get("id"),
            "media.class": props.get("media.class"),
            "media.role": props.get("media.role"),
            "node.name": props.get("node.name"),
            "node.description": props.get("node.description"),
            "formats": sorted(set(formats)),
            "sizes": sorted(set(sizes)),
            "rates": sorted(set(rates)),
            "state": info.get("state"),
        }))
        return 0
    return 1


def parse_pts(text):
    if text == "none":
        return None
    h, m, s = text.split(":")
    return int(h) * 3600 + int(m) * 60 + float(s)


def stream(log, seconds):
    pts, offsets = [], []
    with open(log, errors="replace") as f:
        for line in f:
            if "chain" not in line or "pts:" not in line:
                continue
            try:
                p = line.split("pts: ", 1)[1].split(",", 1)[0]
                o = line.split("offset: ", 1)[1].split(",", 1)[0]
            except IndexError:
                continue
            pts.append(parse_pts(p))
            offsets.append(int(o))
    n = len(pts)
    real = [p for p in pts if p is not None]
    span = real[-1] - real[0] if len(real) > 10 else float(seconds)
    fps = (n - 1) / span if n > 1 and span > 0 else 0.0
    lost = 0
    if n > 1 and offsets[0] >= 0:
        expected = offsets[-1] - offsets[0] + 1
        lost = max(0, expected - n)
    print(json.dumps({"frames": n, "span_s": round(span, 3), "fps": round(fps, 2), "lost": lost,
                      "lost_pct": round(100.0 * lost / max(1, n + lost), 2),
                      "first_seq": offsets[0] if offsets else None}))
    return 0


def load_thumbs(path, w, h):
    data = np.fromfile(path, dtype=np.uint8)
    n = data.size // (w * h)
    return data[: n * w * h].reshape(n, w * h).astype(np.float64)


def ncc_max(a, ref):
    def norm(x):
        x = x - x.mean(axis=1, keepdims=True)
        d = np.linalg.norm(x, axis=1, keepdims=True)
        d[d == 0] = 1
        return x / d
    if len(a) == 0 or len(ref) == 0:
        return 0.0
    return float((norm(a) @ norm(ref).T).max())


def thumbs(args):
    path, w, h = args[0], int(args[1]), int(args[2])
    ref = neutral = None
    if "--ref" in args:
        ref = args[args.index("--ref") + 1]
    if "--neutral" in args:
        neutral = args[args.index("--neutral") + 1]
    t = load_thumbs(path, w, h)
    out = {"thumbs": len(t), "distinct": len({row.tobytes() for row in t.astype(np.uint8)})}
    if ref:
        out["max_camera_ncc"] = round(ncc_max(t, load_thumbs(ref, w, h)), 3)
    if len(t):
        tail = t[-5:]
        out["tail_still"] = bool(np.abs(tail - tail[0]).max() <= 2)
        if neutral:
            n = load_thumbs(neutral, w, h)
            # NCC: the two paths (y4m through ffmpeg, YUY2 through GStreamer) differ in
            # range and rounding, not in the picture
            out["tail_neutral_ncc"] = round(ncc_max(tail[-1:], n[:1]), 3)
        out["mean"] = round(float(t.mean()), 1)
    print(json.dumps(out))
    return 0


def y4m_clock(fifo, out):
    with open(fifo, "rb", buffering=0) as f, open(out, "w", buffering=1) as o:
        header = b""
        while not header.endswith(b"\n"):
            c = f.read(1)
            if not c:
                return 0
            header += c
        fields = dict((x[0], x[1:]) for x in header.decode().split()[1:])
        size = int(fields["W"]) * int(fields["H"]) * 3 // 2 + 6
        buf = bytearray(size)
        view = memoryview(buf)
        while True:
            got = 0
            while got < size:
                n = f.readinto(view[got:])
                if not n:
                    return 0
                got += n
            o.write(f"{time.monotonic():.4f}\n")


def gaps(out, t0, t1):
    times = [float(x) for x in open(out) if x.strip()]
    inside = [t for t in times if float(t0) <= t <= float(t1)]
    g = max((b - a for a, b in zip(inside, inside[1:])), default=float("inf"))
    print(json.dumps({"frames": len(inside), "max_gap_s": round(g, 3)}))
    return 0


def bench(path):
    runs = {b["run_name"].split("/")[0]: b for b in json.load(open(path))["benchmarks"]
            if b.get("aggregate_name") == "median" and not b.get("error_occurred")}
    pw, v4 = runs.get("BM_PipewireSinkWrite"), runs.get("BM_V4l2SinkWritePath")
    print(json.dumps({
        "pipewire_us": pw and round(pw["real_time"], 1),
        "v4l2_us": v4 and round(v4["real_time"], 1),
        "ratio": round(pw["real_time"] / v4["real_time"], 2) if pw and v4 else None,
        "v4l2_path": v4 and v4.get("label"),
    }))
    return 0


def main():
    cmd, args = sys.argv[1], sys.argv[2:]
    if cmd == "node":
        return node(args[0])
    if cmd == "stream":
        return stream(args[0], float(args[1]))
    if cmd == "thumbs":
        return thumbs(args)
    if cmd == "y4m-clock":
        return y4m_clock(args[0], args[1])
    if cmd == "gaps":
        return gaps(*args)
    if cmd == "bench":
        return bench(args[0])
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
