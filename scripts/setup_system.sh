#!/usr/bin/env bash
# Install the Debian packages the build, the tests and the VM-based vcan tests need.
# Idempotent: does nothing when everything is present.
set -euo pipefail
pkgs=(build-essential pkg-config cmake
      liblcm-dev liblcm-bin libglib2.0-dev libode-dev liborocos-kdl-dev libeigen3-dev libnlopt-dev
      libtomlplusplus-dev libjansson-dev libssl-dev
      can-utils rt-tests iproute2 util-linux sqlite3 clang libclang-rt-14-dev
      qemu-system-x86 kmod busybox-static e2fsprogs
      liburdfdom-tools chromium chromium-driver
      file mount stress-ng)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then exit 0; fi
echo "setup: installing ${missing[*]}"
SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
