#!/usr/bin/env bash
# Installs the robot daemon on a robot's computer (Debian 12), as root:
#   ./deploy/install.sh [BUILD_DIR]     (default: build)
# Copies build/bin/morphd-robot to /usr/local/bin, the robot descriptions to
# /etc/morphd/robots/, the example configs to /etc/morphd/ (never overwriting an existing one),
# the systemd unit, and creates the `morphd` system user. Then:
#   edit /etc/morphd/go1.txtpb; systemctl enable --now morphd-robot@go1
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BUILD="${1:-$ROOT/build}"
[ "$(id -u)" = 0 ] || { echo "install.sh: run as root" >&2; exit 1; }
[ -x "$BUILD/bin/morphd-robot" ] || { echo "install.sh: build first (./morphd.sh build)" >&2; exit 1; }
install -m 0755 "$BUILD/bin/morphd-robot" /usr/local/bin/morphd-robot
install -d -m 0755 /etc/morphd /etc/morphd/robots /usr/local/share/doc/morphd/deploy
install -m 0644 "$ROOT"/sim/robots/*.txtpb /etc/morphd/robots/
for f in go1 stoch5; do
  [ -e "/etc/morphd/$f.txtpb" ] || install -m 0640 "$ROOT/deploy/$f.txtpb" "/etc/morphd/$f.txtpb"
done
install -m 0644 "$ROOT/deploy/README.md" /usr/local/share/doc/morphd/deploy/README.md
install -m 0644 "$ROOT/deploy/morphd-robot@.service" /etc/systemd/system/morphd-robot@.service
id -u morphd >/dev/null 2>&1 || useradd --system --no-create-home --shell /usr/sbin/nologin morphd
chgrp morphd /etc/morphd/*.txtpb
systemctl daemon-reload
echo "installed; edit /etc/morphd/<robot>.txtpb, then: systemctl enable --now morphd-robot@<robot>"
