#!/usr/bin/env bash
# Makes a run's credentials for remote actors in DIR (launch.sh --listen runs it): a
# certificate authority of the run's own, and
#   DIR/learner/  credentials, ca.pem, cert.pem, key.pem   (stays with the learner)
#   DIR/actor/    credentials, ca.pem, cert.pem, key.pem   (copy it to the actors' hosts)
# `credentials` is `colav-actor:` and 32 random hex digits (Zenoh's user/password); the
# certificates (ECDSA P-256, 30 days) make the link TLS with both sides authenticated. The
# authority's key is deleted once both certificates are signed. The learner's certificate
# names each NAME (an IP address or a host name): the addresses and names the actors will
# connect to, which they check it against. Needs openssl.
# Usage: scripts/remote-credentials.sh DIR [NAME ...]
set -euo pipefail
[ $# -ge 1 ] || { echo "usage: $0 DIR [NAME ...]" >&2; exit 2; }
command -v openssl >/dev/null || { echo "$0: openssl is needed for the run's TLS certificates (Debian: apt-get install openssl)" >&2; exit 2; }
dir=$1
shift
learner_names=DNS:colav-learner
for name in "$@"; do
  # An IPv4 address (digits and dots) or an IPv6 one (it has colons); else a host name.
  if [[ "$name" =~ ^[0-9.]+$ || "$name" == *:* ]]; then
    learner_names+=",IP:${name//[\[\]]/}"
  else
    learner_names+=",DNS:$name"
  fi
done
umask 077
mkdir -p "$dir/learner" "$dir/actor"
secret="colav-actor:$(od -An -tx1 -N16 /dev/urandom | tr -d ' \n')"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
key() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1" 2>/dev/null; }
key "$tmp/ca.key"
openssl req -x509 -new -key "$tmp/ca.key" -out "$tmp/ca.pem" -days 30 -subj "/CN=colav run authority" \
  -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" 2>/dev/null
for side in learner actor; do
  usage=serverAuth names=$learner_names
  [ "$side" = actor ] && usage=clientAuth names=DNS:colav-actor
  key "$dir/$side/key.pem"
  openssl req -new -key "$dir/$side/key.pem" -out "$tmp/$side.csr" -subj "/CN=colav-$side" 2>/dev/null
  printf 'basicConstraints=CA:FALSE\nkeyUsage=critical,digitalSignature\nextendedKeyUsage=%s\nsubjectAltName=%s\n' \
    "$usage" "$names" > "$tmp/$side.ext"
  openssl x509 -req -in "$tmp/$side.csr" -CA "$tmp/ca.pem" -CAkey "$tmp/ca.key" -CAcreateserial \
    -out "$dir/$side/cert.pem" -days 30 -extfile "$tmp/$side.ext" 2>/dev/null
  cp "$tmp/ca.pem" "$dir/$side/ca.pem"
  printf '%s\n' "$secret" > "$dir/$side/credentials"
done
