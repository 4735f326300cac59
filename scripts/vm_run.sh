#!/usr/bin/env bash
# Boot a throw-away VM with real SocketCAN (vcan0) and run one command in it.
#
# Used by the hardware-in-loop tests when the host kernel has no CAN support.
# The guest is Debian's stock kernel (fetched once with `apt-get download`,
# unpacked with `dpkg -x`, never installed) booted by virtme-ng under QEMU
# software emulation (TCG; KVM is not used). The guest sees the host's file
# system read-only over 9p; only OUT is writable. Inside, before CMD runs:
#   modprobe vcan; ip link add dev vcan0 type vcan; ip link set up vcan0
#   ip link set lo up; ip route add 224.0.0.0/4 dev lo     (LCM udpm on loopback)
# CMD runs in the repository root with the venv's bin/ first on PATH.
#
# Python over 9p is very slow under TCG (every stat and page fault is a round
# trip: `python -c pass` takes seconds). So the venv's interpreter prefix and
# site-packages (minus big packages the tests do not import) are copied once
# into an ext4 image (cached next to the kernel, rebuilt when the venv changes),
# attached as a virtio disk and bind-mounted over the same paths in the
# guest: same paths, local block I/O (for Debian's own python3, prefix /usr, only its
# standard library, /usr/lib/python3.X). -P turns this off.
#
# Usage: scripts/vm_run.sh [-o OUT] [-t SECONDS] [-v] -- CMD [ARGS...]
#        scripts/vm_run.sh -F     (only fetch the kernel and build the Python image;
#                                  needs the network, so `make test` runs it before it
#                                  enters the loopback-only namespace)
#   -o OUT   results folder (default: a new mktemp -d); the guest writes
#            OUT/guest.log (stdout+stderr of CMD) and OUT/rc (its exit code)
#   -t SEC   timeout for the whole VM (default 300)
#   -v       show the guest console (vng --verbose)
#   -P       do not use the Python image (plain 9p)
#   -F       prepare the caches and exit 0 without booting
# Exit status: CMD's exit status, or 124 on timeout, 125 if the guest never
# reported (boot failure; see OUT/vng.log).
# Environment: WAM_VM_CACHE (kernel cache, default build/vm), VENV (default .venv).
#
# Examples:
#   scripts/vm_run.sh -- candump -n 1 vcan0 & ...
#   scripts/vm_run.sh -o /tmp/hil -- python -m pytest -q tests/hil -m hil_guest
set -euo pipefail

ROOT=$(cd "$(dirname "$0")/.." && pwd)
OUT=""
TMO=300
VERBOSE=()
PYIMG=1
FETCH_ONLY=0
while getopts "o:t:vPFh" opt; do
  case $opt in
    o) OUT=$OPTARG ;;
    t) TMO=$OPTARG ;;
    v) VERBOSE=(--verbose) ;;
    P) PYIMG=0 ;;
    F) FETCH_ONLY=1 ;;
    h) sed -n '2,25p' "$0"; exit 0 ;;
    *) exit 2 ;;
  esac
