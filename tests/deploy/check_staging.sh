#!/usr/bin/env bash
# `cmake --install` of this build into a staging folder puts every part where docs/deploy.md says:
#   check_staging.sh BUILD_DIR
# and the installed configuration points at the installed model, whose graphs are all there.
set -euo pipefail
build=$1
stage=$(mktemp -d /tmp/cranepick-stage.XXXXXX)
trap 'rm -rf "$stage"' EXIT
DESTDIR=$stage cmake --install "$build" > "$stage.log" 2>&1 || { cat "$stage.log"; rm -f "$stage.log"; exit 1; }
rm -f "$stage.log"
prefix=$(sed -n 's/^CMAKE_INSTALL_PREFIX:PATH=//p' "$build/CMakeCache.txt")
etc=$(sed -n 's/^CMAKE_INSTALL_SYSCONFDIR:PATH=//p' "$build/CMakeCache.txt")
case "$etc" in /*) ;; *) etc=$prefix/$etc ;; esac
[ "$prefix" = /usr ] && etc=/etc
fail=0
need() { [ -e "$stage$1" ] || { echo "check_staging: missing $1"; fail=1; }; }
for p in graspd graspctl crane-sequencer plc-cli cranepick-pki crane-sim plc-emulator; do need "$prefix/bin/$p"; done
for f in graspd.yaml sequencer.yaml crane.yaml camera.yaml cyclonedds.xml; do need "$etc/cranepick/$f"; done
need /lib/systemd/system/graspd.service
need /lib/systemd/system/crane-sequencer.service
need /lib/systemd/system/crane-view.service
need "$prefix/lib/sysusers.d/cranepick.conf"
need "$prefix/lib/tmpfiles.d/cranepick.conf"
need "$prefix/share/doc/cranepick/deploy.md"
need "$prefix/lib/python3/dist-packages/cranepick_model/train.py"
# secure by default (docs/security.md): each daemon names its participant folder of the site PKI
for daemon in graspd:graspd sequencer:sequencer; do
  folder=$(sed -n 's/^  security: *\([^ ]*\).*/\1/p' "$stage$etc/cranepick/${daemon%%:*}.yaml" | head -1)
  [ "$folder" = "$etc/cranepick/pki/participants/${daemon#*:}" ] ||
    { echo "check_staging: installed ${daemon%%:*}.yaml dds.security is '$folder', not $etc/cranepick/pki/participants/${daemon#*:}"; fail=1; }
done
model=$(sed -n 's/^  dir: *\([^ ]*\).*/\1/p' "$stage$etc/cranepick/graspd.yaml" | head -1)
[ "$model" = "$prefix/share/cranepick/model/default" ] ||
  { echo "check_staging: installed graspd.yaml model.dir is '$model', not $prefix/share/cranepick/model/default"; fail=1; }
need "$model/manifest.json"
for g in $(/usr/bin/python3 -c 'import json,sys; m=json.load(open(sys.argv[1])); print(" ".join(v["file"] for v in m["graphs"].values()))' "$stage$model/manifest.json"); do
  need "$model/$g"
done
grep -q 'realtime_priority: 40' "$stage$etc/cranepick/sequencer.yaml" ||
  { echo "check_staging: installed sequencer.yaml does not ask for real time (plc.realtime_priority)"; fail=1; }
grep -q 'host: 127.0.0.1' "$stage$etc/cranepick/sequencer.yaml" &&
  { echo "check_staging: installed sequencer.yaml still points at a PLC on loopback"; fail=1; }
grep -q 'name="lo"' "$stage$etc/cranepick/cyclonedds.xml" &&
  { echo "check_staging: installed cyclonedds.xml is the loopback profile"; fail=1; }
if command -v help2man >/dev/null; then need "$prefix/share/man/man1/graspd.1"; fi
[ $fail = 0 ] && echo "check_staging: ok ($(find "$stage" -type f | wc -l) files)"
exit $fail
