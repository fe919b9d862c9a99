# crane-sequencer: the cell around the crane, where the crane waits, and how the sequencer moves
# it (W frame; degrees and milliseconds here, SI inside the code). docs/sequencer.md explains
# every key. crane-plan and crane-sim read the `cell` and `park` sections too.
cell:
  safe_height_m: 0.55       # G height for every sideways motion, above the pile and the container
  release_height_m: 0.12    # G above the container floor when the log is released
  container:                # floor centre of the container and its long axis
    x_m: 0.15
    y_m: 1.30
    z_m: 0.0
    yaw_deg: 0.0
    length_m: 1.00          # outside, along the long axis (logs are up to 0.90 m long)
    width_m: 0.40
    height_m: 0.12          # wall height

# Parking configuration, outside the ceiling camera's view. G must lie at or above the safe height.
park:
  slew_deg: -90
  boom_deg: 45
  jib_deg: -95
  telescope_m: 0.0
  rotator_deg: 0

# Motion. Times marked "PLC" are the PLC's own (simulated) time, counted on its scan counter;
# "real" times are wall clock. Paths are streamed at the PLC's pace, so a world running --speed K
# times faster needs no other setting.
motion:
  speed_fraction: 0.6       # of each joint's rate limit: the PLC's ramp always keeps up
  path_step_m: 0.01         # task-space spacing of the streamed path points
  path_yaw_step_deg: 2.0
  max_joint_step: 0.05      # normalised joint step between path points (larger: IK jumped)
  ik_budget_ms: 50          # per path point (real time; the solver stops as soon as it solves)
  dwell_ms: 150             # PLC: inside the tolerance this long before a waypoint counts
  settle_timeout_s: 10      # PLC: a waypoint's deadline after its planned motion
  grip_stall_window_ms: 300 # PLC: the closing grapple stalled on a log when it moved less than
  grip_stall_motion_m: 0.002  # this over the window
  plc_clock_stall_ms: 1000  # real: no new PLC scan count this long while linked is a PLC fault
  tolerance:                # in-position tolerance per axis
    slew_deg: 0.3
    boom_deg: 0.3
    jib_deg: 0.3
    telescope_m: 0.003
    rotator_deg: 1.0
    grapple_m: 0.005

detect:
  timeout_ms: 5000          # real: one request (inference takes real time)
  retries: 2                # further requests after a timeout or an ERROR reply
  retry_delay_ms: 500       # real
  settle_ms: 300            # PLC: wait at park before detecting
  max_candidates: 5
  sanity_checks: true
  max_unusable_detections: 2  # detections in a row with candidates but none usable: run ends
  frame_after_park: true    # refuse (and retry) replies on frames taken before the crane parked
  max_tries_per_grasp: 1    # a grasp that failed stays where it was: skip it after this many tries
  same_grasp_radius_m: 0.03 # ...counting candidates this close (detected centre, in W) as the same grasp
  same_grasp_yaw_deg: 15    # ...and this close in yaw (modulo 180 deg)
  prefer_untried_logs: true # candidates on a log already tried in the run come after all others
  same_log_length_m: 1.0    # ...a candidate on that log's axis, this far along it at most, is on it
  max_tries_per_log: 2      # ...and a log tried this often is left for a person (0: no limit)

# Where G goes down to at the pick. Detection's grasp point lies on the log's visible surface; G
# is where the log's axis sits when held.
grip:
  surface_to_axis_diameters: 0.43  # G this many log diameters below the detected point
  floor_clearance_m: 0.005  # but the open jaw tips stay this far above the floor

recovery:
  raise_after_stop: true    # after a safe stop, raise to the safe height when link and PLC allow
  reconnect_wait_ms: 2000   # real: how long to wait for a lost link to come back first
  resume_after_link_loss: 0 # after a link loss, go on this many times a run once held at the safe
                            # height (0: the run stops held; a person looks first)

plc:
  host: 127.0.0.1
  port: 5020
  rate_hz: 100              # client cycle at speed 1; scaled by the speed, at most 1000 Hz
  transaction_timeout_ms: 100  # real; below the PLC watchdog (200 ms)
  connect_timeout_ms: 2000     # real
  activate_timeout_ms: 2000    # real
  realtime_priority: 0      # SCHED_FIFO priority of the PLC cycle thread (1..99), 0: ordinary (the installed config: 40)
  lock_memory: false        # mlockall, so no page fault stalls a cycle (the installed config: true)
  # Modbus/TCP Security (docs/security.md): a folder made by `cranepick-pki tls SITE NAME client`
  # (ca.pem, cert.pem, key.pem); the PLC then serves TLS, usually on port 802. "": plain Modbus/TCP.
  tls: ""

dds:
  domain: 0
  state_rate_hz: 20         # crane/state publication rate (real time)
  # DDS Security (docs/security.md), as in graspd.yaml: the folder, or a loopback-only profile
  security: ""              # --dds-security overrides; installed: /etc/cranepick/pki/participants/sequencer
  allow_insecure: false

run:
  max_attempts: 0           # picks per run; 0: until detection finds no grasp
  speed: 1.0                # simulated time per real time of the world behind the PLC
