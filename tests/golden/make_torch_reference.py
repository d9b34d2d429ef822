#!/usr/bin/python3
"""Build a small language-guided policy in PyTorch, export it in glider's model
format (docs/model-format.md) and record float64 reference outputs.

The fixture lets glider's tests compare compiled code against an independent
implementation (PyTorch) rather than against glider's own interpreter.

Usage: /usr/bin/python3 tests/golden/make_torch_reference.py [OUTDIR]
(default OUTDIR: torch_small/ next to this script). Needs python3-torch and
python3-numpy (Debian's /usr/bin/python3). Output is byte-for-byte deterministic.
"""
import copy
import json
import os
import struct
import sys

import numpy as np
import torch
from torch import nn

GENERATOR = "tests/golden/make_torch_reference.py"
SEED = 1234
VOCAB = ["<unk>", "go", "to", "the", "red", "blue", "green", "door", "open", "use"]
INSTRUCTIONS = ["go to the red door", "open the blue door",
                "use the green door", "go to the blue door"]
ACTIONS = ["left", "right", "forward", "pickup", "done"]
H, W, C = 12, 16, 3
# glider stores the scale as f32; use exactly that value everywhere so torch and
# glider see the same network input.
SCALE = float(np.float32(1 / 255))
N_IMAGES = 3


class Policy(nn.Module):
    def __init__(self):
        super().__init__()
        self.embed = nn.Embedding(len(VOCAB), 8)
        self.gru = nn.GRU(8, 6, num_layers=1, batch_first=True)
        self.conv1 = nn.Conv2d(3, 4, 3, stride=2, padding=1)   # 12x16 -> 6x8
        self.pool1 = nn.MaxPool2d(2, 2)                          # 6x8 -> 3x4
        self.conv2 = nn.Conv2d(4, 5, (2, 3))                     # 3x4 -> 2x2
        self.fc1 = nn.Linear(5 * 2 * 2 + 6, 16)
        self.actor = nn.Linear(16, len(ACTIONS))
        self.critic = nn.Linear(16, 1)

    def forward(self, image_u8, tokens):
        """image_u8: [H, W, C] uint8 tensor; tokens: [T] int64. Returns (h, logits, value)."""
        x = image_u8.to(self.fc1.weight.dtype) * SCALE
        x = x.permute(2, 0, 1).unsqueeze(0)                      # HWC -> NCHW
        x = torch.relu(self.conv1(x))
        x = torch.relu(self.conv2(self.pool1(x)))
        _, h = self.gru(self.embed(tokens).unsqueeze(0))         # h0 = 0
        h = h[0, 0]
        z = torch.relu(self.fc1(torch.cat([x.flatten(), h])))
        return h, self.actor(z), self.critic(z)


def tokenize(text):
    return [VOCAB.index(w) for w in text.lower().split()]


def glider_tensors(model):
    """Weights under glider's names and layouts (all float32)."""
    t = {k: v.detach().float().numpy() for k, v in model.state_dict().items()}
    # torch flattens the 5x2x2 conv2 output as CHW, glider as HWC: reorder fc1's
    # image columns so column (h*W + w)*C + c reads what torch's c*H*W + h*W + w did.
    fc1 = t["fc1.weight"]
    img = fc1[:, :20].reshape(16, 5, 2, 2).transpose(0, 2, 3, 1).reshape(16, 20)
    out = {
        "embed.weight": t["embed.weight"],
        "gru.w_ih": t["gru.weight_ih_l0"], "gru.w_hh": t["gru.weight_hh_l0"],
        "gru.b_ih": t["gru.bias_ih_l0"], "gru.b_hh": t["gru.bias_hh_l0"],
        "fc1.weight": np.concatenate([img, fc1[:, 20:]], axis=1), "fc1.bias": t["fc1.bias"],
    }
    for conv in ("conv1", "conv2"):  # [Cout,Cin,Kh,Kw] -> [Cout,Kh,Kw,Cin]
        out[conv + ".weight"] = t[conv + ".weight"].transpose(0, 2, 3, 1)
        out[conv + ".bias"] = t[conv + ".bias"]
    for head in ("actor", "critic"):
        out[head + ".weight"], out[head + ".bias"] = t[head + ".weight"], t[head + ".bias"]
    return {k: np.ascontiguousarray(v, dtype="<f4") for k, v in out.items()}


