#!/usr/bin/env bash
# `make fresh-check`: the README's two commands on a bare Debian 12, as a new user runs them.
#
# 1. A bare Debian 12 root: `mmdebstrap --variant=apt` plus git, make, python3,
#    python3-venv, sudo. Its tarball is cached in CACHE (default /var/cache/wam-risk/)
#    under a name keyed by suite, mirrors, package list and apt options, so it is
#    rebuilt when any of them changes, when it is missing, or when it is older than
#    WAM_FRESH_MAX_AGE_DAYS (default 30).
# 2. The tarball is unpacked into a scratch directory, the repository's committed HEAD
#    is cloned into /root/wam-risk there (uncommitted changes are NOT tested), and the
#    host's /etc/resolv.conf is copied in so apt and pip reach Debian and PyPI.
# 3. In a private mount namespace (so every mount goes away with it, and removing the
#    scratch root can never reach the host's /dev or /sys): proc, sys, dev (with pts,
#    shm), a tmpfs on /run; then, chrooted, as root, with a clean environment:
#        make run     then     make test
#    Each must exit 0; each is limited to WAM_FRESH_TIMEOUT seconds (default 3600).
# 4. The scratch root is removed afterwards (the cache is kept); on failure the
#    clone's VM logs are copied next to the log first.
#
# Progress (a timestamp per phase) goes to stdout; everything, including the
# output of both make commands, to LOG (default build/fresh-check/fresh-check.log
# in this repository), whose tail is printed on failure. Safe to run twice; runs
# are serialised by a lock in CACHE. Needs root; installs mmdebstrap if missing.
#
# Environment: WAM_FRESH_CACHE, WAM_FRESH_SCRATCH (parent of the scratch root,
# default /var/tmp), WAM_FRESH_MIRROR and WAM_FRESH_SECURITY (the Debian and security
# archives; default: the ones this machine's apt sources use for bookworm and
# bookworm-security),
# WAM_FRESH_TIMEOUT, WAM_FRESH_MAX_AGE_DAYS, WAM_FRESH_KEEP=1 (keep the scratch root).
# Passed into the root when set on the host: http_proxy, https_proxy, no_proxy and
# PIP_CERT (the file is copied in; for sites whose TLS goes through an inspecting
# proxy), and apt's Acquire::Check-Valid-Until / Check-Date "false".
set -euo pipefail

