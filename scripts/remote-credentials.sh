#!/usr/bin/env bash
# Makes a run's credentials for remote actors in DIR (launch.sh --listen runs it): a
# certificate authority of the run's own, and
#   DIR/learner/   credentials, ca.pem, cert.pem, key.pem   (stays with the learner)
#   DIR/actor-K/   credentials, ca.pem, cert.pem, key.pem   (copy it to the host of actor K)
# for actor ids K = FIRST .. FIRST+M-1. Actor K's `credentials` is `colav-actor-K:` and 32
# random hex digits (Zenoh's user/password), and its certificate's common name is colav-actor-K:
# the learner lets that user, with that certificate, send only as actor K. The learner's
# `credentials` lists every actor's line (Zenoh's password dictionary). The certificates (ECDSA
# P-256, 30 days) make the link TLS with both sides authenticated; the authority's key is
# deleted once they are signed. The learner's certificate names each NAME (an IP address or a
# host name): the addresses and names the actors will connect to, which they check it against.
# Needs openssl.
# Usage: scripts/remote-credentials.sh DIR [--first-id FIRST] [--actors M] [NAME ...]
set -euo pipefail
usage() { echo "usage: $0 DIR [--first-id FIRST] [--actors M] [NAME ...]" >&2; exit 2; }
[ $# -ge 1 ] || usage
command -v openssl >/dev/null || { echo "$0: openssl is needed for the run's TLS certificates (Debian: apt-get install openssl)" >&2; exit 2; }
dir=$1
shift
first=0 count=1 names=()
while [ $# -gt 0 ]; do
  case "$1" in
    --first-id) [ $# -ge 2 ] || usage; first=$2; shift 2 ;;
    --actors) [ $# -ge 2 ] || usage; count=$2; shift 2 ;;
    *) names+=("$1"); shift ;;
  esac
done
case "$first$count" in *[!0-9]*) echo "$0: --first-id and --actors must be numbers" >&2; exit 2 ;; esac
[ "$count" -ge 1 ] || { echo "$0: --actors must be at least 1" >&2; exit 2; }
learner_names=DNS:colav-learner
for name in "${names[@]}"; do
  # An IPv4 address (digits and dots) or an IPv6 one (it has colons); else a host name.
  if [[ "$name" =~ ^[0-9.]+$ || "$name" == *:* ]]; then
    learner_names+=",IP:${name//[\[\]]/}"
  else
    learner_names+=",DNS:$name"
  fi
done
umask 077
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
key() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1" 2>/dev/null; }
key "$tmp/ca.key"
openssl req -x509 -new -key "$tmp/ca.key" -out "$tmp/ca.pem" -days 30 -subj "/CN=colav run authority" \
  -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" 2>/dev/null
# Folder $1 gets a key and a certificate for common name $2, used as $3, naming $4.
sign() {
  mkdir -p "$1"
  key "$1/key.pem"
  openssl req -new -key "$1/key.pem" -out "$tmp/req.csr" -subj "/CN=$2" 2>/dev/null
  printf 'basicConstraints=CA:FALSE\nkeyUsage=critical,digitalSignature\nextendedKeyUsage=%s\nsubjectAltName=%s\n' \
    "$3" "$4" > "$tmp/req.ext"
  openssl x509 -req -in "$tmp/req.csr" -CA "$tmp/ca.pem" -CAkey "$tmp/ca.key" -CAcreateserial \
    -out "$1/cert.pem" -days 30 -extfile "$tmp/req.ext" 2>/dev/null
  cp "$tmp/ca.pem" "$1/ca.pem"
}
sign "$dir/learner" colav-learner serverAuth "$learner_names"
: > "$dir/learner/credentials"
for ((id = first; id < first + count; id++)); do
  sign "$dir/actor-$id" "colav-actor-$id" clientAuth "DNS:colav-actor-$id"
  line="colav-actor-$id:$(od -An -tx1 -N16 /dev/urandom | tr -d ' \n')"
  printf '%s\n' "$line" > "$dir/actor-$id/credentials"
  printf '%s\n' "$line" >> "$dir/learner/credentials"
done
