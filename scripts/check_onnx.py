#!/usr/bin/env python3
"""Checks a bundle's policy.onnx with the ONNX checker and ONNX Runtime against its golden
pairs: `python3 scripts/check_onnx.py BUNDLE` prints one JSON line, exits 1 on a mismatch."""
import json
import struct
import sys

import numpy as np
import onnx
import onnxruntime


def read_safetensors(path):
    """The tensors of a safetensors file as numpy arrays (8-byte header length, JSON, data)."""
    with open(path, "rb") as f:
        data = f.read()
    (n,) = struct.unpack("<Q", data[:8])
    header = json.loads(data[8 : 8 + n])
    header.pop("__metadata__", None)
    types = {"F32": np.float32, "U8": np.uint8, "I32": np.int32}
    out = {}
    for name, t in header.items():
        begin, end = t["data_offsets"]
        raw = data[8 + n + begin : 8 + n + end]
        out[name] = np.frombuffer(raw, dtype=types[t["dtype"]]).reshape(t["shape"])
    return out


def main(bundle):
    model = onnx.load(f"{bundle}/policy.onnx")
    onnx.checker.check_model(model, full_check=True)
    opsets = {o.domain: o.version for o in model.opset_import}
    used = {i for node in model.graph.node for i in node.input}
    unused = [t.name for t in model.graph.initializer if t.name not in used]
    golden = read_safetensors(f"{bundle}/golden.safetensors")
    session = onnxruntime.InferenceSession(
        f"{bundle}/policy.onnx", providers=["CPUExecutionProvider"]
    )
    got = session.run(["action"], {"obs": golden["observations"]})[0]
    error = np.abs(got - golden["actions"]).max(axis=1)
    ties = golden["near_tie"].astype(bool)
    report = {
        "opset": opsets.get("", None),
        "inputs": [i.name for i in model.graph.input],
        "outputs": [o.name for o in model.graph.output],
        "unused_initializers": unused,
        "metadata": sorted(p.key for p in model.metadata_props),
        "pairs": int(len(error)),
        "near_ties": int(ties.sum()),
        "max_error": float(error[~ties].max()),
        "mismatched_near_ties": int((error[ties] > 1e-5).sum()),
        "onnxruntime": onnxruntime.__version__,
    }
    print(json.dumps(report))
    ok = report["max_error"] <= 1e-5 and not unused and report["opset"] == 15
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main(sys.argv[1])
