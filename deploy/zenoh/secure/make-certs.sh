#!/usr/bin/env bash
# Example PKI for the mutual-TLS configs in this directory: a CA and
# certificates for the router, the server, the bridge and one API client.
#
#   deploy/zenoh/secure/make-certs.sh DIR
#   ROUTER_SAN="DNS:router.robot.lan,IP:<ROUTER_IP>" deploy/zenoh/secure/make-certs.sh DIR
#
# Writes into DIR (created if needed; existing files are kept, so
# re-running never replaces a CA by accident):
#   ca.crt ca.key                 the CA (keep ca.key offline; only ca.crt is deployed)
#   router.crt router.key         CN pointfoot-router; subjectAltName IP:127.0.0.1,
#                                 DNS:localhost and $ROUTER_SAN (the address clients
#                                 connect to: verify_name_on_connect checks it)
#   server.crt server.key         CN pointfoot-server  } the names the router's
#   bridge.crt bridge.key         CN pointfoot-bridge  } access control matches
#   client.crt client.key         CN pointfoot-client  } (cert_common_names)
# Keys are ECDSA P-256 in PKCS#8, mode 0600. Certificates last $DAYS days (825).
#
# Never commit the output: DIR should be outside the repository (the script
# refuses a DIR inside a git work tree unless ALLOW_IN_REPO=1), and
# deploy/zenoh/secure/.gitignore ignores key files anyway.
set -euo pipefail

usage() { echo "usage: [ROUTER_SAN=...] [DAYS=825] $0 DIR" >&2; exit 2; }
[ $# -eq 1 ] || usage
dir=$1
days=${DAYS:-825}
router_san="IP:127.0.0.1,DNS:localhost${ROUTER_SAN:+,$ROUTER_SAN}"
command -v openssl >/dev/null || { echo "$0: openssl not found" >&2; exit 1; }

mkdir -p "$dir"
if [ "${ALLOW_IN_REPO:-0}" != 1 ] && git -C "$dir" rev-parse --is-inside-work-tree >/dev/null 2>&1; then
    echo "$0: $dir is inside a git work tree; private keys do not belong in a repository" >&2
    echo "(set ALLOW_IN_REPO=1 to do it anyway)" >&2
    exit 1
fi
umask 077
cd "$dir"

serial() { echo "0x$(openssl rand -hex 16)"; }

if [ ! -e ca.crt ]; then
    openssl req -x509 -new -nodes -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 \
        -keyout ca.key -out ca.crt -days "$days" -subj "/CN=pointfoot-example-ca" \
        -set_serial "$(serial)" \
        -addext "basicConstraints=critical,CA:TRUE,pathlen:0" \
        -addext "keyUsage=critical,keyCertSign,cRLSign" 2>/dev/null
    echo "made ca.crt"
fi

# leaf NAME SAN: a certificate signed by the CA, usable as TLS server and client.
leaf() {
    local name=$1 san=$2
    [ -e "$name.crt" ] && { echo "kept $name.crt"; return; }
    openssl req -new -nodes -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 \
        -keyout "$name.key" -out "$name.csr" -subj "/CN=pointfoot-$name" 2>/dev/null
    {
        echo "basicConstraints=critical,CA:FALSE"
        echo "keyUsage=critical,digitalSignature"
        echo "extendedKeyUsage=serverAuth,clientAuth"
        echo "subjectAltName=$san"
    } > "$name.ext"
    openssl x509 -req -in "$name.csr" -CA ca.crt -CAkey ca.key -set_serial "$(serial)" \
        -days "$days" -extfile "$name.ext" -out "$name.crt" 2>/dev/null
    rm -f "$name.csr" "$name.ext"
    openssl verify -CAfile ca.crt "$name.crt" >/dev/null
    echo "made $name.crt (CN pointfoot-$name)"
}

leaf router "$router_san"
leaf server "DNS:pointfoot-server"
leaf bridge "DNS:pointfoot-bridge"
leaf client "DNS:pointfoot-client"
chmod 600 ./*.key
chmod 644 ./*.crt
echo "certificates in $(pwd); install ca.crt and each node's .crt/.key under /etc/pointfoot/certs/"
