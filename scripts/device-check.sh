#!/usr/bin/env bash
# One prepared check of a machine with a real GPU: which Vulkan devices there are, whether
# the GPU's images agree with the CPU reference (the tests' metric), the stability report,
# and the benchmark at 1920x1080 — validation and synchronisation validation on for the
# correctness steps. Everything lands in one output folder.
#
# Two halves, because the GPU machine may have no network and no Rust toolchain:
#
#   scripts/device-check.sh --prepare
#       here (a machine with the toolchain and Debian's archive): builds the release
#       binary and fills .device-kit/ (ignored by git) with the Vulkan loader and the
#       Khronos validation layer as Debian packages (unpacked there, nothing installed)
#       and the scenes the check renders (sample glTF models and benchmark meshes from
#       ../shared/assets). Prints how big the kit is.
#
#   scripts/device-check.sh OUTDIR
#       on the GPU machine, in a copy of the repository that carries .device-kit/ and
#       target/release/ashray: runs every step with a time limit (in all well under ten
#       minutes on a GPU) and writes OUTDIR/summary.md plus each step's log and JSON.
#       Exit status 0 when every step passed.
#
# Environment: DEVICE_CHECK_BENCH_SIZE (default 1920x1080) is the bench's image size,
# smaller for a dry run on lavapipe. DEVICE_CHECK_DEVICE picks the device for the correctness steps (default:
# the first device whose name contains "nvidia", else ashray's default choice; give e.g.
# `llvmpipe` for a dry run on lavapipe). ASHRAY_BIN overrides the binary.
set -uo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
kit="$repo/.device-kit"

# The scenes besides the built-in ones: sample models (textures, alpha, instancing-free
# PBR) for the verify step, and the benchmark meshes for the bench step.
samples=(gltf/DamagedHelmet/glTF-Binary/DamagedHelmet.glb gltf/Duck/glTF-Binary/Duck.glb
         gltf/MetalRoughSpheresNoTextures/glTF-Binary/MetalRoughSpheresNoTextures.glb
         gltf/CesiumMilkTruck/glTF-Binary/CesiumMilkTruck.glb)
meshes=(bench/bunny/bunny.glb bench/dragon-100k/dragon-100k.glb
        bench/buddha-100k/buddha-100k.glb bench/conference/conference.glb)

