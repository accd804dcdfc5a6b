#!/usr/bin/env bash
# The viewer's soak: MINUTES (default 10) of `facefuse view --play --cycle-plans SECS` (a new
# expression every SECS seconds, default 5, and a new method after the six) under a private
# Xvfb, with the viewer's resident memory sampled every 10 seconds.
#
#   cargo build --release && tests/soak/viewer.sh [MINUTES] [SECS]
#
# Prints one line per sample (seconds, RSS in MiB), then the RSS after the first full cycle of
# plans (5 methods × 6 expressions), at half time and at the end, and the growth over the second
# half. The viewer keeps recent plans (up to 256 MiB of images) and trains aam's appearance
# model on its first use, so memory rises during the first cycle (and a little after it, while
# the last plans of the cycle build) by design; after that every plan is a cache hit or replaces
# one, and the figure that matters is the growth over the second half. Exit 1 if the viewer
# exits early.
set -euo pipefail
cd "$(dirname "$0")/../.."
minutes=${1:-10}
every=${2:-5}
bin=${FACEFUSE:-target/release/facefuse}
[ -x "$bin" ] || { echo "no $bin: run cargo build --release first (or set FACEFUSE)" >&2; exit 1; }
command -v Xvfb >/dev/null || { echo "Xvfb is not installed (apt-get install xvfb)" >&2; exit 1; }

fd_file=$(mktemp)
Xvfb -displayfd 3 -screen 0 1400x900x24 -nolisten tcp 3>"$fd_file" 2>/dev/null &
xvfb=$!
for _ in $(seq 50); do [ -s "$fd_file" ] && break; sleep 0.1; done
display=":$(head -n1 "$fd_file")"
rm -f "$fd_file"
runtime=${XDG_RUNTIME_DIR:-$(mktemp -d)}
chmod 700 "$runtime"
DISPLAY=$display XDG_RUNTIME_DIR=$runtime "$bin" view --play --cycle-plans "$every" \
  --window-size 1280x800 >/dev/null 2>&1 &
viewer=$!
trap 'kill $viewer $xvfb 2>/dev/null || true' EXIT

rss_mib() { awk '/^VmRSS:/ { printf "%.1f", $2 / 1024 }' "/proc/$viewer/status"; }
cycle=$((30 * every))
start=$SECONDS
after_cycle=""
half=""
echo "seconds rss_mib"
while [ $((SECONDS - start)) -lt $((minutes * 60)) ]; do
  kill -0 "$viewer" 2>/dev/null || { echo "the viewer exited early" >&2; exit 1; }
  t=$((SECONDS - start))
  rss=$(rss_mib)
  echo "$t $rss"
  if [ -z "$after_cycle" ] && [ "$t" -ge "$cycle" ]; then after_cycle=$rss; fi
  if [ -z "$half" ] && [ "$t" -ge $((minutes * 30)) ]; then half=$rss; fi
  sleep 10
done
end=$(rss_mib)
echo "RSS after the first cycle (${cycle} s): ${after_cycle:-n/a} MiB; at half time: ${half:-n/a} MiB; at the end ($((SECONDS - start)) s): $end MiB"
if [ -n "$half" ]; then
  awk -v a="$half" -v b="$end" 'BEGIN { printf "growth over the second half: %+.1f MiB\n", b - a }'
fi
