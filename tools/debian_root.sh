#!/usr/bin/env bash
# Makes, once, the Debian unstable root in which the real Blender program runs
# (blender_tests/real_blender): `debootstrap --variant=minbase sid`, then, inside
# it, Blender and what the real-window tests use (Xvfb, Mesa, ImageMagick's
# `import`, xdotool, tesseract).
#
# Usage: tools/debian_root.sh [DIR]   (default: .venv/debian-sid, an ignored folder)
#   Environment: DEBIAN_MIRROR (default: the Debian mirror apt uses on this host).
# A stamp file (DIR/.shading-lab-root) records a finished root: a re-run is
# instant. A run that fails leaves no stamp and says which step failed; the next
# run starts that root again from the beginning.
# Needs root (debootstrap and chroot) and the network.
set -euo pipefail
export PATH="$PATH:/usr/sbin:/sbin"  # unshare, chroot
root="$(cd "$(dirname "$0")/.." && pwd)"
dir="${1:-$root/.venv/debian-sid}"
stamp="$dir/.shading-lab-root"
packages=(blender xvfb xauth libgl1-mesa-dri python3-numpy python3-openimageio
          python3-cattr imagemagick xdotool tesseract-ocr tesseract-ocr-eng
          x11-utils python3-requests python3-matplotlib)

fail() { echo "tools/debian_root.sh: error: $*" >&2; exit 1; }

# The stamp's second line: the packages the root was made with. A root made
# with fewer gets the missing ones added, not made again.
if [ -f "$stamp" ] && [ "$(sed -n 2p "$stamp")" = "${packages[*]}" ]; then
  exit 0
fi
[ "$(id -u)" = 0 ] || fail "making the Debian root needs root (debootstrap, chroot); run as root"

# The mirror: the one this host's apt already uses, else Debian's own name.
mirror="${DEBIAN_MIRROR:-}"
if [ -z "$mirror" ]; then
  mirror="$(grep -rhoE '^(URIs:|deb) +https?://[^ ]+/debian/?( |$)' /etc/apt/sources.list /etc/apt/sources.list.d 2>/dev/null \
            | head -n1 | sed -E 's/^(URIs:|deb) +//; s/ +$//')" || true
fi
[ -n "$mirror" ] || mirror="http://deb.debian.org/debian"

start=$(date +%s)
step() { echo "=== debian root: $* ($(( $(date +%s) - start )) s)"; }

in_root() {
  unshare --mount --propagation private -- sh -c '
    d="$1"; shift
    mount -t proc proc "$d/proc" && mount --rbind /dev "$d/dev" && mount --rbind /sys "$d/sys" &&
    exec chroot "$d" /usr/bin/env -i PATH=/usr/sbin:/usr/bin:/sbin:/bin HOME=/root LANG=C.UTF-8 \
      DEBIAN_FRONTEND=noninteractive "$@"' sh "$dir" "$@"
}

install_packages() {
  local log
  step "apt-get update inside the root"
  in_root apt-get -o Acquire::Check-Valid-Until=false update -qq \
    || fail "apt-get update inside the root failed (network?)"
  step "apt-get install --no-install-recommends ${packages[*]}"
  log="$(mktemp)"
  if ! in_root apt-get -o Acquire::Check-Valid-Until=false install -y -q --no-install-recommends \
        "${packages[@]}" >"$log" 2>&1; then
    tail -n 30 "$log" >&2
    rm -f "$log"
    fail "apt-get install inside the root failed; see above"
  fi
  rm -f "$log"
  in_root apt-get clean || true
}

finish() {
  local version
  version="$(in_root blender --version 2>/dev/null | head -n1)" || true
  case "$version" in
    Blender*) ;;
    *) fail "blender does not run inside the root (blender --version said: '$version')" ;;
  esac
  printf '%s\n%s\n' "$version" "${packages[*]}" >"$stamp"
  step "done: $version in $dir ($(du -sh --one-file-system "$dir" | cut -f1))"
}

if [ -f "$stamp" ]; then
  step "adding packages to the root at $dir"
  rm -f "$stamp"
  install_packages
  finish
  exit 0
fi

if ! command -v debootstrap >/dev/null; then
  step "installing debootstrap on this host with apt"
  apt-get update -qq || fail "apt-get update failed on this host (network?)"
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq debootstrap >/dev/null \
    || fail "apt-get install debootstrap failed on this host"
fi

# A half-made root from an earlier failed run is started again.
if [ -e "$dir" ]; then
  step "removing an unfinished root at $dir"
  if grep -q " $dir/" /proc/mounts; then
    fail "something is still mounted under $dir (see /proc/mounts); unmount it first"
  fi
  rm -rf --one-file-system "$dir"
fi
mkdir -p "$(dirname "$dir")"

step "debootstrap --variant=minbase sid (from the host's Debian mirror)"
log="$(mktemp)"
if ! debootstrap --variant=minbase sid "$dir" "$mirror" >"$log" 2>&1; then
  tail -n 20 "$log" >&2
  rm -f "$log"
  fail "debootstrap of Debian sid failed (network, or the mirror has no sid?); see above"
fi
rm -f "$log"

cp /etc/resolv.conf "$dir/etc/resolv.conf" 2>/dev/null || true
# Sid's Release file may have expired for apt; debootstrap does not check.
echo 'Acquire::Check-Valid-Until "false";' >"$dir/etc/apt/apt.conf.d/99shading-lab"
# No manual pages or documentation: a smaller root, a faster install.
printf '%s\n' 'path-exclude=/usr/share/doc/*' 'path-exclude=/usr/share/man/*' \
  'path-exclude=/usr/share/info/*' >"$dir/etc/dpkg/dpkg.cfg.d/01shading-lab"
# Blender lists the mounted file systems.
ln -sf /proc/self/mounts "$dir/etc/mtab"
install_packages
finish
