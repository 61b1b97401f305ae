#!/usr/bin/env bash
# The whole `omokage say -o out.mp4` process (about 10 s of speech, bust framing, 25 fps) at
# 640x640 and at 1280x720, warm caches, and how many times faster than real time it is.
#
#   bench/video.sh                 (installs hyperfine with apt-get for this only)
#   OLD=/path/to/omokage bench/video.sh
#                                  the same, and another build run right after (the machine's
#                                  speed drifts from hour to hour: compare builds this way)
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v hyperfine >/dev/null; then
  apt-get update
  apt-get install -y hyperfine
fi

cargo build --release -p omokage
bin=target/release/omokage
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
text="今日はとても良い天気ですね。明日は雨が降るそうなので、傘を持って出かけましょう。駅の近くに新しい本屋ができました。"
printf '%s\n' "$text" > "$work/text.txt"

# first run: fetches what is missing and keeps the head's occlusion bake
"$bin" say -f "$work/text.txt" -o "$work/out.mp4"
speech=$("$bin" -q say -f "$work/text.txt" -o "$work/out.wav" --timings "$work/out.lab" >/dev/null;
  awk 'END { printf "%.3f", $2 / 1e7 }' "$work/out.lab")
echo "speech: $speech s"

for size in 640 1280x720; do
  commands=(-n "say $size" "$bin -q say -f $work/text.txt --size $size -o $work/new.mp4")
  if [ -n "${OLD:-}" ]; then
    commands+=(-n "old say $size" "$OLD -q say -f $work/text.txt --size $size -o $work/old.mp4")
  fi
  hyperfine --warmup 1 --runs 10 -N --export-json "$work/$size.json" "${commands[@]}"
  python3 - "$work/$size.json" "$speech" <<'EOF'
import json, sys
runs = json.load(open(sys.argv[1]))["results"]
speech = float(sys.argv[2])
for r in runs:
    print(f"{r['command']}: median {r['median']:.2f} s, {speech / r['median']:.1f}x faster than real time")
EOF
done
