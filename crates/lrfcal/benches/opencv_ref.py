#!/usr/bin/env python3
"""OpenCV reference timings for the lrfcal front-end (not part of the test suite).

Usage: taskset -c 0 python3 crates/lrfcal/benches/opencv_ref.py [--classic] /work/shared/data/SET [...]

`--classic` skips the SB detector (seconds per image): `examples/detect_real.rs -- opencv` runs
it that way, interleaved with our own detector, to measure the speed ratio side by side.

Per set: CPU time per image (process time, one thread: cv2.setNumThreads(1)), decode included,
of (a) findChessboardCorners(ADAPTIVE_THRESH | NORMALIZE_IMAGE) + cornerSubPix(11x11, 30 it,
eps 0.01) on the gray image ("classic"), and (b) findChessboardCornersSB(NORMALIZE_IMAGE |
EXHAUSTIVE | ACCURACY) ("SB"), and the boards each finds. Board size from board.toml (cols x
rows inner corners).
"""
import glob
import os
import sys
import time

import cv2

cv2.setNumThreads(1)


def board_size(path):
    cols = rows = None
    for line in open(os.path.join(path, "board.toml")):
        k, _, v = line.partition("=")
        k = k.strip()
        if k == "cols":
            cols = int(v.split("#")[0])
        elif k == "rows":
            rows = int(v.split("#")[0])
    return cols, rows


def images(path):
    out = []
    for ext in ("png", "jpg", "jpeg", "bmp"):
        out += glob.glob(os.path.join(path, "images", "*." + ext))
    return sorted(out)


def timed(files, reps, find):
    """CPU ms per image of imread(GRAYSCALE) + find(gray) over `reps` passes, and the boards
    found in the first pass (`find` returns whether it found the board)."""
    found = 0
    t0 = time.process_time()
    for r in range(reps):
        for f in files:
            ok = find(cv2.imread(f, cv2.IMREAD_GRAYSCALE))
            if ok and r == 0:
                found += 1
    return (time.process_time() - t0) * 1e3 / (reps * len(files)), found


def classic(files, size, reps):
    def find(g):
        ok, c = cv2.findChessboardCorners(
            g, size, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
        )
        if ok:
            cv2.cornerSubPix(
                g, c, (11, 11), (-1, -1),
                (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.01),
            )
        return ok

    return timed(files, reps, find)


def sb(files, size, reps):
    def find(g):
        ok, _ = cv2.findChessboardCornersSB(
            g, size,
            flags=cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY,
        )
        return ok

    return timed(files, reps, find)


def main():
    reps = int(os.environ.get("REPS", "3"))
    args = sys.argv[1:]
    only_classic = "--classic" in args
    args = [a for a in args if a != "--classic"]
    print(f"OpenCV {cv2.__version__}, threads {cv2.getNumThreads()}, reps {reps}")
    for path in args:
        files = images(path)
        size = board_size(path)
        tc, fc = classic(files, size, reps)
        line = (f"{os.path.basename(path.rstrip('/'))}: {len(files)} images {size}: "
                f"classic {tc:.2f} ms/image {fc} boards")
        if not only_classic:
            ts, fs = sb(files, size, 1)
            line += f"; SB {ts:.2f} ms/image {fs} boards"
        print(line, flush=True)


if __name__ == "__main__":
    main()
