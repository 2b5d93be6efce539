#!/usr/bin/env bash
# Installs morphd on a Debian 12 machine, as root:
#   ./deploy/install.sh [BUILD_DIR]            a robot's computer: the robot daemon (default build dir: build)
#   ./deploy/install.sh --server [BUILD_DIR]   a server machine: morphd-server and the shipped policies
# Robot: copies build/bin/morphd-robot to /usr/local/bin, the robot descriptions to
# /etc/morphd/robots/, the example configs to /etc/morphd/ (never overwriting an existing one) and
# the systemd unit; then: edit /etc/morphd/go1.txtpb; systemctl enable --now morphd-robot@go1
# Server: copies build/bin/morphd-server to /usr/local/bin, models/policies/*.model to
# /usr/local/share/morphd/policies/, server/configs/default.txtpb to /etc/morphd/server.txtpb
# (never overwriting) and the unit; then: systemctl enable --now morphd-server
# Both create the `morphd` system user.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
ROLE=robot
if [ "${1:-}" = "--server" ]; then ROLE=server; shift; fi
BUILD="${1:-$ROOT/build}"
[ "$(id -u)" = 0 ] || { echo "install.sh: run as root" >&2; exit 1; }
BIN=morphd-robot
[ "$ROLE" = server ] && BIN=morphd-server
[ -x "$BUILD/bin/$BIN" ] || { echo "install.sh: build first (./morphd.sh build): no $BUILD/bin/$BIN" >&2; exit 1; }
install -m 0755 "$BUILD/bin/$BIN" "/usr/local/bin/$BIN"
install -d -m 0755 /etc/morphd /usr/local/share/doc/morphd/deploy
install -m 0644 "$ROOT/deploy/README.md" /usr/local/share/doc/morphd/deploy/README.md
id -u morphd >/dev/null 2>&1 || useradd --system --no-create-home --shell /usr/sbin/nologin morphd
if [ "$ROLE" = server ]; then
  install -d -m 0755 /usr/local/share/morphd/policies
  install -m 0644 "$ROOT"/models/policies/*.model /usr/local/share/morphd/policies/
  [ -e /etc/morphd/server.txtpb ] || install -m 0640 "$ROOT/server/configs/default.txtpb" /etc/morphd/server.txtpb
  chgrp morphd /etc/morphd/server.txtpb
  install -m 0644 "$ROOT/deploy/morphd-server.service" /etc/systemd/system/morphd-server.service
  systemctl daemon-reload
  echo "installed; edit /etc/morphd/server.txtpb, then: systemctl enable --now morphd-server"
  exit 0
fi
install -d -m 0755 /etc/morphd/robots
install -m 0644 "$ROOT"/sim/robots/*.txtpb /etc/morphd/robots/
for f in go1 stoch5; do
  [ -e "/etc/morphd/$f.txtpb" ] || install -m 0640 "$ROOT/deploy/$f.txtpb" "/etc/morphd/$f.txtpb"
done
install -m 0644 "$ROOT/deploy/morphd-robot@.service" /etc/systemd/system/morphd-robot@.service
chgrp morphd /etc/morphd/*.txtpb
systemctl daemon-reload
echo "installed; edit /etc/morphd/<robot>.txtpb, then: systemctl enable --now morphd-robot@<robot>"
