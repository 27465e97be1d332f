#!/usr/bin/env python3
"""Independent check of BVH files written by mmrl, with the `bvh` package (PyPI).

Usage: check_bvh.py EXPECTED.json
EXPECTED.json: {"files": [{"path": ..., "frames": N, "joints": [names], "frame_time": s,
                 "positions": {"FRAME": [[x, y, z] per joint]}}]}
Reads every file with the `bvh` package, checks frame count, frame time and joint names,
and recomputes world joint positions with its own forward kinematics (channels applied left
to right, degrees). Prints one line per file; exits 1 on any mismatch.
"""
import json
import math
import sys

from bvh import Bvh


def axis_matrix(axis, degrees):
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    if axis == "X":
        return [[1, 0, 0], [0, c, -s], [0, s, c]]
    if axis == "Y":
        return [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    return [[c, -s, 0], [s, c, 0], [0, 0, 1]]


def mat_mul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def mat_vec(a, v):
    return [sum(a[i][k] * v[k] for k in range(3)) for i in range(3)]


def world_positions(mocap, names, frame):
    rot, pos = {}, {}
    for name in names:
        offset = list(mocap.joint_offset(name))
        channels = mocap.joint_channels(name)
        values = mocap.frame_joint_channels(frame, name, channels)
        local = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
        translation = offset
        for ch, v in zip(channels, values):
            if ch.endswith("position"):
                translation = list(translation)
                translation["XYZ".index(ch[0])] = v
            else:
                local = mat_mul(local, axis_matrix(ch[0], v))
        parent = mocap.joint_parent(name)
        if parent is None:
            rot[name], pos[name] = local, translation
        else:
            p = parent.name
            rot[name] = mat_mul(rot[p], local)
            pos[name] = [a + b for a, b in zip(pos[p], mat_vec(rot[p], translation))]
    return [pos[n] for n in names]


def main():
    expected = json.load(open(sys.argv[1]))
    bad = 0
    for entry in expected["files"]:
        with open(entry["path"]) as f:
            mocap = Bvh(f.read())
        names = mocap.get_joints_names()
        problems = []
        if mocap.nframes != entry["frames"]:
            problems.append(f"frames {mocap.nframes} != {entry['frames']}")
        if abs(mocap.frame_time - entry["frame_time"]) > 1e-6:
            problems.append(f"frame time {mocap.frame_time} != {entry['frame_time']}")
        if names != entry["joints"]:
            problems.append("joint names differ")
        worst = 0.0
        for frame, positions in entry.get("positions", {}).items():
            ours = world_positions(mocap, names, int(frame))
            for a, b in zip(ours, positions):
                worst = max(worst, max(abs(x - y) for x, y in zip(a, b)))
        if worst > 1e-3:
            problems.append(f"world positions differ by {worst}")
        status = "ok" if not problems else "MISMATCH " + "; ".join(problems)
        print(f"{entry['path']}: {mocap.nframes} frames, {len(names)} joints, max position error {worst:.2e}: {status}")
        bad += bool(problems)
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
