#!/usr/bin/env bash
# Whole-process comparison: `omokage say` against Debian's `open_jtalk` on the same text and
# the same voice (Mei), both writing a WAV, warm caches; then the synthesis real-time factor.
#
#   bench/say.sh            (installs open-jtalk and hyperfine with apt-get for this only)
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v open_jtalk >/dev/null || ! command -v hyperfine >/dev/null; then
  apt-get update
  apt-get install -y open-jtalk open-jtalk-mecab-naist-jdic hyperfine
fi

cargo build --release -p omokage
bin=target/release/omokage
"$bin" fetch --voice mei
cache=${OMOKAGE_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/omokage}
voice=$(find "$cache/voices/mei" -name 'mei_normal.htsvoice' | head -1)
dic=/var/lib/mecab/dic/open-jtalk/naist-jdic

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
text="東京駅から新幹線に乗って、京都と大阪を回り、夜には神戸でおいしいものを食べる予定ですが、天気が悪ければ、予定を変えるかもしれません。"
printf '%s\n' "$text" > "$work/text.txt"

"$bin" -q say -f "$work/text.txt" -o "$work/omokage.wav"
open_jtalk -x "$dic" -m "$voice" -ow "$work/open_jtalk.wav" "$work/text.txt"

hyperfine --warmup 2 --runs 15 -N \
  -n omokage "$bin -q say -f $work/text.txt -o $work/omokage.wav" \
  -n open_jtalk "open_jtalk -x $dic -m $voice -ow $work/open_jtalk.wav $work/text.txt"

cargo bench -p omokage --bench synth
