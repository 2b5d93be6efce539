#!/bin/sh
# ctest helper: `morphd-robot --check` on a shipped deploy config that asks for TLS, with a
# throwaway CA and robot certificate made now by `morphd certs` (nothing committed).
# usage: check_deploy_config.sh MORPHD MORPHD_ROBOT CONFIG DESCRIPTION
set -eu
morphd=$1 robot=$2 config=$3 description=$4
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
"$morphd" certs ca --dir "$dir" --days 1 >/dev/null
"$morphd" certs issue --dir "$dir" --name robot-under-test --role robot --days 1 >/dev/null
exec "$robot" --check --config "$config" --description="$description" --log.file= \
  --session.tls.ca_file="$dir/ca.pem" --session.tls.cert_file="$dir/robot-under-test.pem" \
  --session.tls.key_file="$dir/robot-under-test.key"
