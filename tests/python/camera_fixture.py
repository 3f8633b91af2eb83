#!/usr/bin/python3
"""Camera fixtures made by GStreamer, not by OpenCV (the operator reads them with OpenCV, so
the writer is another implementation): an MJPG AVI, a directory of PNGs and an RTSP server
(gst-rtsp-server), all of grey frames that carry their number in the pixels.

Each frame is 640x480 (or --width/--height) mono; its number is 16 bits in the top row, one
40x40 block per bit, most significant first, white for 1 (see `frame_number` in tests/camera.rs).
With --stamp (rtsp), the next three rows hold the wall-clock time the frame was made, in ms
since the Unix epoch, 48 bits (hitl-bench camera --rtsp reads it: server -> topic latency).

Runs with Debian's python3 (python3-gi, gir1.2-gst-rtsp-server-1.0, gstreamer1.0-plugins-good;
scripts/setup installs them).

    camera_fixture.py avi OUT.avi --frames 90 --fps 30
    camera_fixture.py dir OUTDIR --frames 12
    camera_fixture.py rtsp --port 8554 --fps 30 [--start 1000]   # one JSON line once serving
"""

import argparse
import json
import sys
import time

import gi

gi.require_version("Gst", "1.0")
gi.require_version("GstRtspServer", "1.0")
from gi.repository import GLib, Gst, GstRtspServer  # noqa: E402

BLOCK = 40
BITS = 16


def frame(number, width, height, made_ms=None):
    """A grey frame with `number` in its top row (and `made_ms` in the next three) and a shade
    that changes per frame."""
    shade = (number * 7) % 64 + 96
    rows = bytearray(bytes([shade]) * (width * height))
    words = [number & 0xFFFF]
    if made_ms is not None:
        words += [(made_ms >> 32) & 0xFFFF, (made_ms >> 16) & 0xFFFF, made_ms & 0xFFFF]
    for row, word in enumerate(words):
        for bit in range(BITS):
            on = (word >> (BITS - 1 - bit)) & 1
            value = 255 if on else 0
            x0 = bit * BLOCK
            for y in range(row * BLOCK, (row + 1) * BLOCK):
                start = y * width + x0
                rows[start:start + BLOCK] = bytes([value]) * BLOCK
    return bytes(rows)


def caps(width, height, fps):
    return f"video/x-raw,format=GRAY8,width={width},height={height},framerate={fps}/1"


def buffer(number, width, height, fps, first=0, stamp=False):
    data = frame(number, width, height, int(time.time() * 1000) if stamp else None)
    buf = Gst.Buffer.new_wrapped(data)
    duration = Gst.SECOND // fps
    buf.pts = (number - first) * duration
    buf.duration = duration
    return buf


def write(pipeline_text, frames, width, height, fps):
    """Pushes `frames` frames through `pipeline_text` (appsrc name=src first) to its end."""
    pipeline = Gst.parse_launch(pipeline_text)
    src = pipeline.get_by_name("src")
    src.set_property("caps", Gst.Caps.from_string(caps(width, height, fps)))
    src.set_property("format", Gst.Format.TIME)
    pipeline.set_state(Gst.State.PLAYING)
    for number in range(frames):
        if src.emit("push-buffer", buffer(number, width, height, fps)) != Gst.FlowReturn.OK:
            sys.exit(f"camera_fixture: appsrc refused frame {number}")
    src.emit("end-of-stream")
    message = pipeline.get_bus().timed_pop_filtered(
        60 * Gst.SECOND, Gst.MessageType.EOS | Gst.MessageType.ERROR)
    pipeline.set_state(Gst.State.NULL)
    if message is None or message.type == Gst.MessageType.ERROR:
        detail = message.parse_error() if message else "timed out"
        sys.exit(f"camera_fixture: writing failed: {detail}")


def serve(port, fps, width, height, start, stamp):
    """An RTSP server at rtsp://127.0.0.1:PORT/live, MJPEG over RTP, frames numbered from
    `start` at `fps` (a live source: a frame per period of the server's clock)."""
    server = GstRtspServer.RTSPServer()
    server.set_address("127.0.0.1")
    server.set_service(str(port))
    factory = GstRtspServer.RTSPMediaFactory()
    factory.set_launch(
        "( appsrc name=src is-live=true do-timestamp=false ! videoconvert ! video/x-raw,format=I420 ! "
        "jpegenc quality=90 ! rtpjpegpay name=pay0 pt=26 )")
    factory.set_shared(True)
    state = {"number": start}

    def need_data(src, _length):
        number = state["number"]
        state["number"] += 1
        src.emit("push-buffer", buffer(number, width, height, fps, first=start, stamp=stamp))

    def configure(_factory, media):
        src = media.get_element().get_child_by_name("src")
        src.set_property("caps", Gst.Caps.from_string(caps(width, height, fps)))
        src.set_property("format", Gst.Format.TIME)
        src.connect("need-data", need_data)

    factory.connect("media-configure", configure)
    server.get_mount_points().add_factory("/live", factory)
    if server.attach(None) == 0:
        sys.exit(f"camera_fixture: cannot serve RTSP on 127.0.0.1:{port}")
    print(json.dumps({"event": "serving", "url": f"rtsp://127.0.0.1:{port}/live"}), flush=True)
    GLib.MainLoop().run()


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("what", choices=["avi", "dir", "rtsp"])
    parser.add_argument("out", nargs="?", help="the AVI file or the image directory")
    parser.add_argument("--frames", type=int, default=90)
    parser.add_argument("--fps", type=int, default=30)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--port", type=int, default=8554)
    parser.add_argument("--start", type=int, default=0, help="the first frame's number (rtsp)")
    parser.add_argument("--stamp", action="store_true",
                        help="draw the time each frame is made into it (rtsp)")
    args = parser.parse_args()
    if args.width < BLOCK * BITS or args.height < 4 * BLOCK:
        sys.exit(f"camera_fixture: frames must be at least {BLOCK * BITS}x{4 * BLOCK}")
    Gst.init(None)
    if args.what == "rtsp":
        serve(args.port, args.fps, args.width, args.height, args.start, args.stamp)
        return
    if not args.out:
        sys.exit("camera_fixture: name the output")
    if args.what == "avi":
        write(f"appsrc name=src ! videoconvert ! jpegenc quality=95 ! avimux ! "
              f"filesink location={args.out}", args.frames, args.width, args.height, args.fps)
    else:
        write(f"appsrc name=src ! videoconvert ! pngenc ! "
              f"multifilesink location={args.out}/%04d.png", args.frames, args.width,
              args.height, args.fps)


if __name__ == "__main__":
    main()
