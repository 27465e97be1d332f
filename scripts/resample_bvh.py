#!/usr/bin/env python3
"""Resample BVH files to another frame rate (to check mmrl on 60 or 120 fps data).

Usage: resample_bvh.py SOURCE_DIR OUT_DIR FPS

Every .bvh under SOURCE_DIR is written to OUT_DIR (same relative path) at FPS: positions
interpolated linearly, each joint's rotation by slerp of its quaternion, then written back
in the joint's own channel order. Plain Python, no packages. Prints one line per folder.
"""
import math
import os
import sys

AXES = {"X": 0, "Y": 1, "Z": 2}


def axis_quat(axis, degrees):
    h = math.radians(degrees) / 2
    q = [math.cos(h), 0.0, 0.0, 0.0]
    q[1 + axis] = math.sin(h)
    return q


def mul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return [
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ]


def euler_to_quat(order, degrees):
    """BVH channels apply left to right: R = R_order[0] R_order[1] R_order[2]."""
    q = [1.0, 0.0, 0.0, 0.0]
    for axis, d in zip(order, degrees):
        q = mul(q, axis_quat(axis, d))
    return q


def matrix(q):
    w, x, y, z = q
    return [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]


def quat_to_euler(order, q):
    """Angles (degrees) of R = R_i(a) R_j(b) R_k(c) for the distinct axes (i, j, k) = order."""
    i, j, k = order
    s = 1.0 if (j - i) % 3 == 1 else -1.0  # an even permutation of (x, y, z)
    m = matrix(q)
    b = math.asin(max(-1.0, min(1.0, s * m[i][k])))
    a = math.atan2(-s * m[j][k], m[k][k])
    c = math.atan2(-s * m[i][j], m[i][i])
    return [math.degrees(a), math.degrees(b), math.degrees(c)]


def slerp(a, b, t):
    dot = sum(x * y for x, y in zip(a, b))
    if dot < 0:
        b, dot = [-x for x in b], -dot
    if dot > 0.9995:
        q = [x + t * (y - x) for x, y in zip(a, b)]
    else:
        theta = math.acos(dot)
        sa, sb = math.sin((1 - t) * theta), math.sin(t * theta)
        q = [(sa * x + sb * y) / math.sin(theta) for x, y in zip(a, b)]
    n = math.sqrt(sum(x * x for x in q))
    return [x / n for x in q]


def channel_groups(header):
    """Per CHANNELS line: (first column, [(kind, axis) ...])."""
    groups, column = [], 0
    for line in header:
        words = line.split()
        if words and words[0] == "CHANNELS":
            names = words[2 : 2 + int(words[1])]
            groups.append((column, [(n[1:], AXES[n[0].upper()]) for n in names]))
            column += len(names)
    return groups


def resample_frame(groups, a, b, t):
    out = [0.0] * len(a)
    for start, channels in groups:
        rotations = [(c, axis) for c, (kind, axis) in enumerate(channels) if kind == "rotation"]
        for c, (kind, _) in enumerate(channels):
            if kind == "position":
                out[start + c] = a[start + c] + t * (b[start + c] - a[start + c])
        if len(rotations) == 3:
            order = [axis for _, axis in rotations]
            qa = euler_to_quat(order, [a[start + c] for c, _ in rotations])
            qb = euler_to_quat(order, [b[start + c] for c, _ in rotations])
            for (c, _), d in zip(rotations, quat_to_euler(order, slerp(qa, qb, t))):
                out[start + c] = d
        else:
            for c, _ in rotations:
                out[start + c] = a[start + c] + t * (b[start + c] - a[start + c])
    return out


def resample_file(source, target, fps):
    lines = open(source).read().splitlines()
    motion = next(n for n, line in enumerate(lines) if line.strip() == "MOTION")
    header = lines[:motion]
    frame_time = float(lines[motion + 2].split(":")[1])
    frames = [[float(v) for v in line.split()] for line in lines[motion + 3 :] if line.strip()]
    groups = channel_groups(header)
    step = 1.0 / fps
    count = int(round((len(frames) - 1) * frame_time / step + 1e-6)) + 1
    out = []
    for n in range(count):
        x = min(n * step / frame_time, len(frames) - 1)
        lo = min(int(x), len(frames) - 2) if len(frames) > 1 else 0
        hi = min(lo + 1, len(frames) - 1)
        out.append(resample_frame(groups, frames[lo], frames[hi], x - lo))
    os.makedirs(os.path.dirname(target), exist_ok=True)
    with open(target, "w") as f:
        f.write("\n".join(header) + "\nMOTION\n")
        f.write(f"Frames: {len(out)}\nFrame Time: {step:.7f}\n")
        for row in out:
            f.write(" ".join(f"{v:.6f}" for v in row) + "\n")


def self_check():
    for order in ([2, 0, 1], [0, 1, 2], [1, 0, 2], [2, 1, 0]):
        for angles in ([10.0, -40.0, 170.0], [-120.0, 80.0, 33.0]):
            q = euler_to_quat(order, angles)
            back = euler_to_quat(order, quat_to_euler(order, q))
            assert abs(abs(sum(x * y for x, y in zip(q, back))) - 1) < 1e-9, (order, angles)


def main():
    if len(sys.argv) != 4:
        sys.exit("usage: resample_bvh.py SOURCE_DIR OUT_DIR FPS")
    source, out, fps = sys.argv[1], sys.argv[2], float(sys.argv[3])
    self_check()
    files = 0
    for root, _, names in os.walk(source):
        for name in sorted(names):
            if name.lower().endswith(".bvh"):
                path = os.path.join(root, name)
                resample_file(path, os.path.join(out, os.path.relpath(path, source)), fps)
                files += 1
    print(f"{files} files from {source} at {fps:g} fps into {out}")


if __name__ == "__main__":
    main()
