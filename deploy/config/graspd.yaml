# graspd, the detection daemon (DESIGN.md §3). docs/service.md explains every key. Times in
# seconds; relative paths are taken from this file's directory.

dds:
  domain: 0                  # DDS domain id (0…232); --domain overrides
  queue_limit: 64            # requests waiting beyond this are answered ERROR "queue full" at once
  status_period_s: 1.0       # graspd/status
  reply_match_timeout_s: 5.0 # a reply waits this long for the client's reader to match
  # DDS Security (docs/security.md): this participant's folder (cranepick-pki enrol). Without one,
  # graspd runs only on a loopback-only DDS profile, unless allow_insecure says it may run open.
  security: ""               # --dds-security overrides; the installed config names /etc/cranepick/pki/participants/graspd
  allow_insecure: false

model:
  dir: ../../model/weights/default   # manifest.json + the ONNX graphs it names (docs/model.md)
  threads: 0                 # OpenCV threads and masks computed side by side; 0 keeps OpenCV's default (all cores)
  convolution: auto          # auto: cranepick's AVX-512F convolution where the CPU has it, else OpenCV's | opencv | fast
  # The model's mask refiner (docs/model.md "Mask refinement"), with the landing zones asking
  # its foreground (checks.blocked_needs_foreground): tuned on grade-bench's tuning piles and
  # confirmed on others (docs/benchmarks.md "The landing zones ask the image too").
  refine_masks: true
  # The model's grasp re-ranking by the room beside the jaws (docs/model.md "Grasp re-ranking"):
  # off until the closed loop has been measured with it (the checks and the sequencer's choice
  # were tuned on the grasp head's order).
  rerank_grasps: false

frames:
  source: dds                # dds | files | inline; --source overrides
  max_age_s: 1.0             # dds: the newest frame on camera/rgbd counts if it arrived this recently
  wait_s: 2.0                # dds: a request waits this long for a fresh frame before ERROR
  frame_id: zed-ceiling      # dds: frames from any other camera are refused by name ("": any)
  max_stamp_skew_s: 5.0      # dds: a frame stamped this far from graspd's clock is refused (0: off;
                             # cameras and graspd need one clock: NTP/PTP on the crane LAN)
  # directory: /var/lib/cranepick/frames   # files: RGB-D pairs as crane-sim writes them
  camera: camera.yaml        # files: intrinsics and X_WC of pairs that bring no scene.json

# Sanity checks of the instance masks (paper §5), the jaws' landing zones and what lies on the
# log. docs/detection.md explains each; the values were chosen with build/bin/grade-bench on 24
# piles (docs/benchmarks.md).
checks:
  # check 1: pieces under this share of the largest are mask noise. 1.0: only a mask in pieces of
  # equal size fails; check 5 (below) sees a log lying across this one directly, and check 1 cost
  # logs left without buying success (docs/benchmarks.md "Tuning the checks")
  min_piece_fraction: 1.0
  safety_margin_m: 0.02      # check 2: added beyond the mask edge on each side of the opening
  max_centroid_offset_m: 0.35  # check 3: never farther than this from the log's middle...
  max_centroid_moment_m3: 0.0007  # ...nor distance x diameter^2 above this (heavy logs slip)
  landing_zone_gap_m: 0.01   # check 4: each jaw's zone starts this far beyond the mask's edge...
  edge_smear_px: 4           # ...and at least this many pixels (stereo smears the log's edge)
  landing_zone_depth_m: 0.04 # ...and ends this far beyond the open jaw tip
  landing_zone_width_m: 0.08 # the zone's extent along the log (the plate width)
  landing_limit_below_top_diameters: 0.9  # the zone must be free down to this below the log's top
  height_tolerance_m: 0.01   # a zone point this much above the limit blocks the zone
  max_blocked_fraction: 0.02 # of a zone's valid pixels
  blocked_needs_foreground: true  # ...counting only points the model's foreground sees as a log:
                             # stereo carries a log's height onto the floor beside it
  footprint_tolerance_m: 0.02  # ...and nothing more than this above the log's top from one open
  footprint_width_m: 0.12      # tip to the other, this far along the log (the grapple lands on it)
  jaw_path_below_top_diameters: 0.5  # ...and each jaw's path, from the zone's start to...
  jaw_path_beyond_tip_m: 0.0125      # ...this beyond its open tip, free down to the log's axis...
  jaw_path_below_top_m: 0.0125       # ...less this (half the jaw's thickness): a lower
                             # neighbour there holds the jaws up before their tips reach the axis
  min_depth_fraction: 0.5    # checks 4, 5: less depth than this in a zone or ring fails (unseen)
  grapple_max_opening_m: 0.30
  covered_ring_m: 0.02       # check 5: the ring around the mask where nothing may rise above...
  covered_tolerance_m: 0.02  # ...the log's top by more than this...
  max_covered_fraction: 0.02 # ...on more than this share of its points (0 ring = off)...
  covered_band_diameters: 0.5  # ...counting the ring's points within this of the log's axis...
  covered_free_near_grasp_m: 0.20  # ...and farther than this from the grasp along it
  covered_top_along_log: true  # ...above the traced log's top where each point lies, not the
                             # whole mask's (a sloping log's high end hid what lay on its low part)
  covered_load_length_m: 1.0 # ...and what rises there, read as logs crossing it this long, with
  wood_density_kg_m3: 800    # the log's own weight, is held when its moment about the jaws...
  max_load_moment_nm: 2.0    # ...stays within this (the world's grapple holds 6 N·m)
  # the log traced in the depth image beyond its mask's ends while its top stays within this of
  # the mask's: its middle for check 3 and the release, check 5's ring around all of it
  trace_tolerance_m: 0.02
  max_log_length_m: 0.95     # ...but a trace longer than this is not used (crane-sim's logs: <= 0.90 m)
  require_trace: true        # ...and a log that cannot be traced is rejected: its middle, where the
                             # release is centred, is unknown (the mask's centroid was 0.35 m off)
  trace_from_grasp: true     # ...the log followed through its mask from the grasp first: the floor
                             # showing in a gap ends it (a mask that took in another log beyond)

watchdog:
  stuck_after_s: 60          # no systemd watchdog pings while one request runs longer than this

memory:
  trim_when_idle_s: 1        # freed memory back to the system after this long without a request,
                             # so the resident set between requests is what graspd holds (the
                             # next request pays ~23 ms for the pages here); 0: never
  large_buffers_in_heap: true  # large buffers kept in the heap, not mapped afresh for each
                             # request (an eighth of a request here); false: glibc's defaults
