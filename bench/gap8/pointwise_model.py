#!/usr/bin/python3
"""Writes a benchmark model around one 16x16x256 -> 256 pointwise convolution (the shape
issue 25 rates the GAP8 kernels on), with random weights:

  image u8[16,16,256] -> conv 1x1 256->256 + ReLU -> conv 4x4 stride 4 256->8 + ReLU
  -> flatten -> concat(GRU of the instruction) -> dense 16 + ReLU -> logits (4 actions)

  bench/gap8/pointwise_model.py OUT_DIR

The language branch (embedding, GRU, vocabulary, instructions) is taken from
models/zoo/gotodoor-7x7-t128 so that the model is a complete glider policy."""
import json
import os
import struct
import sys

import numpy as np


def read_safetensors(path):
    data = open(path, "rb").read()
    n = struct.unpack("<Q", data[:8])[0]
    header = json.loads(data[8:8 + n])
    out = {}
    for name, meta in header.items():
        if name == "__metadata__":
            continue
        a, b = meta["data_offsets"]
        assert meta["dtype"] == "F32", f"{path}: {name} is {meta['dtype']}, expected F32"
        out[name] = np.frombuffer(data[8 + n + a:8 + n + b], dtype="<f4").reshape(meta["shape"])
    return out


def write_safetensors(path, tensors):
    header, blobs, off = {}, [], 0
    for name, t in tensors.items():
        b = np.ascontiguousarray(t, dtype="<f4").tobytes()
        header[name] = {"dtype": "F32", "shape": list(t.shape), "data_offsets": [off, off + len(b)]}
        blobs.append(b)
        off += len(b)
    h = json.dumps(header).encode()
    h += b" " * ((8 - len(h) % 8) % 8)
    tmp = path + ".tmp"
    with open(tmp, "wb") as f:
        f.write(struct.pack("<Q", len(h)) + h + b"".join(blobs))
    os.replace(tmp, path)


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    src = os.path.join(os.path.dirname(os.path.abspath(__file__)), "../../models/zoo/gotodoor-7x7-t128")
    base = json.load(open(os.path.join(src, "model.json")))
    w = read_safetensors(os.path.join(src, "model.safetensors"))
    rng = np.random.default_rng(25)
    hidden = w["gru.w_hh"].shape[1]

    def he(shape, fan_in):
        return (rng.standard_normal(shape) * np.sqrt(2.0 / fan_in)).astype(np.float32)

    t = {k: w[k] for k in ("embed.weight", "gru.w_ih", "gru.w_hh", "gru.b_ih", "gru.b_hh")}
    t["pw.weight"], t["pw.bias"] = he((256, 1, 1, 256), 256), np.zeros(256, np.float32)
    t["down.weight"], t["down.bias"] = he((8, 4, 4, 256), 4096), np.zeros(8, np.float32)
    t["fc1.weight"], t["fc1.bias"] = he((16, 128 + hidden), 128 + hidden), np.zeros(16, np.float32)
    t["logits.weight"], t["logits.bias"] = he((4, 16), 16), np.zeros(4, np.float32)
    nodes = [n for n in base["nodes"] if n["name"] in ("embed", "gru")] + [
        {"attrs": {"pad": [0, 0, 0, 0], "stride": [1, 1]}, "inputs": ["image", "pw.weight", "pw.bias"], "name": "pw",
         "op": "conv2d"},
        {"inputs": ["pw"], "name": "pw_relu", "op": "relu"},
        {"attrs": {"pad": [0, 0, 0, 0], "stride": [4, 4]}, "inputs": ["pw_relu", "down.weight", "down.bias"],
         "name": "down", "op": "conv2d"},
        {"inputs": ["down"], "name": "down_relu", "op": "relu"},
        {"inputs": ["down_relu"], "name": "flatten", "op": "flatten"},
        {"inputs": ["flatten", "gru"], "name": "concat", "op": "concat"},
        {"inputs": ["concat", "fc1.weight", "fc1.bias"], "name": "fc1", "op": "dense"},
        {"inputs": ["fc1"], "name": "fc1_relu", "op": "relu"},
        {"inputs": ["fc1_relu", "logits.weight", "logits.bias"], "name": "logits", "op": "dense"},
    ]
    model = dict(base)
    model.update({"name": "pointwise-16x16x256", "nodes": nodes, "actions": ["a", "b", "c", "d"],
                  "outputs": [{"name": "logits", "role": "action_logits"}], "weights": "model.safetensors"})
    model["inputs"] = [dict(base["inputs"][0], shape=[16, 16, 256]), base["inputs"][1]]
    write_safetensors(os.path.join(out, "model.safetensors"), t)
    tmp = os.path.join(out, "model.json.tmp")
    with open(tmp, "w") as f:
        json.dump(model, f, indent=1)
    os.replace(tmp, os.path.join(out, "model.json"))
    print(f"wrote {out}/model.json")


if __name__ == "__main__":
    main()
