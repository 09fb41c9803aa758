#!/usr/bin/env bash
# Renders a scene (default: the built-in default scene to render.png) after installing
# what is needed (scripts/setup.sh). Arguments go to `ashray render`.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
scripts/setup.sh
exec cargo run --release --quiet -- render "$@"
