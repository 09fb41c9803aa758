#!/usr/bin/env bash
# Many views in one process against one process per view: the same 64 orbit views of
# a real model, rendered by `ashray render --orbit 64` and by 64 `ashray render --views`
# processes (one pose each, taken from the orbit run's transforms.json), timed in one
# run, median of REPEAT after a warm-up (which also fills the pipeline cache, so the
# separate processes do not pay for compiling shaders). Then the peak RSS of one
# process rendering SMALL and LARGE orbit views, to show that memory stays flat.
#
#   scripts/bench-batch.sh [MODEL] [--cpu]
#
# Environment: VIEWS (64), SIZE (128x96), SPP (4), REPEAT (3), SMALL (100), LARGE (10000),
# RSS_SIZE (32x24, the image size of the memory runs), OUT (target/bench-batch), BIN (the
# ashray binary; default target/release/ashray, built if missing).
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
model="${1:-$repo/../shared/assets/gltf/DamagedHelmet/glTF-Binary/DamagedHelmet.glb}"
shift || true
extra=("$@")
views="${VIEWS:-64}"; size="${SIZE:-128x96}"; spp="${SPP:-4}"; repeat="${REPEAT:-3}"
small="${SMALL:-100}"; large="${LARGE:-10000}"; rss_size="${RSS_SIZE:-32x24}"
out="$(realpath -m "${OUT:-$repo/target/bench-batch}")"
bin="${BIN:-$repo/target/release/ashray}"
[ -x "$bin" ] || (cd "$repo" && cargo build --release)
w="${size%x*}"; h="${size#*x}"; rw="${rss_size%x*}"; rh="${rss_size#*x}"
rm -rf "$out"; mkdir -p "$out"
common=(--width "$w" --height "$h" --spp "$spp" "${extra[@]}")

median() { sort -g | awk '{a[NR]=$1} END {print (NR%2) ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2}'; }
now() { date +%s.%N; }

one_run() {  # all views in one process
  rm -rf "$out/one"
  "$bin" render "$model" --orbit "$views" "${common[@]}" -o "$out/one/#.png" \
    --transforms "$out/one/transforms.json" --log "$out/one.jsonl" >/dev/null 2>"$out/one.err"
}
split_run() {  # one process per view
  rm -rf "$out/split"; mkdir -p "$out/split"
  for ((i = 0; i < views; i++)); do
    python3 - "$out/one/transforms.json" "$i" >"$out/split/pose.json" <<'PY'
import json, sys
t = json.load(open(sys.argv[1])); i = int(sys.argv[2])
print(json.dumps({"fl_y": t["fl_y"], "h": t["h"], "w": t["w"],
                  "frames": [{"transform_matrix": t["frames"][i]["transform_matrix"]}]}))
PY
    "$bin" render "$model" --views "$out/split/pose.json" "${common[@]}" \
      -o "$out/split/$i-#.png" >/dev/null 2>>"$out/split.err"
  done
}

echo "model: $model; $views views at ${w}x${h}, $spp spp ${extra[*]:-(Vulkan)}; median of $repeat after a warm-up"
one_run; split_run   # warm-up (and the poses for the split runs)
t_one=(); t_split=()
for ((r = 0; r < repeat; r++)); do
  a=$(now); one_run; b=$(now); t_one+=("$(echo "$b - $a" | bc -l)")
  a=$(now); split_run; b=$(now); t_split+=("$(echo "$b - $a" | bc -l)")
done
m_one=$(printf '%s\n' "${t_one[@]}" | median)
m_split=$(printf '%s\n' "${t_split[@]}" | median)
printf 'one process:    %8.2f s  %7.2f views/s   (runs: %s)\n' "$m_one" "$(echo "$views / $m_one" | bc -l)" "${t_one[*]}"
printf 'one per view:   %8.2f s  %7.2f views/s   (runs: %s)\n' "$m_split" "$(echo "$views / $m_split" | bc -l)" "${t_split[*]}"
printf 'ratio (one process / one per view): %.3f\n' "$(echo "$m_one / $m_split" | bc -l)"

for n in "$small" "$large"; do
  rm -rf "$out/rss"
  /usr/bin/time -f '%M' -o "$out/rss.kb" "$bin" render "$model" --orbit "$n" --width "$rw" --height "$rh" \
    --spp 1 "${extra[@]}" -o "$out/rss/#.png" --log "$out/rss.jsonl" >/dev/null 2>"$out/rss.err"
  printf 'peak RSS, %6d views at %s: %7.1f MB\n' "$n" "$rss_size" "$(echo "$(cat "$out/rss.kb") / 1024" | bc -l)"
done
rm -rf "$out/rss"
