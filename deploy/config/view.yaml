# crane-view: the operator's read-only live page (docs/view.md).
listen:
  address: 127.0.0.1        # where the page is served; on the crane PC the operator's browser is local
  port: 8088
  max_connections: 32       # beyond: 503
  request_timeout_ms: 10000 # a request's header must arrive whole within this (slow clients)
dds:
  domain: 0                 # --domain overrides
  security: ""              # a cranepick-pki participant folder (role monitor); "" for none
  allow_insecure: false     # without security, run only on a loopback-only DDS profile
view:
  push_period_ms: 100       # at most one update a client this often (10 a second)
  max_frame_rate_hz: 10     # camera frames JPEG-encoded for the page at most this often
  jpeg_quality: 80
  depth_min_m: 1.0          # the depth view's colour range (the pile below a ceiling camera at ~1.7 m)
  depth_max_m: 1.9
crane: crane.yaml           # the crane model (drawn from its joints), beside this file
sequencer: sequencer.yaml   # the cell (container, safe height), beside this file
