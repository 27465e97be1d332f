#!/usr/bin/env python3
"""Plays a goal bundle through the C library twice, to the same goals: once with the
library's own policy (mmrl_step), once as an engine that runs policy.onnx itself would
(mmrl_observe -> ONNX Runtime -> mmrl_step_with_action), and prints one JSON line: how far
apart the two roots ever were, and the goals each reached.

    python3 scripts/onnx_loop.py LIBRARY.so BUNDLE
"""
import ctypes
import json
import sys

import numpy as np
import onnxruntime


class State(ctypes.Structure):
    _fields_ = [
        ("time_s", ctypes.c_double),
        ("root_x", ctypes.c_float),
        ("root_z", ctypes.c_float),
        ("heading", ctypes.c_float),
        ("has_goal", ctypes.c_int32),
        ("goal_x", ctypes.c_float),
        ("goal_z", ctypes.c_float),
        ("goals_reached", ctypes.c_uint64),
        ("collisions", ctypes.c_uint64),
        ("database_frame", ctypes.c_int64),
    ]


GOALS = [(3.0, 4.0), (-5.0, 2.0), (6.0, -6.0), (0.0, 0.0)]
STEPS = 150  # 30 s of 0.2 s control steps


def play(lib, bundle, policy):
    error = ctypes.create_string_buffer(512)
    c = lib.mmrl_create(bundle.encode(), error, 512)
    if not c:
        sys.exit(f"mmrl_create: {error.value.decode()}")
    n, a = lib.mmrl_observation_size(c), lib.mmrl_action_size(c)
    obs = (ctypes.c_float * n)()
    state = State()
    goals, roots = iter(GOALS), []
    for _ in range(STEPS):
        lib.mmrl_get_state(c, ctypes.byref(state))
        if not state.has_goal:
            goal = next(goals, None)
            if goal is not None:
                lib.mmrl_set_goal(c, goal[0], goal[1])
        if policy is None:
            ok = lib.mmrl_step(c, 0.2)
        else:
            lib.mmrl_observe(c, obs, n)
            x = np.frombuffer(obs, dtype=np.float32).reshape(1, n)
            action = policy.run(["action"], {"obs": x})[0].astype(np.float32).ravel()
            ok = lib.mmrl_step_with_action(c, action.ctypes.data_as(ctypes.POINTER(ctypes.c_float)), a)
        if ok != 0:
            sys.exit(f"step: {lib.mmrl_last_error(c).decode()}")
        lib.mmrl_get_state(c, ctypes.byref(state))
        roots.append((state.root_x, state.root_z))
    reached = state.goals_reached
    lib.mmrl_destroy(c)
    return np.array(roots), reached


def main(library, bundle):
    lib = ctypes.CDLL(library)
    lib.mmrl_create.restype = ctypes.c_void_p
    lib.mmrl_create.argtypes = [ctypes.c_char_p, ctypes.c_char_p, ctypes.c_size_t]
    for name in ["mmrl_observation_size", "mmrl_action_size"]:
        getattr(lib, name).restype = ctypes.c_size_t
        getattr(lib, name).argtypes = [ctypes.c_void_p]
    lib.mmrl_last_error.restype = ctypes.c_char_p
    lib.mmrl_last_error.argtypes = [ctypes.c_void_p]
    lib.mmrl_destroy.argtypes = [ctypes.c_void_p]
    floats = ctypes.POINTER(ctypes.c_float)
    handle, f32, size = ctypes.c_void_p, ctypes.c_float, ctypes.c_size_t
    lib.mmrl_set_goal.argtypes = [handle, f32, f32]
    lib.mmrl_step.argtypes = [handle, f32]
    lib.mmrl_get_state.argtypes = [handle, ctypes.POINTER(State)]
    lib.mmrl_observe.argtypes = [handle, floats, size]
    lib.mmrl_step_with_action.argtypes = [handle, floats, size]
    session = onnxruntime.InferenceSession(f"{bundle}/policy.onnx", providers=["CPUExecutionProvider"])
    own, own_reached = play(lib, bundle, None)
    engine, engine_reached = play(lib, bundle, session)
    apart = float(np.sqrt(((own - engine) ** 2).sum(axis=1)).max())
    print(json.dumps({"max_apart_m": apart, "reached": [int(own_reached), int(engine_reached)]}))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
