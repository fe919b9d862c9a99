#!/usr/bin/env bash
# The shipped systemd units, checked as systemd itself reads them (docs/deploy.md, "Hardening"):
#   check_units.sh SOURCE_DIR BIN_DIR
# 1. `systemd-analyze verify` finds nothing wrong (ExecStart pointed at this build's binaries, as
#    /usr/bin holds none here);
# 2. `systemd-analyze security --offline=yes` rates each unit at most 2.0 (threshold 20 on its
#    0-100 scale), and prints the rating;
# 3. the directives the services cannot run without stay: the sequencer's real-time limits, and
#    AF_NETLINK for Cyclone DDS's interface list (getifaddrs), in both;
# 4. graspd's watchdog restart (Type=notify, WatchdogSec, Restart).
set -euo pipefail
src=$1 bin=$2
command -v systemd-analyze >/dev/null || { echo "check_units: systemd-analyze is missing (package systemd)"; exit 1; }
work=$(mktemp -d /tmp/cranepick-units.XXXXXX)
trap 'rm -rf "$work"' EXIT
fail=0
for unit in graspd crane-sequencer crane-view; do
  file=$src/deploy/systemd/$unit.service
  sed "s#^ExecStart=/usr/bin/#ExecStart=$bin/#" "$file" > "$work/$unit.service"
  if ! out=$(systemd-analyze verify "$work/$unit.service" 2>&1) || [ -n "$out" ]; then
    echo "check_units: systemd-analyze verify $unit.service: ${out:-non-zero exit}"
    fail=1
  fi
  rating=$(systemd-analyze security --offline=yes "$file" 2>&1 | sed -n 's/.*Overall exposure level for [^:]*: \([0-9.]*\).*/\1/p')
  if [ -z "$rating" ]; then
    echo "check_units: $unit.service: no exposure rating from systemd-analyze security"
    fail=1
  elif ! systemd-analyze security --offline=yes --threshold=20 "$file" >/dev/null 2>&1; then
    echo "check_units: $unit.service: exposure $rating is above 2.0"
    fail=1
  else
    echo "check_units: $unit.service: exposure $rating"
  fi
  grep -q '^RestrictAddressFamilies=.*AF_NETLINK' "$file" ||
    { echo "check_units: $unit.service: RestrictAddressFamilies lacks AF_NETLINK (Cyclone DDS's getifaddrs)"; fail=1; }
done
# 4. graspd is restarted when its watchdog pings stop (a stuck request; docs/reliability.md).
graspd=$src/deploy/systemd/graspd.service
for line in '^Type=notify' '^WatchdogSec=[1-9]' '^Restart=\(on-failure\|on-watchdog\|on-abnormal\|always\)' '^RestartSec='; do
  grep -q "$line" "$graspd" || { echo "check_units: graspd.service: no line matching $line (the watchdog's restart)"; fail=1; }
done
seq=$src/deploy/systemd/crane-sequencer.service
for line in '^LimitRTPRIO=[1-9]' '^LimitMEMLOCK=' '^RestrictRealtime=no' '^SystemCallFilter=.*sched_setscheduler'; do
  grep -q "$line" "$seq" || { echo "check_units: crane-sequencer.service: no line matching $line (the PLC thread's real time)"; fail=1; }
done
[ $fail = 0 ] && echo "check_units: ok"
exit $fail
