# graspd, the detection daemon (DESIGN.md §3). docs/service.md explains every key. Times in
# seconds; relative paths are taken from this file's directory.

dds:
  domain: 0                  # DDS domain id (0…232); --domain overrides
  queue_limit: 64            # requests waiting beyond this are answered ERROR "queue full" at once
  status_period_s: 1.0       # graspd/status
  reply_match_timeout_s: 5.0 # a reply waits this long for the client's reader to match

model:
  dir: ../../model/weights/default   # manifest.json + trunk, grasp_head, instance_head .onnx
  threads: 0                 # OpenCV threads; 0 keeps OpenCV's default (all cores)

frames:
  source: dds                # dds | files | inline; --source overrides
  max_age_s: 1.0             # dds: the newest frame on camera/rgbd counts if it arrived this recently
  wait_s: 2.0                # dds: a request waits this long for a fresh frame before ERROR
  # directory: /var/lib/cranepick/frames   # files: RGB-D pairs as crane-sim writes them
  camera: camera.yaml        # files: intrinsics and X_WC of pairs that bring no scene.json

# Sanity checks of the instance masks (paper §5) and the jaws' landing zones.
checks:
  safety_margin_m: 0.02      # added beyond the mask edge on each side of the opening (check 2)
  landing_zone_depth_m: 0.04 # each jaw's landing zone beyond the opening
  landing_zone_width_m: 0.08 # the zone's extent along the log (the plate width)
  height_tolerance_m: 0.01   # a zone point this much above the log's top blocks the zone
  max_blocked_fraction: 0.02 # of a zone's valid pixels
  grapple_max_opening_m: 0.30
  max_centroid_offset_m: 0.0 # > 0: a grasp this far from the mask centroid fails (check 3)

watchdog:
  stuck_after_s: 60          # no systemd watchdog pings while one request runs longer than this
