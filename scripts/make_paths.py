#!/usr/bin/env python3
"""Writes the fixed test paths of data/paths/ (run from the repository root).

Each file holds one shape at walking speed (1.3 m/s) and at running speed (3.0 m/s); all.json
holds them all. Points are (x, z) in metres from the character's start; `mmrl eval --paths`
and `mmrl play --paths` start the character at a path's first point, facing along it.
"""
import json
import math
import random


def figure8():
    # A lemniscate of Gerono 8 m across and 4 m deep: it crosses itself at the start.
    return [(4 * math.sin(t), 2 * math.sin(2 * t))
            for t in (2 * math.pi * k / 240 for k in range(241))]


def square():
    return [(0, 0), (0, 6), (6, 6), (6, 0), (0, 0)]


def zigzag():
    # Six 4 m legs, turning 120 degrees one way, then the other.
    points, heading, at = [(0.0, 0.0)], 0.0, (0.0, 0.0)
    for k in range(6):
        at = (at[0] + 4 * math.sin(heading), at[1] + 4 * math.cos(heading))
        points.append(at)
        heading += math.radians(120 if k % 2 == 0 else -120)
    return points


def circle():
    # Radius 5 m, once round, from the start heading +z and turning towards +x.
    return [(5 - 5 * math.cos(a), 5 * math.sin(a))
            for a in (2 * math.pi * k / 180 for k in range(181))]


def trail(seed=7):
    # A seeded random trail of straights and arcs, about 30 m, within 15 m of the start.
    rng = random.Random(seed)
    points, heading, at, length = [(0.0, 0.0)], 0.0, (0.0, 0.0), 0.0
    while length < 30:
        if rng.random() < 0.5:
            steps, turn = rng.randint(10, 40), 0.0
        else:
            radius = rng.uniform(2, 6)
            angle = rng.uniform(0.5, 2.5) * rng.choice([-1, 1])
            steps = max(1, int(abs(angle) * radius / 0.2))
            turn = angle / steps
        for _ in range(steps):
            heading += turn
            at = (at[0] + 0.2 * math.sin(heading), at[1] + 0.2 * math.cos(heading))
            points.append(at)
            length += 0.2
    if max(max(abs(x), abs(z)) for x, z in points) > 15:
        return trail(seed + 1)
    return points


SHAPES = {"figure8": figure8, "square": square, "zigzag": zigzag, "circle": circle, "trail": trail}

everything = []
for name, make in SHAPES.items():
    points = [[round(x, 3), round(z, 3)] for x, z in make()]
    entries = [{"name": f"{name} walk", "speed": 1.3, "points": points},
               {"name": f"{name} run", "speed": 3.0, "points": points}]
    everything += entries
    with open(f"data/paths/{name}.json", "w") as f:
        json.dump(entries, f)
        f.write("\n")
with open("data/paths/all.json", "w") as f:
    json.dump(everything, f)
    f.write("\n")
