#!/usr/bin/env bash
# Idempotent setup for building, running and testing ashray on Debian 12 and Ubuntu
# 22.04 / 24.04 with Rust installed. Quiet when nothing is missing.
#
# Installs (only what is missing):
#   - ca-certificates (cargo fetches crates over HTTPS)
#   - a C compiler (gcc, libc6-dev) if there is none: rustc links through `cc`
#   - the C++ standard library for that compiler (libstdc++-N-dev, N = gcc's major
#     version): the shader compiler is C++ and is linked statically into the build
#     script. The version is read off the installed gcc rather than guessed from the
#     release, since the library must match the compiler that links it:
#       Debian 12 -> gcc 12 -> libstdc++-12-dev
#       Ubuntu 22.04 -> gcc 11 -> libstdc++-11-dev
#       Ubuntu 24.04 -> gcc 13 -> libstdc++-13-dev
#   - the Vulkan loader (libvulkan1) and Mesa's CPU Vulkan driver lavapipe (mesa-vulkan-drivers)
#   - the Khronos validation layer (vulkan-validationlayers; the tests turn it on)
#   - vulkan-tools (vulkaninfo, for diagnosing the Vulkan install)
#   - fonts-dejavu-core (the font of the plots `ashray converge` draws)
#   - the shader toolchain's static libraries (libshaderc-dev, glslang-dev, spirv-tools)
# and then merges those static archives into one `libshaderc_combined.a` under
# target/shaderc/, which .cargo/config.toml points the `shaderc` crate at
# (SHADERC_LIB_DIR). Debian's own libshaderc.so.1 is broken (unresolved glslang
# symbols) and its libshaderc_combined.a holds only shaderc itself, hence the merge.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

installed() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "install ok installed"; }

sudo_cmd=()
if [ "$(id -u)" -ne 0 ]; then
  command -v sudo >/dev/null || { echo "setup: not root and no sudo: run this script as root" >&2; exit 1; }
  sudo_cmd=(sudo)
fi
updated=0
apt_install() {
  echo "setup: installing $*" >&2
  if ((updated == 0)); then
    "${sudo_cmd[@]}" apt-get update -qq
    updated=1
  fi
  if ! DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -qq \
      --no-install-recommends "$@" >/tmp/ashray-setup-apt.log 2>&1; then
    cat /tmp/ashray-setup-apt.log >&2
    echo "setup: apt-get install $* failed (log above)" >&2
    exit 1
  fi
}

# 1. A C compiler first: the C++ library's package name depends on its version.
if ! command -v cc >/dev/null || ! command -v gcc >/dev/null; then
  apt_install gcc libc6-dev
fi

# 2. Everything else that is missing, in one apt-get call.
pkgs=(ca-certificates libvulkan1 mesa-vulkan-drivers vulkan-validationlayers vulkan-tools
      fonts-dejavu-core libshaderc-dev glslang-dev spirv-tools)
# The linker finds libstdc++ through the compiler driver; `-print-file-name` answers
# with a full path when it is there and with the bare name when it is not.
if [[ "$(cc -print-file-name=libstdc++.so)" != /* ]]; then
  gcc_major="$(gcc -dumpversion | cut -d. -f1)"
  pkgs+=("libstdc++-${gcc_major}-dev")
fi
missing=()
for p in "${pkgs[@]}"; do
  installed "$p" || missing+=("$p")
done
if ((${#missing[@]})); then
  apt_install "${missing[@]}"
fi
if [[ "$(cc -print-file-name=libstdc++.so)" != /* ]]; then
  echo "setup: the C++ standard library is still not found by 'cc' ($(cc --version | head -1))" >&2
  exit 1
fi

# 3. One static archive holding shaderc, glslang and SPIRV-Tools.
out="$root/target/shaderc"
merged="$out/libshaderc_combined.a"
if [ ! -f "$merged" ]; then
  mkdir -p "$out"
  # Where the packages put their archives (the multiarch folder on both distributions).
  mapfile -t archives < <(dpkg-query -L libshaderc-dev glslang-dev spirv-tools | grep '\.a$')
  find_archive() {
    local a
    for a in "${archives[@]}"; do [ "$(basename "$a")" = "$1" ] && { echo "$a"; return 0; }; done
    return 1
  }
  # glslang 14 (Ubuntu 24.04) dropped the OGLCompiler and HLSL stub libraries; older
  # releases ship them and glslang needs them there.
  required=(libshaderc_combined.a libglslang.a libMachineIndependent.a libGenericCodeGen.a
            libOSDependent.a libSPIRV.a libSPIRV-Tools-opt.a libSPIRV-Tools.a
            libglslang-default-resource-limits.a)
  optional=(libOGLCompiler.a libHLSL.a)
  script="CREATE $merged.tmp"$'\n'
  for a in "${required[@]}"; do
    path="$(find_archive "$a")" || { echo "setup: $a not found in libshaderc-dev, glslang-dev or spirv-tools" >&2; exit 1; }
    script+="ADDLIB $path"$'\n'
  done
  for a in "${optional[@]}"; do
    if path="$(find_archive "$a")"; then script+="ADDLIB $path"$'\n'; fi
  done
  script+=$'SAVE\nEND\n'
  ar -M <<<"$script"
  mv "$merged.tmp" "$merged"
  echo "setup: merged shader toolchain archive at $merged" >&2
fi
