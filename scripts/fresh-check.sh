#!/usr/bin/env bash
# Proves that the README's two commands work on a bare machine: builds a minimal Debian 12
# root (debootstrap --variant=minbase, plus git, gcc, libc6-dev and pkg-config: what a
# slim Rust image has), lends it this machine's Rust toolchain read-only, clones the
# committed HEAD of this repository into it and runs `scripts/render.sh` and
# `scripts/test.sh` there, from nothing: no packages of ours, no crates, no target/.
#
#   sudo scripts/fresh-check.sh [LOGDIR]      (default LOGDIR: target/fresh-check)
#
# Slow (a full build and test run, ~15 min on 2 cores) and needs root (debootstrap,
# chroot, bind mounts) and access to Debian's package archive and crates.io; not part of
# CI. Environment:
#   FRESH_ROOT    where the root is built (default /var/tmp/ashray-fresh); wiped each run
#   FRESH_MIRROR  Debian mirror for debootstrap (default: debootstrap's own)
#   FRESH_SHARED  folder mounted read-only as ../shared beside the clone (default: the
#                 repository's ../shared, when there is one: the sample models the tests use)
#   FRESH_TOOLCHAIN  Rust toolchain folder to lend (default: `rustc --print sysroot`)
#   FRESH_CA_BUNDLE  CA bundle cargo trusts inside the root (default: this machine's
#                 /etc/ssl/certs/ca-certificates.crt): on a network that intercepts TLS,
#                 the fresh root's own certificates cannot reach crates.io. Only cargo
#                 gets it; the root's ca-certificates package is still setup.sh's to install.
# The pristine root is kept as a tarball beside FRESH_ROOT so a second run skips
# debootstrap; delete it to start from debootstrap again.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
logdir="$(realpath -m "${1:-$repo/target/fresh-check}")"
fresh="${FRESH_ROOT:-/var/tmp/ashray-fresh}"
pristine="$fresh.pristine.tar"
toolchain="${FRESH_TOOLCHAIN:-$(rustc --print sysroot)}"
shared="${FRESH_SHARED:-$repo/../shared}"
ca_bundle="${FRESH_CA_BUNDLE:-/etc/ssl/certs/ca-certificates.crt}"

[ "$(id -u)" -eq 0 ] || { echo "fresh-check: needs root (debootstrap, chroot, mount)" >&2; exit 1; }
command -v debootstrap >/dev/null || { echo "fresh-check: install debootstrap first (apt-get install debootstrap)" >&2; exit 1; }
[ -x "$toolchain/bin/cargo" ] || { echo "fresh-check: no cargo in $toolchain/bin" >&2; exit 1; }
mkdir -p "$logdir"

mounts=()
cleanup() {
  local i
  for ((i = ${#mounts[@]} - 1; i >= 0; i--)); do umount -l "${mounts[i]}" 2>/dev/null || true; done
  mounts=()
}
trap cleanup EXIT
bind() { # bind SRC DST [ro]
  mkdir -p "$2"
  mount --bind "$1" "$2"
  mounts+=("$2")
  if [ "${3:-}" = ro ]; then mount -o remount,bind,ro "$2"; fi
}

# Never delete through a live mount (a bind of /dev or of the toolchain would go with it).
if grep -q " $fresh[/ ]" /proc/mounts; then
  echo "fresh-check: something is still mounted under $fresh; unmount it first" >&2
  exit 1
fi
rm -rf "$fresh"
mkdir -p "$fresh"
if [ -f "$pristine" ]; then
  tar -C "$fresh" -xf "$pristine"
else
  echo "fresh-check: debootstrap bookworm (minbase) into $fresh" >&2
  debootstrap --variant=minbase --include=git,gcc,libc6-dev,pkg-config bookworm "$fresh" \
    ${FRESH_MIRROR:+"$FRESH_MIRROR"} >"$logdir/debootstrap.log" 2>&1 \
    || { tail -20 "$logdir/debootstrap.log" >&2; exit 1; }
  tar -C "$fresh" -cf "$pristine" .
fi

cp /etc/resolv.conf "$fresh/etc/resolv.conf"
mkdir -p "$fresh/proc" "$fresh/sys" "$fresh/dev"
mount -t proc proc "$fresh/proc"
mounts+=("$fresh/proc")
bind /sys "$fresh/sys" ro
bind /dev "$fresh/dev"
bind "$toolchain" "$fresh/opt/rust" ro
git clone --quiet --no-hardlinks "$repo" "$fresh/root/ashray"
if [ -d "$shared" ]; then bind "$(realpath "$shared")" "$fresh/root/shared" ro; fi
commit="$(git -C "$repo" rev-parse --short HEAD)"
cainfo=()
if [ -f "$ca_bundle" ]; then
  cp "$ca_bundle" "$fresh/root/lent-ca.crt"
  cainfo=(CARGO_HTTP_CAINFO=/root/lent-ca.crt)
fi

# The chroot's environment: a login-like PATH with the lent toolchain, a fresh cargo home.
in_root() {
  chroot "$fresh" /usr/bin/env -i HOME=/root TERM=dumb LANG=C.UTF-8 \
    PATH=/opt/rust/bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
    CARGO_HOME=/root/.cargo "${cainfo[@]}" /bin/bash -c "cd /root/ashray && $1"
}

status=0
run_step() { # run_step NAME COMMAND
  local start end rc
  start=$(date +%s)
  if in_root "$2" >"$logdir/$1.log" 2>&1; then rc=0; else rc=$?; fi
  end=$(date +%s)
  if ((rc == 0)); then
    printf '%-16s PASS  (%ds)\n' "$1" $((end - start))
  else
    printf '%-16s FAIL  exit %d (%ds); last lines of %s:\n' "$1" "$rc" $((end - start)) "$logdir/$1.log"
    tail -15 "$logdir/$1.log" | sed 's/^/    /'
    status=1
  fi
}

{
  echo "fresh-check: Debian $(cat "$fresh/etc/debian_version") minbase + git gcc libc6-dev pkg-config," \
    "$("$toolchain/bin/rustc" --version), ashray $commit"
  echo "fresh-check: packages before: $(chroot "$fresh" dpkg-query -W -f='.\n' | wc -l)"
} | tee "$logdir/summary.txt"
run_step render.sh "scripts/render.sh -o /root/render.png && test -s /root/render.png" | tee -a "$logdir/summary.txt"
run_step test.sh "scripts/test.sh" | tee -a "$logdir/summary.txt"
# The test step's closing lines: how many tests ran and passed.
grep -E '^test result:' "$logdir/test.sh.log" | awk '{p+=$4; f+=$6; i+=$8} END {printf "fresh-check: cargo test: %d passed, %d failed, %d ignored in %d binaries\n", p, f, i, NR}' \
  | tee -a "$logdir/summary.txt" || true
grep -h '^setup: installing' "$logdir"/*.log | sed 's/^/fresh-check: /' | tee -a "$logdir/summary.txt" || true
if grep -q FAIL "$logdir/summary.txt"; then status=1; fi
exit "$status"
