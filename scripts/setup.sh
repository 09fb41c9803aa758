#!/usr/bin/env bash
# Idempotent setup for building, running and testing ashray on Debian 12 / Ubuntu.
#
# Installs (only what is missing):
#   - the Vulkan loader (libvulkan1) and Mesa's CPU Vulkan driver lavapipe (mesa-vulkan-drivers)
#   - the Khronos validation layer (vulkan-validationlayers; the tests turn it on)
#   - vulkan-tools (vulkaninfo, for diagnosing the Vulkan install)
#   - the shader toolchain's static libraries (libshaderc-dev, glslang-dev, spirv-tools)
# and then merges those static archives into one `libshaderc_combined.a` under
# target/shaderc/, which .cargo/config.toml points the `shaderc` crate at
# (SHADERC_LIB_DIR). Debian's own libshaderc.so.1 is broken (unresolved glslang
# symbols) and its libshaderc_combined.a holds only shaderc itself, hence the merge.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

pkgs=(libvulkan1 mesa-vulkan-drivers vulkan-validationlayers vulkan-tools fonts-dejavu-core
      libshaderc-dev glslang-dev spirv-tools)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}" >&2
  sudo_cmd=""
  if [ "$(id -u)" -ne 0 ]; then sudo_cmd="sudo"; fi
  $sudo_cmd apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo_cmd apt-get install -y -qq --no-install-recommends "${missing[@]}" >&2
fi

libdir="$(dpkg-query -L libshaderc-dev | grep '/libshaderc_combined.a$' | xargs dirname)"
out="$root/target/shaderc"
merged="$out/libshaderc_combined.a"
if [ ! -f "$merged" ]; then
  mkdir -p "$out"
  parts=(libshaderc_combined.a libglslang.a libMachineIndependent.a libGenericCodeGen.a
         libOGLCompiler.a libOSDependent.a libSPIRV.a libSPIRV-Tools-opt.a libSPIRV-Tools.a
         libglslang-default-resource-limits.a libHLSL.a)
  script="CREATE $merged.tmp"$'\n'
  for a in "${parts[@]}"; do
    [ -f "$libdir/$a" ] || { echo "setup: $libdir/$a not found" >&2; exit 1; }
    script+="ADDLIB $libdir/$a"$'\n'
  done
  script+=$'SAVE\nEND\n'
  ar -M <<<"$script"
  mv "$merged.tmp" "$merged"
  echo "setup: merged shader toolchain archive at $merged" >&2
fi