prepare() {
  set -e
  cd "$repo"
  scripts/setup.sh
  cargo build --release --quiet
  rm -rf "$kit"
  mkdir -p "$kit/assets" "$kit/root"
  # Debian's loader and layer, unpacked (not installed): both depend only on libc and
  # libstdc++, which any distribution with an NVIDIA driver has.
  local debs
  debs="$(mktemp -d)"
  (cd "$debs" && apt-get download -qq -o APT::Sandbox::User=root libvulkan1 vulkan-validationlayers)
  for d in "$debs"/*.deb; do dpkg-deb -x "$d" "$kit/root"; done
  rm -rf "$debs" "$kit/root/usr/share/doc" "$kit/root/usr/share/lintian"
  local shared="$repo/../shared/assets"
  [ -d "$shared" ] || { echo "device-check: $shared not found (the sample models)" >&2; exit 1; }
  for f in "${samples[@]}" "${meshes[@]}"; do
    cp "$shared/$f" "$kit/assets/"
  done
  strip -o "$kit/ashray" target/release/ashray
  echo "device-check: kit ready, $(du -sh "$kit" | cut -f1) in .device-kit/ (ignored by git)."
  echo "device-check: on the GPU machine, carry .device-kit and run:"
  echo "    scripts/device-check.sh /tmp/dc; tar -C /tmp -czf \$OUT/device-check.tgz dc; cp /tmp/dc/summary.md \$OUT/"
}

if [ "${1:-}" = "--prepare" ]; then
  prepare
  exit
fi
[ $# -eq 1 ] || { sed -n '2,28p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 2; }
out="$(realpath -m "$1")"
mkdir -p "$out"
bin="${ASHRAY_BIN:-}"
if [ -z "$bin" ]; then
  for b in "$kit/ashray" "$repo/target/release/ashray"; do
    [ -x "$b" ] && { bin="$b"; break; }
  done
fi
[ -n "$bin" ] || { echo "device-check: no ashray binary: run --prepare first (or set ASHRAY_BIN)" >&2; exit 1; }
summary="$out/summary.md"
: >"$summary"
say() { echo "$*" | tee -a "$summary"; }

# The Vulkan loader: the system's if there is one, else the carried one. The layer
# comes from the kit (or the system when there is no kit), found through VK_LAYER_PATH
# in a copy of its manifest that names the library by its absolute path.
if [ -d "$kit/root" ]; then
  libdir="$kit/root/usr/lib/x86_64-linux-gnu"
  if ! ldconfig -p | grep -q 'libvulkan.so.1 '; then
    export LD_LIBRARY_PATH="$libdir${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
    loader="carried ($(basename "$(readlink -f "$libdir/libvulkan.so.1")"))"
  else
    loader="system"
  fi
  layers="$out/layers"
  mkdir -p "$layers"
  sed "s#\"library_path\": \"[^\"]*\"#\"library_path\": \"$libdir/libVkLayer_khronos_validation.so\"#" \
    "$kit/root/usr/share/vulkan/explicit_layer.d/VkLayer_khronos_validation.json" \
    >"$layers/VkLayer_khronos_validation.json"
  export VK_LAYER_PATH="$layers"
  loader+="; validation layer carried"
else
  loader="system (no .device-kit)"
fi
# Some containers mount NVIDIA's driver without registering its Vulkan manifest.
nv_icd=/usr/local/nvidia/share/vulkan/icd.d/nvidia_icd.json
if [ -z "${VK_DRIVER_FILES:-}" ] && [ -f "$nv_icd" ] && ! ls /usr/share/vulkan/icd.d/nvidia* /etc/vulkan/icd.d/nvidia* >/dev/null 2>&1; then
  export VK_DRIVER_FILES="$nv_icd"
fi
# Fresh pipeline caches: the first-frame figures then mean what they say.
export XDG_CACHE_HOME="$out/cache"

say "# ashray device check"
say ""
say "- date: $(date -u +%FT%TZ); host: $(uname -srm); $(nproc) CPU cores"
say "- ashray: $("$bin" --version) ($(git -C "$repo" rev-parse --short HEAD 2>/dev/null || echo 'no git'))"
say "- Vulkan loader: $loader; VK_DRIVER_FILES=${VK_DRIVER_FILES:-unset}"
command -v nvidia-smi >/dev/null && say "- nvidia-smi: $(nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader 2>&1 | head -1)"
say ""

failed=()
# step NAME LIMIT_S COMMAND...: runs one step under a time limit, logging to NAME.log.
step() {
  local name="$1" limit="$2"
  shift 2
  local start=$SECONDS rc=0
  timeout --kill-after=10 "$limit" "$@" >"$out/$name.log" 2>&1 || rc=$?
  local took=$((SECONDS - start))
  if ((rc == 0)); then
    say "- **$name**: pass (${took} s)"
  else
    [ "$rc" -eq 124 ] && say "- **$name**: TIMED OUT after ${limit} s" || say "- **$name**: FAIL, exit $rc (${took} s)"
    failed+=("$name")
  fi
  return "$rc"
}

step devices 30 "$bin" devices --json
cp "$out/devices.log" "$out/devices.json"
"$bin" devices >"$out/devices.txt" 2>&1
sed 's/^/    /' "$out/devices.txt" >>"$summary"

dev="${DEVICE_CHECK_DEVICE:-}"
if [ -z "$dev" ] && grep -qi nvidia "$out/devices.txt"; then dev=nvidia; fi
dev_args=()
[ -n "$dev" ] && dev_args=(--device "$dev")
say ""
say "Correctness steps on: ${dev:-the default device}, validation layer with synchronisation validation."
say ""

builtins="$("$bin" scenes | sed -n 's/^builtin:\([^ ]*\).*/\1/p' | paste -sd,)"
samples_csv="$(printf '%s,' "$kit"/assets/{DamagedHelmet,Duck,MetalRoughSpheresNoTextures,CesiumMilkTruck}.glb)"
# Validation and synchronisation validation for the correctness steps.
export ASHRAY_SYNC_VALIDATION=1
step verify 120 "$bin" verify "${dev_args[@]}" --validate --scenes "$builtins,${samples_csv%,}" \
  --width 320 --height 240 --spp 4 --out "$out/verify" --json "$out/verify.json"
grep -E 'agrees|DISAGREES|non-finite' "$out/verify.log" | sed 's/^/    /' >>"$summary"
step render 30 "$bin" render builtin:cornell "${dev_args[@]}" --validate --width 640 --height 480 \
  --spp 16 -o "$out/cornell.png"
step stability 150 "$bin" stability "${dev_args[@]}" --validate --out "$out/stability"
grep -E 'out of bounds' "$out/stability.log" | sed 's/^/    /' >>"$summary"
unset ASHRAY_SYNC_VALIDATION

# Speed: no validation; every device; the built-in suite plus the benchmark meshes.
meshes_csv="$(printf '%s,' "$kit"/assets/{bunny,dragon-100k,buddha-100k,conference}.glb)"
size="${DEVICE_CHECK_BENCH_SIZE:-1920x1080}"
step bench 210 "$bin" bench --device all --width "${size%x*}" --height "${size#*x}" --runs 5 --warmup 1 \
  --scenes "$builtins,${meshes_csv%,}" \
  --json "$out/bench.json" --markdown "$out/bench.md"
if [ -f "$out/bench.md" ]; then
  say ""
  cat "$out/bench.md" >>"$summary"
fi
# The GPU path traverses the binary BVH by default (on lavapipe the wide one is no
# faster); on a real GPU, measure the wide layout on the same meshes too.
step bench-wide 120 "$bin" bench --device all --width "${size%x*}" --height "${size#*x}" --runs 5 \
  --warmup 1 --bvh wide --no-cpu --no-scaling --scenes "${meshes_csv%,}" \
  --markdown "$out/bench-wide.md"
if [ -f "$out/bench-wide.md" ]; then
  say ""
  say "With --bvh wide:"
  cat "$out/bench-wide.md" >>"$summary"
fi
# Traversal alone: the view rays of the benchmark meshes (a camera ray per pixel, then a
# shadow ray per hit) on the GPU path and the CPU reference, both layouts, in primary and
# shadow rays per second, with a check that every path found the same hits.
step bench-rays 120 "$bin" bench "${dev_args[@]}" --view-rays --width "${size%x*}" \
  --height "${size#*x}" --runs 5 --warmup 1 --scenes "${meshes_csv%,}" \
  --markdown "$out/bench-rays.md"
if [ -f "$out/bench-rays.md" ]; then
  say ""
  cat "$out/bench-rays.md" >>"$summary"
fi
# CPU devices read the nodes and primitives through texel views, GPUs through storage
# buffers (render::workarounds::texel_fetch); measure the texel views on the GPU too.
step bench-texel 60 env ASHRAY_TEXEL_FETCH=1 "$bin" bench "${dev_args[@]}" --width "${size%x*}" \
  --height "${size#*x}" --runs 3 --warmup 1 --no-cpu --no-scaling \
  --scenes "$kit/assets/bunny.glb,$kit/assets/conference.glb" --markdown "$out/bench-texel.md"
if [ -f "$out/bench-texel.md" ]; then
  say ""
  say "With ASHRAY_TEXEL_FETCH=1 (binary BVH):"
  cat "$out/bench-texel.md" >>"$summary"
fi
say ""
if ((${#failed[@]})); then
  say "FAILED: ${failed[*]} (logs in $out)"
  exit 1
fi
say "all steps passed"