def write_safetensors(path, tensors):
    header, blobs, offset = {"__metadata__": {"generator": GENERATOR}}, [], 0
    for name in sorted(tensors):
        data = tensors[name].tobytes()
        header[name] = {"dtype": "F32", "shape": list(tensors[name].shape),
                        "data_offsets": [offset, offset + len(data)]}
        blobs.append(data)
        offset += len(data)
    raw = json.dumps(header, separators=(",", ":")).encode()
    raw += b" " * (-len(raw) % 8)   # keeps the data 8-byte aligned
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(raw)) + raw + b"".join(blobs))


def read_safetensors(path):
    with open(path, "rb") as f:
        blob = f.read()
    (n,) = struct.unpack("<Q", blob[:8])
    header, data = json.loads(blob[8:8 + n]), blob[8 + n:]
    header.pop("__metadata__", None)
    out = {}
    for name, info in header.items():
        assert info["dtype"] == "F32", name
        b, e = info["data_offsets"]
        out[name] = np.frombuffer(data[b:e], dtype="<f4").reshape(info["shape"])
    return out


def dumps(obj, indent=0):
    """JSON with short containers and number lists on one line, for diffable fixtures."""
    flat = json.dumps(obj, allow_nan=False)   # floats via repr(): full precision
    scalars = isinstance(obj, list) and all(not isinstance(v, (list, dict)) for v in obj)
    if not isinstance(obj, (list, dict)) or scalars or len(flat) + indent <= 100:
        return flat
    pad, inner = " " * indent, " " * (indent + 2)
    if isinstance(obj, dict):
        items = [inner + json.dumps(k) + ": " + dumps(v, indent + 2) for k, v in obj.items()]
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    return "[\n" + ",\n".join(inner + dumps(v, indent + 2) for v in obj) + "\n" + pad + "]"


def model_json():
    def node(name, op, inputs, **attrs):
        return dict(name=name, op=op, inputs=inputs, **({"attrs": attrs} if attrs else {}))
    return {
        "format": "glider-model", "version": 1, "name": "torch-small",
        "weights": "model.safetensors",
        "inputs": [
            {"name": "image", "kind": "image", "dtype": "u8", "shape": [H, W, C], "scale": SCALE},
            {"name": "tokens", "kind": "tokens", "dtype": "i32", "shape": [-1]},
        ],
        "vocabulary": VOCAB, "instructions": INSTRUCTIONS, "actions": ACTIONS,
        "nodes": [
            node("embed", "embedding", ["tokens", "embed.weight"]),
            node("gru", "gru", ["embed", "gru.w_ih", "gru.w_hh", "gru.b_ih", "gru.b_hh"]),
            node("conv1", "conv2d", ["image", "conv1.weight", "conv1.bias"],
                 stride=[2, 2], pad=[1, 1, 1, 1]),
            node("relu1", "relu", ["conv1"]),
            node("pool1", "maxpool2d", ["relu1"], kernel=[2, 2], stride=[2, 2]),
            node("conv2", "conv2d", ["pool1", "conv2.weight", "conv2.bias"],
                 stride=[1, 1], pad=[0, 0, 0, 0]),
            node("relu2", "relu", ["conv2"]),
            node("flat", "flatten", ["relu2"]),
            node("cat", "concat", ["flat", "gru"]),
            node("fc1", "dense", ["cat", "fc1.weight", "fc1.bias"]),
            node("relu3", "relu", ["fc1"]),
            node("logits", "dense", ["relu3", "actor.weight", "actor.bias"]),
            node("value", "dense", ["relu3", "critic.weight", "critic.bias"]),
        ],
        "outputs": [{"name": "logits", "role": "action_logits"},
                    {"name": "value", "role": "value"}],
    }


def window_reduce(x, kh, kw, stride, pad, fill, step):
    """Slide a kh x kw window over HWC x; step(acc, slice, i, j) folds each tap in."""
    top, left, bottom, right = pad
    x = np.pad(x, ((top, bottom), (left, right), (0, 0)), constant_values=fill)
    ho, wo = (x.shape[0] - kh) // stride[0] + 1, (x.shape[1] - kw) // stride[1] + 1
    acc = None
    for i in range(kh):
        for j in range(kw):
            tap = x[i:i + stride[0] * ho:stride[0], j:j + stride[1] * wo:stride[1], :]
            acc = step(acc, tap, i, j)
    return acc


