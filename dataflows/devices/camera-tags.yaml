# A real camera's frames through the AprilTag detector, recorded: the first half of the goto-tag
# loop on hardware, with no vehicle. Needs `hitl-flow` built with the camera feature
# (docs/devices/camera.md):
#   cargo build --release -p hitl-flow --features camera
#   hitl-flow up dataflows/devices/camera-tags.yaml --view          # see the frames and detections live
#   hitl-flow topic echo camera-tags/apriltag/detections    # or read them in a terminal
# Another source is one override away:
#   hitl-flow up dataflows/devices/camera-tags.yaml --set camera.source=rtsp://192.168.42.1/live   # an Anafi
#   hitl-flow up dataflows/devices/camera-tags.yaml --set camera.source=file:clip.mp4             # a video
name: camera-tags
operators:
  camera:
    op: camera
    # A camera unplugged is one error line; it is started again (a stream is retried instead).
    restart: { policy: on-failure, max_restarts: 3, backoff_ms: 1000 }
    params:
      source: "v4l2:/dev/video0"
      width: 640
      height: 480
      rate_hz: 30
  apriltag:
    op: apriltag
    inputs: { image: camera/image }
  recorder:
    op: recorder
    inputs: { image: camera/image, detections: apriltag/detections }
    params: { dir: ../recordings }
