#!/usr/bin/env bash
# Build a Debian base image from Debian's own packages, for machines that reach
# no image registry (docker pull fails) but do reach a Debian mirror.
#
#   docker/build-base-image.sh [TAG]      (default TAG: nutation-sim/debian:bookworm)
#
# debootstrap --variant=minbase bookworm into a temporary directory, then
# `docker import` the tree as TAG. The result is close to debian:bookworm-slim
# (apt, dpkg, bash, coreutils; no Python), so the Dockerfile installs the same
# packages on it as on the public image. Idempotent: nothing is done when TAG
# already exists. Needs root (debootstrap), a running dockerd, and about 45 s.
#
# Environment: DEBIAN_SUITE (bookworm), DEBIAN_MIRROR (http://deb.debian.org/debian).
set -euo pipefail

TAG=${1:-nutation-sim/debian:bookworm}
SUITE=${DEBIAN_SUITE:-bookworm}
MIRROR=${DEBIAN_MIRROR:-http://deb.debian.org/debian}

log() { printf '[base-image] %s\n' "$*"; }

if docker image inspect "$TAG" >/dev/null 2>&1; then
  log "$TAG already present"
  exit 0
fi
if [ "$(id -u)" != 0 ]; then
  log "debootstrap needs root; run as root or pull a public image instead" >&2
  exit 1
fi
if ! command -v debootstrap >/dev/null 2>&1; then
  log "installing debootstrap"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq debootstrap >/dev/null
fi

ROOTFS=$(mktemp -d /var/tmp/nutation-rootfs.XXXXXX)
trap 'rm -rf "$ROOTFS"' EXIT
log "debootstrap --variant=minbase $SUITE -> $ROOTFS"
start=$(date +%s)
debootstrap --variant=minbase "$SUITE" "$ROOTFS" "$MIRROR" >"$ROOTFS.log" 2>&1 \
  || { tail -n 30 "$ROOTFS.log"; log "debootstrap failed (log: $ROOTFS.log)"; exit 1; }
rm -f "$ROOTFS.log"

# What the official slim images do: the security suite, no apt caches or
# translations, no recommended packages, and the debootstrap leftovers gone.
cat >"$ROOTFS/etc/apt/sources.list" <<EOF
deb $MIRROR $SUITE main
deb $MIRROR $SUITE-updates main
deb http://deb.debian.org/debian-security $SUITE-security main
EOF
cat >"$ROOTFS/etc/apt/apt.conf.d/docker-clean" <<'EOF'
DPkg::Post-Invoke { "rm -f /var/cache/apt/archives/*.deb /var/cache/apt/archives/partial/*.deb /var/cache/apt/*.bin || true"; };
APT::Update::Post-Invoke { "rm -f /var/cache/apt/archives/*.deb /var/cache/apt/archives/partial/*.deb /var/cache/apt/*.bin || true"; };
Dir::Cache::pkgcache ""; Dir::Cache::srcpkgcache "";
EOF
echo 'APT::Install-Recommends "false";' >"$ROOTFS/etc/apt/apt.conf.d/docker-no-recommends"
echo 'Acquire::Languages "none";' >"$ROOTFS/etc/apt/apt.conf.d/docker-no-languages"
rm -rf "$ROOTFS"/var/cache/apt/archives/*.deb "$ROOTFS"/var/lib/apt/lists/* "$ROOTFS"/debootstrap

log "docker import -> $TAG"
tar -C "$ROOTFS" -c . | docker import \
  --change 'ENV PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin' \
  --change 'CMD ["bash"]' \
  --message "debootstrap --variant=minbase $SUITE ($MIRROR)" \
  - "$TAG" >/dev/null
log "built $TAG in $(($(date +%s) - start)) s"