def numpy_forward(graph, weights, image_u8, tokens):
    """Interpret model.json in glider's HWC layout, float64, independent of torch."""
    sig = lambda v: 1 / (1 + np.exp(-v))
    env = {k: v.astype(np.float64) for k, v in weights.items()}
    env["image"] = image_u8.astype(np.float64) * graph["inputs"][0]["scale"]
    env["tokens"] = np.array(tokens)
    for n in graph["nodes"]:
        a, attrs, op = [env[i] for i in n["inputs"]], n.get("attrs", {}), n["op"]
        if op == "embedding":
            y = a[1][a[0]]
        elif op == "gru":
            w_ih, w_hh, b_ih, b_hh = a[1:]
            h = np.zeros(w_hh.shape[1])
            for x in a[0]:
                gi, gh = np.split(w_ih @ x + b_ih, 3), np.split(w_hh @ h + b_hh, 3)
                r, z = sig(gi[0] + gh[0]), sig(gi[1] + gh[1])
                h = (1 - z) * np.tanh(gi[2] + r * gh[2]) + z * h
            y = h
        elif op == "conv2d":
            w = a[1]
            y = window_reduce(a[0], w.shape[1], w.shape[2], attrs.get("stride", [1, 1]),
                              attrs.get("pad", [0] * 4), 0.0,
                              lambda acc, t, i, j: (0 if acc is None else acc) + t @ w[:, i, j, :].T)
            y = y + a[2]
        elif op == "maxpool2d":
            k = attrs["kernel"]
            y = window_reduce(a[0], k[0], k[1], attrs.get("stride", k), attrs.get("pad", [0] * 4),
                              -np.inf, lambda acc, t, i, j: t if acc is None else np.maximum(acc, t))
        elif op == "relu":
            y = np.maximum(a[0], 0)
        elif op == "flatten":
            y = a[0].reshape(-1)
        elif op == "concat":
            y = np.concatenate(a)
        elif op == "dense":
            y = a[1] @ a[0] + a[2]
        else:
            raise ValueError("unsupported op " + op)
        env[n["name"]] = y
    return env


def main():
    outdir = sys.argv[1] if len(sys.argv) > 1 else os.path.join(
        os.path.dirname(os.path.abspath(__file__)), "torch_small")
    os.makedirs(outdir, exist_ok=True)
    torch.manual_seed(SEED)
    np.random.seed(SEED)
    torch.use_deterministic_algorithms(True)

    model = Policy()
    with torch.no_grad():
        # default bias init is small for wide layers; make biases matter in the test
        for name, p in model.named_parameters():
            if "bias" in name:
                p.add_(torch.empty_like(p).uniform_(-0.1, 0.1))
    images = np.random.randint(0, 256, size=(N_IMAGES, H, W, C), dtype=np.uint8)

    graph = model_json()
    with open(os.path.join(outdir, "model.json"), "w") as f:
        f.write(dumps(graph) + "\n")
    write_safetensors(os.path.join(outdir, "model.safetensors"), glider_tensors(model))

    # float32 weights widen exactly, so the reference is the stored model in float64
    ref_model = copy.deepcopy(model).double().eval()
    weights = read_safetensors(os.path.join(outdir, "model.safetensors"))
    cases, worst = [], 0.0
    with torch.no_grad():
        for i, img in enumerate(images):
            for k, text in enumerate(INSTRUCTIONS):
                ids = tokenize(text)
                h, logits, value = (t.numpy() for t in ref_model(
                    torch.from_numpy(img), torch.tensor(ids, dtype=torch.long)))
                env = numpy_forward(graph, weights, img, ids)
                for got, want in ((env["gru"], h), (env["logits"], logits), (env["value"], value)):
                    assert got.shape == want.shape, (got.shape, want.shape)
                    worst = max(worst, float(np.max(np.abs(got - want))))
                cases.append({"instruction": text, "instruction_id": k, "image_index": i,
                              "gru_hidden": h.tolist(), "logits": logits.tolist(),
                              "value": value.tolist()})
    assert worst <= 1e-9, "numpy HWC forward disagrees with torch by %g" % worst

    reference = {
        "format": "glider-golden", "version": 1, "generator": GENERATOR,
        "torch_version": torch.__version__,
        "regenerate": "/usr/bin/python3 " + GENERATOR,
        "images": [img.reshape(-1).tolist() for img in images],
        "cases": cases,
    }
    with open(os.path.join(outdir, "reference.json"), "w") as f:
        f.write(dumps(reference) + "\n")
    print("wrote %s: %d tensors, %d cases; numpy HWC vs torch max |diff| = %.3g (<= 1e-9)"
          % (outdir, len(weights), len(cases), worst))


if __name__ == "__main__":
    main()