REPO=$(cd "$(dirname "$0")/.." && pwd)
CACHE=${WAM_FRESH_CACHE:-/var/cache/wam-risk}
SCRATCH_PARENT=${WAM_FRESH_SCRATCH:-/var/tmp}
# The first URI the host's apt sources (deb822 .sources or one-line .list) give for a suite.
host_uri() {
  local want=$1
  { awk -v want="$want" 'BEGIN { RS = ""; FS = "\n" }
      { uri = ""; suites = ""; types = ""
        for (i = 1; i <= NF; i++) {
          if ($i ~ /^URIs:/)   { v = $i; sub(/^URIs:[ \t]*/, "", v); split(v, u, /[ \t]+/); uri = u[1] }
          if ($i ~ /^Suites:/) { v = $i; sub(/^Suites:[ \t]*/, "", v); suites = " " v " " }
          if ($i ~ /^Types:/)  { types = $i } }
        if (uri != "" && types ~ /(^|[ \t])deb([ \t]|$)/ && index(suites, " " want " ")) print uri }' \
      /etc/apt/sources.list.d/*.sources 2>/dev/null
    grep -h '^deb ' /etc/apt/sources.list /etc/apt/sources.list.d/*.list 2>/dev/null |
      sed 's/\[[^]]*\]//' | awk -v want="$want" '$3 == want { print $2 }' || true
  } | head -n 1
}
MIRROR=${WAM_FRESH_MIRROR:-$(host_uri bookworm)}
SECURITY=${WAM_FRESH_SECURITY:-$(host_uri bookworm-security)}
[ -n "$MIRROR" ] && [ -n "$SECURITY" ] || {
  echo "fresh_check: no bookworm / bookworm-security archive in this machine's apt sources; set WAM_FRESH_MIRROR and WAM_FRESH_SECURITY" >&2
  exit 2; }
TMO=${WAM_FRESH_TIMEOUT:-3600}
MAX_AGE=${WAM_FRESH_MAX_AGE_DAYS:-30}
SUITE=bookworm
INCLUDE=git,make,python3,python3-venv,sudo
LOGDIR=$REPO/build/fresh-check
LOG=$LOGDIR/fresh-check.log
CLONE=/root/wam-risk

T0=$(date +%s)
phase() { printf '[%s +%4ds] %s\n' "$(date -u +%H:%M:%S)" $(( $(date +%s) - T0 )) "$*" | tee -a "$LOG"; }
die() { phase "FAIL: $*"; exit 1; }

[ "$(id -u)" -eq 0 ] || { echo "fresh_check: needs root (chroot, mounts, mmdebstrap)" >&2; exit 2; }
mkdir -p "$LOGDIR" "$CACHE"
exec 9>"$CACHE/.lock"
flock -n 9 || { echo "fresh_check: waiting for another fresh-check to finish"; flock 9; }
rm -rf "$LOGDIR/artifacts"
: > "$LOG"

phase "fresh-check of $(git -C "$REPO" rev-parse --short HEAD) (committed HEAD; uncommitted changes are not tested); log $LOG"
if [ -n "$(git -C "$REPO" status --porcelain --untracked-files=no)" ]; then
  phase "note: the working tree has uncommitted changes; they are not part of this check"
fi

if ! command -v mmdebstrap >/dev/null; then
  phase "installing mmdebstrap"
  apt-get update -qq >>"$LOG" 2>&1
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends mmdebstrap >>"$LOG" 2>&1
fi

# ---- 1. the cached bare root ------------------------------------------------------
APTOPTS=()
eval "$(apt-config shell VALID Acquire::Check-Valid-Until CHKDATE Acquire::Check-Date)"
case ${VALID:-} in false|no|0) APTOPTS+=(--aptopt='Acquire::Check-Valid-Until "false"') ;; esac
case ${CHKDATE:-} in false|no|0) APTOPTS+=(--aptopt='Acquire::Check-Date "false"') ;; esac
SOURCES=("deb $MIRROR $SUITE main" "deb $MIRROR $SUITE-updates main" "deb $SECURITY $SUITE-security main")
KEY=$(printf '%s\n' "v1" "$SUITE" "$INCLUDE" "${SOURCES[@]}" "${APTOPTS[@]}" | sha256sum | cut -c1-12)
TARBALL=$CACHE/debian12-apt-$KEY.tar
if [ -s "$TARBALL" ] && [ -z "$(find "$TARBALL" -mtime +"$MAX_AGE")" ]; then
  phase "bare root: cached $TARBALL"
else
  phase "bare root: mmdebstrap --variant=apt --include=$INCLUDE $SUITE (cache key $KEY)"
  rm -f "$CACHE"/debian12-apt-*.tar "$CACHE"/debian12-apt-*.tar.part
  mmdebstrap --variant=apt --include="$INCLUDE" "${APTOPTS[@]}" --format=tar \
    "$SUITE" "$TARBALL.part" "${SOURCES[@]}" >>"$LOG" 2>&1 || die "mmdebstrap (see $LOG)"
  mv "$TARBALL.part" "$TARBALL"
  phase "bare root: cached $TARBALL ($(du -h "$TARBALL" | cut -f1))"
fi

# ---- 2. scratch root and clone ----------------------------------------------------
mkdir -p "$SCRATCH_PARENT"
R=$(mktemp -d "$SCRATCH_PARENT/wam-fresh.XXXXXX")
RC=1
cleanup() {
  local rc=$?
  # Processes left in the root (a stray daemon) would keep it busy; they are ours.
  for p in /proc/[0-9]*; do
    [ "$(readlink "$p/root" 2>/dev/null)" = "$R" ] && kill -9 "${p#/proc/}" 2>/dev/null || true
  done
  if [ "$RC" -ne 0 ] && [ -d "$R$CLONE/build/vm" ]; then
    mkdir -p "$LOGDIR/artifacts"
    (cd "$R$CLONE" && find build/vm -maxdepth 2 \( -name '*.log' -o -name '*.xml' -o -name rc \) \
      -exec cp --parents -t "$LOGDIR/artifacts" {} +) 2>/dev/null || true
  fi
  # The mounts lived in the namespace of the chroot runs only; check anyway.
  if grep -q " $R/" /proc/self/mounts; then
    phase "unmounting leftovers under $R"
    grep " $R/" /proc/self/mounts | awk '{print $2}' | sort -r | xargs -r -n1 umount -l || true
  fi
  if [ "${WAM_FRESH_KEEP:-0}" = 1 ]; then
    phase "scratch root kept: $R"
  elif ! grep -q " $R/" /proc/self/mounts; then
    rm -rf --one-file-system "$R"
    phase "scratch root removed"
  else
    phase "scratch root $R left in place: still mounted"
  fi
  if [ "$RC" -ne 0 ]; then
    echo "---- tail of $LOG ----"
    tail -c 1000000 "$LOG" | tr '\r' '\n' | tail -n 60   # progress bars end lines with CR
    [ -d "$LOGDIR/artifacts" ] && echo "---- VM logs copied to $LOGDIR/artifacts"
  fi
  exit $rc
}
trap cleanup EXIT
trap 'exit 130' INT TERM

phase "scratch root $R: unpacking"
tar -xf "$TARBALL" -C "$R" --numeric-owner
cp -L /etc/resolv.conf "$R/etc/resolv.conf"
# mmdebstrap writes no /etc/hosts; every installed Debian machine has one naming localhost
# (the browser test's driver is reached at http://localhost:PORT).
[ -s "$R/etc/hosts" ] || printf '127.0.0.1\tlocalhost\n::1\t\tlocalhost ip6-localhost ip6-loopback\n' > "$R/etc/hosts"
git clone -q --no-hardlinks --no-checkout "$REPO" "$R$CLONE" >>"$LOG" 2>&1
git -C "$R$CLONE" checkout -q --detach "$(git -C "$REPO" rev-parse HEAD)" >>"$LOG" 2>&1

ENVV=(HOME=/root PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin TERM=dumb)
for v in http_proxy https_proxy no_proxy HTTP_PROXY HTTPS_PROXY NO_PROXY; do
  [ -n "${!v:-}" ] && ENVV+=("$v=${!v}")
done
if [ -n "${PIP_CERT:-}" ] && [ -f "$PIP_CERT" ]; then
  mkdir -p "$R/etc/fresh-check"
  cp -L "$PIP_CERT" "$R/etc/fresh-check/pip-cert.pem"
  ENVV+=(PIP_CERT=/etc/fresh-check/pip-cert.pem)
fi

# ---- 3. the README's commands, chrooted ---------------------------------------------
in_root() {   # in_root CMD...: run CMD in the root, in a mount namespace of its own
  unshare --mount --propagation private -- bash -euc '
    R=$1; shift
    # The root a mount point of its own, as / is on a real machine: `unshare -m`
    # (tests that mount a small tmpfs or a read-only bind) makes / private, which
    # fails on a plain chroot directory.
    mount --bind "$R" "$R"
    mount -t proc proc "$R/proc"
    mount -t sysfs sysfs "$R/sys"
    mount --rbind /dev "$R/dev"; mount --make-rslave "$R/dev"
    mount -t tmpfs -o mode=755 tmpfs "$R/run"
    trap "umount -R \"$R\" 2>/dev/null || true" EXIT
    chroot "$R" "$@"
  ' fresh "$R" env -i "${ENVV[@]}" "$@"
}

for cmd in "make run" "make test"; do
  phase "$cmd: start (in the root, as root, in $CLONE)"
  echo "==== $cmd ====" >>"$LOG"
  set +e
  timeout --kill-after=30 "$TMO" bash -c "$(declare -f in_root); $(declare -p R ENVV); in_root bash -c 'cd $CLONE && $cmd'" \
    >>"$LOG" 2>&1 </dev/null
  rc=$?
  set -e
  [ $rc -eq 124 ] && die "$cmd: timed out after ${TMO}s"
  [ $rc -eq 0 ] || die "$cmd: exit $rc"
  phase "$cmd: passed"
  case $cmd in
    "make test") grep -E '^[0-9]+ passed|^=+ .*(passed|failed).* =+$|[0-9]+ (passed|failed)' "$LOG" | tail -n 3 | sed 's/^/    /' ;;
  esac
done

RC=0
phase "fresh-check passed: make run and make test exit 0 on a bare Debian 12 root ($(( $(date +%s) - T0 )) s)"
