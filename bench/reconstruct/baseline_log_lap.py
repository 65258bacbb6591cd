#!/usr/bin/env python3
"""LoG + LAP baseline for the scene bench: what a user would write with Debian's scikit-image and
SciPy. Detection: skimage.feature.blob_log over scales (radius = sqrt(2) sigma); linking: per frame
pair scipy.optimize.linear_sum_assignment on the distance between the last position of each
active track and the detections, gated at max_link_px; a track survives max_gap frames missed.

Usage: baseline_log_lap.py SCENE_DIR   (reads SCENE_DIR/frames.txt: one PNG name per line;
writes SCENE_DIR/baseline_detections.csv (frame,x,y,r), baseline_tracks.csv (id,frame,x,y) and
baseline_time.txt (CPU seconds of detection, of linking, frames))."""
import os
import sys
import time

import numpy as np
from scipy.optimize import linear_sum_assignment
from skimage import io
from skimage.feature import blob_log

MAX_LINK_PX = 25.0
MAX_GAP = 3


def main(scene_dir: str) -> int:
    with open(os.path.join(scene_dir, "frames.txt")) as f:
        names = [ln.strip() for ln in f if ln.strip()]
    with open(os.path.join(scene_dir, "baseline_params.txt")) as f:
        params = dict(ln.split() for ln in f if ln.strip())
    min_sigma, max_sigma = float(params["min_sigma"]), float(params["max_sigma"])
    threshold = float(params["threshold"])
    dets = []
    # Steady state: one untimed frame first (imports, caches), as the C++ side does.
    if names:
        blob_log(io.imread(os.path.join(scene_dir, names[0])).astype(np.float64) / 255.0,
                 min_sigma=min_sigma, max_sigma=max_sigma, num_sigma=10, threshold=threshold,
                 overlap=0.5)
    t0 = time.process_time()
    for k, name in enumerate(names):
        img = io.imread(os.path.join(scene_dir, name)).astype(np.float64) / 255.0
        img -= np.median(img)
        blobs = blob_log(img, min_sigma=min_sigma, max_sigma=max_sigma, num_sigma=10,
                         threshold=threshold, overlap=0.5)
        dets.append([(b[1], b[0], b[2] * np.sqrt(2)) for b in blobs])  # x, y, r
    t_det = time.process_time() - t0
    t0 = time.process_time()
    tracks = []  # [id, [(frame, x, y)], last_frame]
    active = []
    for k, d in enumerate(dets):
        active = [t for t in active if k - t[2] <= MAX_GAP + 1]
        used = set()
        if active and d:
            last = np.array([[t[1][-1][1], t[1][-1][2]] for t in active])
            cur = np.array([[x, y] for x, y, _ in d])
            cost = np.linalg.norm(last[:, None, :] - cur[None, :, :], axis=2)
            big = 1e6
            cost[cost > MAX_LINK_PX] = big
            rows, cols = linear_sum_assignment(cost)
            for r, c in zip(rows, cols):
                if cost[r, c] < big:
                    active[r][1].append((k, d[c][0], d[c][1]))
                    active[r][2] = k
                    used.add(c)
        for c, (x, y, _) in enumerate(d):
            if c not in used:
                t = [len(tracks), [(k, x, y)], k]
                tracks.append(t)
                active.append(t)
    t_link = time.process_time() - t0
    with open(os.path.join(scene_dir, "baseline_detections.csv"), "w") as f:
        for k, d in enumerate(dets):
            for x, y, r in d:
                f.write(f"{k},{x:.4f},{y:.4f},{r:.3f}\n")
    with open(os.path.join(scene_dir, "baseline_tracks.csv"), "w") as f:
        for t in tracks:
            if len(t[1]) < 2:
                continue
            for k, x, y in t[1]:
                f.write(f"{t[0]},{k},{x:.4f},{y:.4f}\n")
    with open(os.path.join(scene_dir, "baseline_time.txt"), "w") as f:
        f.write(f"{t_det} {t_link} {len(names)}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
