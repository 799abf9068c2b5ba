# tools/people_eval/score_detections.py DET.txt TRUTH.txt INPUT... — the tables of detections.sh (see there).
# DET lines: `det FILE METHOD SCORE XMIN YMIN XMAX YMAX` (image px); TRUTH lines: `truth FILE BODY
# XMIN YMIN XMAX YMAX HEIGHT VIS` (people_eval --write).
import collections
import sys

dets = collections.defaultdict(list)   # (file, method) -> [(score, box)]
methods, files = [], []
for line in open(sys.argv[1]):
    f = line.split()
    if not f or f[0] != 'det':
        continue
    key = (f[1], f[2])
    if f[2] not in methods:
        methods.append(f[2])
    if f[1] not in files:
        files.append(f[1])
    dets[key].append((float(f[3]), [float(v) for v in f[4:8]]))
truth = collections.defaultdict(list)  # file -> [(box, height, vis)], the frames given to the detectors
inputs = set(sys.argv[3:])
for line in open(sys.argv[2]):
    f = line.split()
    if f[1] not in inputs:
        continue
    truth[f[1]].append(([float(v) for v in f[3:7]], float(f[7]), float(f[8])))

THRESH = (0.2, 0.3)


def count(file, m, t):
    return sum(1 for s, _ in dets[(file, m)] if s >= t)


print('detections per input (score >= %s / >= %s):' % THRESH)
print('%-22s' % 'input' + ''.join('%16s' % m for m in methods))
for file in files:
    if file in truth:
        continue
    print('%-22s' % file + ''.join('%16s' % ('%d / %d' % tuple(count(file, m, t) for t in THRESH)) for m in methods))


def match(file, m, t):
    """Greedy matching of the detections to the truth boxes; returns (matched truth indices, n dets)."""
    ds = [b for s, b in dets[(file, m)] if s >= t]
    pairs = []
    for i, d in enumerate(ds):
        cx, cy, h = 0.5 * (d[0] + d[2]), 0.5 * (d[1] + d[3]), d[3] - d[1]
        for k, (b, _, _) in enumerate(truth[file]):
            th = b[3] - b[1]
            if b[0] <= cx <= b[2] and b[1] <= cy <= b[3] and 0.5 * th <= h <= 2.5 * th:
                bx, by = 0.5 * (b[0] + b[2]), 0.5 * (b[1] + b[3])
                pairs.append(((cx - bx) ** 2 + (cy - by) ** 2, i, k))
    pairs.sort()
    used_d, used_t = set(), {}
    for _, i, k in pairs:
        if i not in used_d and k not in used_t:
            used_d.add(i)
            used_t[k] = i
    return used_t, len(ds)


print('synthetic scenes (%d frames with truth): bodies >= 100 px tall and >= half visible' % len(truth))
print('%-8s %-14s %6s %24s %24s %16s' % ('score', 'method', 'bodies', 'recall', 'precision (all dets)', 'smallest found'))
for t in THRESH:
    for m in methods:
        elig = found = ndet = good = 0
        smallest = None
        for file in truth:
            used, n = match(file, m, t)
            ndet += n
            good += len(used)
            for k, (b, h, v) in enumerate(truth[file]):
                if k in used and (smallest is None or h < smallest):
                    smallest = h
                if h >= 100 and v >= 0.5:
                    elig += 1
                    found += k in used
        print('%-8.1f %-14s %6d %24s %24s %16s' % (t, m, elig, '%.3f (%d/%d)' % (found / max(1, elig), found, elig),
                                                   '%.3f (%d/%d)' % (good / max(1, ndet), good, ndet),
                                                   '%.0f px' % smallest if smallest else '-'))