done
shift $((OPTIND - 1))
[ "${1:-}" = "--" ] && shift
[ $# -gt 0 ] || [ $FETCH_ONLY = 1 ] || { echo "vm_run: no command (see -h)" >&2; exit 2; }

CACHE=${WAM_VM_CACHE:-$ROOT/build/vm}
VENV=${VENV:-$ROOT/.venv}
case $CACHE in /*) ;; *) CACHE=$ROOT/$CACHE ;; esac
case $VENV in /*) ;; *) VENV=$ROOT/$VENV ;; esac
[ -n "$OUT" ] || OUT=$(mktemp -d /tmp/vm_run.XXXXXX)
mkdir -p "$OUT" "$CACHE"
OUT=$(cd "$OUT" && pwd)

for tool in qemu-system-x86_64 depmod dpkg apt-get; do
  command -v "$tool" >/dev/null || { echo "vm_run: $tool missing (make sysdeps)" >&2; exit 125; }
done
[ -x "$VENV/bin/vng" ] || { echo "vm_run: $VENV/bin/vng missing (make venv)" >&2; exit 125; }

# ---- kernel cache: newest linux-image-6.1.0-N-amd64 the archive offers ----
kpkg_file=$CACHE/kernel-package
if [ ! -s "$kpkg_file" ]; then
  kpkg=$(apt-cache depends linux-image-amd64 2>/dev/null | awk '/Depends: linux-image-[0-9]/{print $2; exit}')
  if [ -z "$kpkg" ]; then
    apt-get update -qq >/dev/null 2>&1 || true
    kpkg=$(apt-cache depends linux-image-amd64 2>/dev/null | awk '/Depends: linux-image-[0-9]/{print $2; exit}')
  fi
  [ -n "$kpkg" ] || { echo "vm_run: cannot resolve linux-image-amd64" >&2; exit 125; }
  echo "$kpkg" > "$kpkg_file"
fi
kpkg=$(cat "$kpkg_file")
kver=${kpkg#linux-image-}
KROOT=$CACHE/root
VMLINUZ=$KROOT/boot/vmlinuz-$kver
if [ ! -f "$KROOT/lib/modules/$kver/modules.dep" ]; then
  echo "vm_run: fetching $kpkg (about 70 MB, once)" >&2
  (cd "$CACHE" && ls ${kpkg}_*.deb >/dev/null 2>&1 || apt-get download "$kpkg" >/dev/null 2>&1) ||
    { echo "vm_run: apt-get download $kpkg failed (no network here? run scripts/vm_run.sh -F outside the namespace)" >&2; exit 125; }
  deb=$(ls "$CACHE"/${kpkg}_*.deb | head -n1)
  rm -rf "$KROOT"
  dpkg -x "$deb" "$KROOT"
  depmod -b "$KROOT" "$kver"
fi

# ---- Python image -----------------------------------------------------------
DISK=()
MOUNTS=""
if [ $PYIMG = 1 ] && command -v mke2fs >/dev/null; then
  read -r PYPREFIX PYSITE < <("$VENV/bin/python" -c 'import sys, sysconfig; print(sys.base_prefix, sysconfig.get_paths()["purelib"])')
  ver=$("$VENV/bin/python" -c 'import sys; print(f"python{sys.version_info[0]}.{sys.version_info[1]}")')
  # Debian's own python3 has the prefix /usr: an image bound over it would hide the rest
  # of /usr in the guest, so then only its standard library goes into the image.
  case $PYPREFIX in
    /usr|/usr/local|/) PYPARTS=("lib/$ver"); PYBIND=lib/$ver ;;
    *) PYPARTS=(bin lib); PYBIND="" ;;
  esac
  IMG=$CACHE/python.img
  # The editable install's finder is in the key too: a package added to pyproject.toml
  # (e.g. wampaths) changes its mapping, not pip freeze.
  KEY=$(printf '%s %s layout-3\n' "$PYPREFIX" "$PYSITE"
        { "$VENV/bin/python" -m pip freeze 2>/dev/null; cat "$PYSITE"/__editable__* 2>/dev/null || true; } | md5sum)
  if [ ! -s "$IMG" ] || [ "$(cat "$IMG.key" 2>/dev/null)" != "$KEY" ]; then
    echo "vm_run: building the guest Python image (once per venv change)" >&2
    STAGE=$(mktemp -d "$CACHE/stage.XXXXXX")
    mkdir -p "$STAGE/prefix" "$STAGE/site"
    (cd "$PYPREFIX" && tar cf - --exclude="lib/$ver/test" --exclude="lib/$ver/site-packages" \
        --exclude="lib/$ver/config-*" --exclude="lib/$ver/idlelib" --exclude="lib/$ver/tkinter" \
        --exclude="lib/$ver/turtledemo" --exclude="lib/$ver/ensurepip" --exclude="lib/$ver/lib2to3" \
        --exclude='*.a' --exclude='__pycache__/*.opt-*.pyc' "${PYPARTS[@]}") | tar xf - -C "$STAGE/prefix"
    for so in "$STAGE"/prefix/lib/libpython*.so*; do
      [ -L "$so" ] || strip --strip-debug "$so" 2>/dev/null || true
    done
    # scipy and nlopt stay in: `learner train --attach` (the attached-training HIL test)
    # needs them; matplotlib and its kin do not (train skips its plots without it), nor
    # do the sweep's Ray, the fuzzers, the URDF check's Pinocchio, the browser view and
    # its test driver (none runs in the guest): leaving them out keeps the image small
    # and its build short on a fresh machine.
    (cd "$PYSITE" && tar cf - --exclude='scipy/*/tests' --exclude='matplotlib' \
        --exclude='mpl_toolkits' --exclude='fontTools' --exclude='PIL' --exclude='pillow.libs' \
        --exclude='pip' --exclude='contourpy' --exclude='kiwisolver' \
        --exclude='ray' --exclude='atheris' --exclude='*_with_fuzzer.so' --exclude='cmeel.prefix' \
        --exclude='embreex*' --exclude='selenium' --exclude='viser' --exclude='trimesh' \
        --exclude='networkx' --exclude='tensorboard_data_server' --exclude='grpc' .) | tar xf - -C "$STAGE/site"
    size=$(( $(du -sm "$STAGE" | cut -f1) * 13 / 10 + 32 ))
    rm -f "$IMG"
    mke2fs -q -t ext4 -O ^has_journal -L wampy -d "$STAGE" "$IMG" "${size}M"
    rm -rf "$STAGE"
    echo "$KEY" > "$IMG.key"
  fi
  # read-only, so several VMs (or test runs) can share the cached image
  DISK=("--qemu-opts=-drive file=$IMG,if=virtio,format=raw,readonly=on")
  MOUNTS=$(printf 'modprobe -q virtio_blk; modprobe -q ext4\n'
           printf 'mkdir -p /tmp/wampy; for i in $(seq 50); do [ -b /dev/vda ] && break; sleep 0.1; done\n'
           printf 'if mount -o ro /dev/vda /tmp/wampy; then mount --bind /tmp/wampy/prefix/%s %q && mount --bind /tmp/wampy/site %q; else echo "vm_run: python image not mounted, using 9p"; fi\n' "$PYBIND" "$PYPREFIX/$PYBIND" "$PYSITE")
fi

[ $FETCH_ONLY = 1 ] && exit 0

# ---- guest script ----------------------------------------------------------
rm -f "$OUT/rc" "$OUT/guest.log"
GUEST=$OUT/guest.sh
{
  echo '#!/bin/bash'
  echo "exec >\"$OUT/guest.log\" 2>&1"
  echo 'rc=0'
  echo 'modprobe vcan && ip link add dev vcan0 type vcan && ip link set up vcan0 || rc=126'
  echo 'ip link set lo up; ip route add 224.0.0.0/4 dev lo || true'
  echo "$MOUNTS"
  echo "export PATH=\"$VENV/bin:\$PATH\" PYTHONDONTWRITEBYTECODE=1 WAM_IN_VM=1 WAM_IN_NETNS=1"
  echo 'export LCM_DEFAULT_URL="udpm://239.255.76.67:7667?ttl=0"'
  echo "export HOME=/tmp WAM_VM_OUT=\"$OUT\""
  printf 'cd %q\n' "$ROOT"
  printf 'if [ $rc -eq 0 ]; then'
  printf ' %q' "$@"
  printf '; rc=$?; fi\n'
  echo "echo \$rc > \"$OUT/rc\""
  echo 'sync'
  echo 'exit $rc'
} > "$GUEST"
chmod +x "$GUEST"

export PATH="$VENV/bin:$PATH"
set +e
timeout "$TMO" vng --disable-kvm --force-9p --rwdir "$OUT" --run "$VMLINUZ" \
  --user root --memory 1G "${DISK[@]}" "${VERBOSE[@]}" -- "bash $GUEST" >"$OUT/vng.log" 2>&1 </dev/null
vrc=$?
set -e
[ ${#VERBOSE[@]} -gt 0 ] && cat "$OUT/vng.log" >&2
if [ -s "$OUT/rc" ]; then
  cat "$OUT/guest.log"
  exit "$(cat "$OUT/rc")"
fi
[ $vrc -eq 124 ] && { echo "vm_run: timed out after ${TMO}s" >&2; exit 124; }
echo "vm_run: guest did not report (vng exit $vrc); see $OUT/vng.log" >&2
exit 125
