#!/usr/bin/env bash
# tools/batch_bench.sh MTC — throughput of `mtc batch` on one machine (make bench's batch row):
# 6 clips of N (default 20) frames each, cut from franck.mp4 at 6 places, 640x480 Y4M (decoded by
# ffmpeg outside the timing), --upper-body, into a fresh ROOT per run:
#   --jobs 1 --threads 2   one capture at a time, pipelined on 2 threads
#   --jobs 2 --threads 1   two captures at once, 1 thread each
# and, as the baseline a user has today, a shell loop of `mtc capture --threads 2` over the same
# clips (its capture RSS from GNU time; its params.jsonl must equal the batch's). Per run: wall seconds of the whole batch, aggregate frames/s (all frames / wall), CPU
# seconds of the captures (sum of status.json cpu_s: user + system) and frames per CPU-second
# (the per-core rate the README's sizing model uses), the largest peak RSS of one capture
# (status.json max_rss_mb, from wait4), and the peak of the sum of RSS over the batch's process
# tree sampled every 50 ms (what the machine must hold with J captures at once).
# REPS=k repeats each run (compare the best: load only slows a run down).
set -euo pipefail
MTC=$(readlink -f "${1:-build/mtc}"); N=${N:-20}; REPS=${REPS:-1}
cd "$(dirname "$0")/.."
FRANCK=$(bash tools/assets.sh file franck.mp4)
T=$(mktemp -d); trap 'rm -rf "$T"' EXIT
for i in 0 1 2 3 4 5; do
  ffmpeg -loglevel error -nostdin -ss $((5 + 30 * i)) -i "$FRANCK" -frames:v "$N" -vf scale=640:480 -f yuv4mpegpipe \
    -pix_fmt yuv420p "$T/clip$i.y4m"
  echo "$T/clip$i.y4m --upper-body" >> "$T/list"
done
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg), $(nproc) CPUs; 6 clips x $N frames 640x480 --upper-body"
# Peak of the summed RSS (MiB) of PID and all its descendants, sampled until PID exits.
tree_rss_peak() {
  local pid=$1 peak=0 sum
  while kill -0 "$pid" 2>/dev/null; do
    sum=$(ps -e -o pid=,ppid=,rss= | awk -v root="$pid" '
      { parent[$1] = $2; rss[$1] = $3 }
      END { for (p in parent) { q = p; while (q != "" && q != root && q in parent && q != parent[q]) q = parent[q];
                                if (q == root) s += rss[p] } print s + 0 }')
    [ "$sum" -gt "$peak" ] && peak=$sum
    sleep 0.05
  done
  echo $((peak / 1024))
}
row() {  # label wall frames cpu rss peak
  printf '%-34s %7.1f %9.2f %7.1f %10.2f %10.0f MB %11s MB\n' "$1" "$2" "$(echo "$3 / $2" | bc -l)" "$4" \
    "$(echo "$3 / $4" | bc -l)" "$5" "$6"
}
# Sums over ROOT/*/status.json: frames, cpu_s; max of max_rss_mb.
sums() {
  python3 - "$1" <<'EOF'
import glob, json, sys
fr = cpu = rss = 0
for p in glob.glob(sys.argv[1] + "/*/status.json"):
    s = json.load(open(p))
    assert s["state"] == "done", (p, s["state"], s["error"])
    fr += s["frames"]; cpu += s["cpu_s"]; rss = max(rss, s["max_rss_mb"])
print(fr, cpu, rss)
EOF
}
# The fixed cost of one capture process (loading the nets and the body model): from the CPU seconds
# of a capture of one frame (best of 3) and each batch run's total, with cost = a + b * frames per
# capture: b = (cpu - 6 (a + b)) / (frames - 6). The sizing model in README "Batch processing"
# charges a once per input and b per frame.
ffmpeg -loglevel error -nostdin -ss 5 -i "$FRANCK" -frames:v 1 -vf scale=640:480 -f yuv4mpegpipe -pix_fmt yuv420p "$T/one.y4m"
best=
for k in 1 2 3; do
  /usr/bin/time -f '%U %S' -o "$T/one.t" "$MTC" capture "$T/one.y4m" -o "$T/one" --upper-body --quiet --threads 1 --max-people 1 2>/dev/null
  c=$(awk '{print $1 + $2}' "$T/one.t")
  if [ -z "$best" ] || [ "$(echo "$c < $best" | bc -l)" = 1 ]; then best=$c; fi
done
echo "one capture process, 1 frame, --threads 1: $best cpu s (best of 3)"
printf '%-34s %7s %9s %7s %10s %13s %14s\n' "run" "wall s" "frames/s" "cpu s" "frames/cpu-s" "capture RSS" "tree peak RSS"
for ((r = 1; r <= REPS; ++r)); do
  for cfg in "1 2" "2 1"; do
    set -- $cfg
    rm -rf "$T/root"
    t0=$(date +%s.%N)
    "$MTC" batch "$T/list" -o "$T/root" --jobs "$1" --threads "$2" --quiet -- --max-people 1 2> "$T/log" &
    bpid=$!
    peak=$(tree_rss_peak $bpid)
    wait $bpid || { cat "$T/log"; exit 1; }
    wall=$(echo "$(date +%s.%N) - $t0" | bc -l)
    read -r frames cpu rss < <(sums "$T/root")
    row "mtc batch --jobs $1 --threads $2" "$wall" "$frames" "$cpu" "$rss" "$peak"
    # cost = a + b frames per capture: 6 a + b F = cpu, a + b = best -> b = (cpu - 6 best) / (F - 6)
    pf=$(echo "($cpu - 6 * $best) / ($frames - 6)" | bc -l)
    printf '  per frame beyond start-up: %.1f cpu ms = %.2f frames per cpu-second; start-up %.2f cpu s\n' \
      "$(echo "$pf * 1000" | bc -l)" "$(echo "1 / $pf" | bc -l)" "$(echo "$best - $pf" | bc -l)"
  done
  # the baseline: a shell loop, one mtc capture after the other (CPU from bash's times)
  rm -rf "$T/loop"
  t0=$(date +%s.%N)
  (
    for i in 0 1 2 3 4 5; do
      /usr/bin/time -f %M -o "$T/loop$i.rss" "$MTC" capture "$T/clip$i.y4m" -o "$T/loop/$i" --upper-body --quiet --max-people 1 \
        --threads 2 2> "$T/loop$i.log"
    done
    times > "$T/times"
  ) &
  lpid=$!
  peak=$(tree_rss_peak $lpid)
  wait $lpid
  wall=$(echo "$(date +%s.%N) - $t0" | bc -l)
  frames=$(cat "$T"/loop/*/params.jsonl | wc -l)
  # `times` prints the shell's then its children's user/system: "XmY.YYYs XmY.YYYs"
  cpu=$(tail -1 "$T/times" | awk '{ s = 0; for (i = 1; i <= 2; ++i) { split($i, a, "m"); s += a[1] * 60 + a[2] } print s }')
  row "loop: mtc capture --threads 2" "$wall" "$frames" "$cpu" "$(($(sort -n "$T"/loop?.rss | tail -1) / 1024))" "$peak"
  cmp -s "$T/root/$(cd "$T" && "$MTC" batch --name-of clip0.y4m)/params.jsonl" "$T/loop/0/params.jsonl" ||
    { echo "batch and loop outputs differ for clip0" >&2; exit 1; }
done
