#!/usr/bin/env bash
# The whole test suite: installs what it needs (scripts/setup.sh), then runs every unit,
# GPU-vs-CPU (Vulkan on lavapipe, validation layer on), layout and CLI test.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
scripts/setup.sh
exec cargo test --release "$@"
