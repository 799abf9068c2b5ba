#!/usr/bin/env bash
# tools/people_eval/bench_people.sh MTC — `mtc capture --max-people N` on a street video:
# N_FRAMES (default 60) frames of vtest.avi (Debian opencv-doc, 768x576 10 fps pedestrians)
# scaled to 640x480 by ffmpeg into a Y4M file (decoded outside the timing), for N in PEOPLE
# (default "1 2 3 5") on THREADS (default "2 1"). Each row: wall fps, thread CPU per frame
# (the caller's, + the front thread's when pipelined on 2 threads, capture/pipeline.h), the
# critical-path fps estimate (sum of max(caller, front thread) CPU: the rate with a free core per
# thread), the process's CPU per frame (user + system, start-up included: every thread, pool
# workers too), mean and most people fitted per frame, and the peak RSS of the process (GNU time).
# mtc capture makes a person's slot when a detection needs it (capture/people.h lazy_slots), so
# the RSS follows the most people followed at once, not N.
# EXTRA: more `mtc capture` arguments for every run (e.g. EXTRA=--texture).
# On a shared, loaded machine the wall figures are low and noisy; CPU and RSS carry over.
set -euo pipefail
MTC=${1:-build/mtc}; NF=${N_FRAMES:-60}; PEOPLE=${PEOPLE:-1 2 3 5}; THREADS=${THREADS:-2 1}; EXTRA=${EXTRA:-}
cd "$(dirname "$0")/../.."
V=$(bash tools/assets.sh file vtest.avi)
T=$(mktemp -d); trap 'rm -rf "$T"' EXIT
ffmpeg -loglevel error -nostdin -i "$V" -frames:v "$NF" -vf scale=640:480 -f yuv4mpegpipe -pix_fmt yuv420p "$T/in.y4m"
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg), $(nproc) CPUs; $NF frames of vtest.avi at 640x480${EXTRA:+; $EXTRA}"
printf '%-8s %-8s %8s %12s %10s %14s %10s %9s %12s\n' threads max_ppl wall_fps cpu_ms/fr crit_fps proc_cpu_ms/fr people/fr most_ppl peak_rss_MB
for t in $THREADS; do
  for n in $PEOPLE; do
    /usr/bin/time -f 'RSS_KB %M CPU_S %U %S' "$MTC" capture "$T/in.y4m" -o "$T/out" --quiet --threads "$t" --max-people "$n" $EXTRA \
      > "$T/log" 2>&1 || { cat "$T/log"; exit 1; }
    fps=$(sed -n 's/.* (\([0-9.]*\) fps).*/\1/p' "$T/log" | head -1)
    rss=$(awk '/^RSS_KB/ {printf "%.1f", $2 / 1024}' "$T/log")
    pcpu=$(awk -v n="$NF" '/^RSS_KB/ {printf "%.1f", 1000 * ($4 + $5) / n}' "$T/log")
    if [ "$n" = 1 ]; then
      cpu=$(sed -n 's/.*caller (stage 3, outputs) \([0-9.]*\), front thread (reading, stages 1-2) \([0-9.]*\).*/\1+\2/p; s/^  thread cpu ms per frame: \([0-9.]*\) = .*/\1/p' "$T/log" | head -1)
      nf=$(sed -n 's/^mtc capture: \([0-9]*\) frames, \([0-9]*\) with a person.*/\2 \1/p' "$T/log" | head -1)
      ppl=$(echo "$nf" | awk '{printf "%.2f", $1 / $2}'); most=1
    else
      cpu=$(sed -n 's/.*caller (stage 3, outputs) \([0-9.]*\), front thread (reading, detection, stages 1-2) \([0-9.]*\).*/\1+\2/p; s/^  thread cpu ms per frame: \([0-9.]*\) = .*/\1/p' "$T/log" | head -1)
      ppl=$(sed -n 's/.*person-frames fitted (mean \([0-9.]*\), most \([0-9]*\).*/\1/p' "$T/log" | head -1)
      most=$(sed -n 's/.*person-frames fitted (mean \([0-9.]*\), most \([0-9]*\).*/\2/p' "$T/log" | head -1)
    fi
    crit=$(sed -n 's/.*critical path sum max(caller, front) [0-9.]* ms = \([0-9.]*\) fps.*/\1/p; s/^  thread cpu ms per frame: [0-9.]* = \([0-9.]*\) fps.*/\1/p' "$T/log" | head -1)
    printf '%-8s %-8s %8s %12s %10s %14s %10s %9s %12s\n' "$t" "$n" "$fps" "$cpu" "${crit:--}" "$pcpu" "$ppl" "$most" "$rss"
    rm -rf "$T/out"
  done
done
