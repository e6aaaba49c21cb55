#!/usr/bin/python3
"""Dynamic-feature classification (features.csv and masks/ from `wayfinder slam --debug-dir`)
against the simulator's person masks (masks/<stamp>.png, person id per pixel, 0 = background).
Usage: crowd_eval.py DATASET DEBUG_DIR [PER_FRAME_CSV]
  -> prints 'precision P recall R tp fp fn tn frames F pixP P pixR R kept_on_people K':
     precision/recall of the per-feature flags (every person pixel counts as dynamic), of the
     dynamic mask per pixel, and the share of the features left to SLAM that lie on people
     (with extraction off the mask, features are no longer extracted on the mask, so the
     pixel figures and kept_on_people are the ones that describe the filter).
  PER_FRAME_CSV (optional) gets one row per frame: frame index, time, features, on people
  (truth), flagged, tp, fp, fn, mask pixels, person pixels, mask pixels on people."""
import csv, os, sys
import numpy as np
import matplotlib.image as mpimg

ds, dbg = sys.argv[1], sys.argv[2]
stamps = []
with open(os.path.join(ds, "rgb.txt")) as f:
    for line in f:
        if line.startswith("#") or not line.strip():
            continue
        t, path = line.split()[:2]
        stamps.append((float(t), os.path.splitext(os.path.basename(path))[0]))
times = np.array([s[0] for s in stamps])
rows, frame_of = {}, {}
with open(os.path.join(dbg, "features.csv")) as f:
    for r in csv.DictReader(f):
        t = float(r["t"])
        rows.setdefault(t, []).append((float(r["x"]), float(r["y"]), int(r["dynamic"])))
        frame_of[t] = int(r["frame"])


def load(path):
    m = mpimg.imread(path)
    return m[..., 0] if m.ndim == 3 else m


tp = fp = fn = tn = 0
ptp = pfp = pfn = 0
frames = 0
per_frame = []
for t, feats in rows.items():
    i = int(np.argmin(np.abs(times - t)))
    if abs(times[i] - t) > 0.005:
        continue
    mp = os.path.join(ds, "masks", stamps[i][1] + ".png")
    if not os.path.exists(mp):
        continue
    m = load(mp) > 0
    frames += 1
    f_tp, f_fp, f_fn = tp, fp, fn
    for x, y, d in feats:
        xi = min(max(int(round(x)), 0), m.shape[1] - 1)
        yi = min(max(int(round(y)), 0), m.shape[0] - 1)
        g = m[yi, xi]
        tp += g and d
        fp += (not g) and d
        fn += g and not d
        tn += (not g) and not d
    dm_path = os.path.join(dbg, "masks", "%06d.png" % frame_of[t])
    dm = load(dm_path) > 0 if os.path.exists(dm_path) else np.zeros_like(m)
    both = int((dm & m).sum())
    ptp += both
    pfp += int(dm.sum()) - both
    pfn += int(m.sum()) - both
    per_frame.append((i, t, len(feats), (tp - f_tp) + (fn - f_fn), (tp - f_tp) + (fp - f_fp),
                      tp - f_tp, fp - f_fp, fn - f_fn, int(dm.sum()), int(m.sum()), both))
if len(sys.argv) > 3:
    with open(sys.argv[3], "w") as o:
        o.write("frame,t,features,on_people,flagged,tp,fp,fn,mask_px,person_px,mask_on_person_px\n")
        for r in sorted(per_frame):
            o.write("%d,%.6f,%d,%d,%d,%d,%d,%d,%d,%d,%d\n" % r)
nan = float("nan")
p = tp / (tp + fp) if tp + fp else nan
r = tp / (tp + fn) if tp + fn else nan
pp = ptp / (ptp + pfp) if ptp + pfp else nan
pr = ptp / (ptp + pfn) if ptp + pfn else nan
kept = fn / (fn + tn) if fn + tn else nan
print(f"precision {p:.3f} recall {r:.3f} tp {tp} fp {fp} fn {fn} tn {tn} frames {frames} "
      f"pixP {pp:.3f} pixR {pr:.3f} kept_on_people {kept:.3f}")
