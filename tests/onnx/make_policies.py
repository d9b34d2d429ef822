#!/usr/bin/python3
"""Generate small ONNX test fixtures: language-guided policies exported from PyTorch.

Each fixture is a policy forward(image, tokens) -> (logits, value):
  text branch : Embedding(V, E) over tokens (int64 [1, T]) -> GRU(E, Ht, batch_first)
                -> last hidden state h_n[-1]                       ([1, Ht])
  image branch: Conv2d (+ReLU, optional MaxPool2d(2, 2)) stack over image
                (float32 [1, C, H, W], already scaled) -> flatten(x, 1)
  head        : cat([image_features, text], 1) -> Linear(K, hidden) -> ReLU
                -> actor Linear(hidden, A) = logits, critic Linear(hidden, 1) = value

For every fixture NAME it writes, into the output directory:
  NAME.onnx         the exported graph, with glider.* metadata_props (see README.md)
and for the fixtures that have reference outputs additionally
  NAME.images.npy   uint8 [N, H, W, C] test images (HWC)
  NAME.ref.json     PyTorch logits/value for every (image, declared instruction)

Usage: /usr/bin/python3 tests/onnx/make_policies.py [--out DIR] [--only NAME ...]
(default DIR: the directory holding this script). Needs Debian's python3-torch,
python3-onnx and python3-numpy (use /usr/bin/python3). The output is deterministic: with
the same torch/onnx/numpy install every file is byte-for-byte the same on each run (the
.onnx files record the exporter's version, so another install may differ there).
tests/onnx/check_fixtures_regenerate.sh checks the committed files against a fresh run.
"""
import argparse
import json
import math
import os
import sys
import warnings

import numpy as np
import onnx
import torch
from torch import nn

REGENERATE = "/usr/bin/python3 tests/onnx/make_policies.py"
FORMAT = "glider-onnx-fixture"
FORMAT_VERSION = 1
N_IMAGES = 3
# The network input is image_u8 * IMAGE_SCALE computed in float32, so the scale used is
# the float32 nearest to 1/255. Storing that exact value (as a decimal string that
# round-trips) means a consumer gets the same float32 whether it parses it as float or
# double.
IMAGE_SCALE = float(np.float32(1.0 / 255.0))
ACTOR_INIT_STD = 0.5

# Conv layer spec: (out_channels, kernel, stride, padding, maxpool_2x2_after)
FIXTURES = [
    dict(
        name="pool_pad_op13",
        about="padding, stride 2 and a MaxPool2d(2,2); Gemm FC layers",
        seed=101, opset=13, chw=(3, 24, 32),
        convs=[(8, 3, 1, 1, True), (16, 3, 2, 0, False), (16, 3, 1, 1, False)],
        embed=8, text_hidden=16, hidden=32, actions=5,
        instructions=["fly to the red sphere", "fly to the blue sphere",
                      "aviate towards the red sphere", "go to the green box"],
        reference=True),
    dict(
        name="odd_channels_op14",
        about="odd channel counts (5, 7, 9), 5x5 kernel, no padding, no pooling",
        seed=202, opset=14, chw=(3, 48, 64),
        convs=[(5, 5, 2, 0, False), (7, 3, 2, 0, False), (9, 3, 1, 0, False)],
        embed=16, text_hidden=24, hidden=40, actions=7,
        instructions=["fly to the red sphere", "fly to the yellow cube",
                      "land near the blue sphere", "go to the green box",
                      "hover above the red box"],
        reference=True),
    dict(
        name="paper_like_op17",
        about="the seed paper's encoder (32@8x8/4, 64@4x4/2, 64@3x3/1) at 48x64",
        seed=303, opset=17, chw=(3, 48, 64),
        convs=[(32, 8, 4, 0, False), (64, 4, 2, 0, False), (64, 3, 1, 0, False)],
        embed=32, text_hidden=32, hidden=64, actions=8,
        instructions=["fly to the red sphere", "fly to the blue sphere",
                      "aviate towards the red sphere", "go to the green box",
                      "navigate to the blue cylinder"],
        reference=True),
    dict(
        name="matmul_fc_op13",
        about="FC1 as MatMul + Add on a 3-D tensor instead of Gemm",
        seed=404, opset=13, chw=(3, 16, 16),
        convs=[(4, 3, 1, 1, True), (8, 3, 2, 0, False)],
        embed=8, text_hidden=16, hidden=32, actions=5, fc1_matmul=True,
        instructions=["fly to the red sphere", "go to the blue sphere",
                      "aviate towards the green sphere"],
        reference=True),
    dict(
        name="unsupported_leakyrelu",
        about="pool_pad_op13 with LeakyRelu after the first conv (an op a consumer "
              "may reject)",
        seed=505, opset=13, chw=(3, 24, 32),
        convs=[(8, 3, 1, 1, True), (16, 3, 2, 0, False), (16, 3, 1, 1, False)],
        embed=8, text_hidden=16, hidden=32, actions=5, first_act="leaky_relu",
        instructions=["fly to the red sphere", "fly to the blue sphere",
                      "go to the green box"],
        reference=False),
    dict(
        name="bidirectional_gru",
        about="pool_pad_op13 with a bidirectional GRU (text = h_n[-1], the reverse "
              "direction)",
        seed=606, opset=13, chw=(3, 24, 32),
        convs=[(8, 3, 1, 1, True), (16, 3, 2, 0, False), (16, 3, 1, 1, False)],
        embed=8, text_hidden=16, hidden=32, actions=5, bidirectional=True,
        instructions=["fly to the red sphere", "fly to the blue sphere",
                      "go to the green box"],
        reference=False),
    # --- The export matrix (issue 27), exported through tools/python/glider_export.py as a
    # user would. Together they cover batch_first true/false, static (padded) and dynamic
    # token length, opsets 13..17, constant folding on/off, an explicit zero h0 or none,
    # the text state taken as Y_h or Y[-1], FC1 as Gemm or MatMul + Add, 1 and 3 channels,
    # odd image sizes. PyTorch runs the padded models on the padded tokens.
    dict(
        name="static_pad_paper_op13",
        about="the plain user export: static token length 8 (no dynamic_axes), right-padded "
              "with id 0 (<unk>, glider.pad_id), opset 13, the paper's encoder, text width 128",
        seed=707, opset=13, chw=(3, 48, 64),
        convs=[(32, 8, 4, 0, False), (64, 4, 2, 0, False), (64, 3, 1, 0, False)],
        embed=32, text_hidden=128, hidden=64, actions=8, max_tokens=8,
        instructions=["fly to the red sphere", "fly to the blue sphere",
                      "aviate towards the red sphere", "go to the green box",
                      "navigate to the blue cylinder"],
        reference=True, helper=True),
    dict(
        name="static_timemajor_nofold_op15",
        about="static length 6 padded with a <pad> word, batch_first=False, explicit zero h0, "
              "constant folding off, opset 15, a 1-channel 23x37 image",
        seed=808, opset=15, chw=(1, 23, 37),
        convs=[(6, 3, 2, 1, False), (8, 3, 2, 0, False)],
        embed=8, text_hidden=16, hidden=24, actions=4, max_tokens=6, pad_word=True,
        batch_first=False, h0="zero", constant_folding=False,
        instructions=["fly to the red sphere", "go to the blue box", "land"],
        reference=True, helper=True),
    dict(
        name="dynamic_ylast_matmul_op16",
        about="dynamic length, text = Y[:, -1] (batch first), FC1 as MatMul + Add, constant "
              "folding off, opset 16, 3x20x28",
        seed=909, opset=16, chw=(3, 20, 28),
        convs=[(6, 3, 1, 1, True), (8, 3, 2, 0, False)],
        embed=8, text_hidden=16, hidden=24, actions=5, state="Y", fc1_matmul=True,
        constant_folding=False,
        instructions=["fly to the red sphere", "go to the blue box", "hover"],
        reference=True, helper=True),
    dict(
        name="maxtokens_timemajor_ylast_op14",
        about="dynamic export of a model trained padded (glider.max_tokens 7, pad id 0), "
              "batch_first=False with text = Y[-1], explicit zero h0, opset 14, 1x31x17",
        seed=1010, opset=14, chw=(1, 31, 17),
        convs=[(4, 5, 2, 0, False), (8, 3, 1, 1, True)],
        embed=8, text_hidden=12, hidden=16, actions=6, max_tokens=7, dynamic_export=True,
        batch_first=False, state="Y", h0="zero",
        instructions=["fly to the red sphere", "fly to the green sphere now", "stop"],
        reference=True, helper=True),
    dict(
        name="static_matmul_nofold_op17",
        about="static length 5 with a <pad> word, FC1 as MatMul + Add, constant folding off, "
              "opset 17, 3x19x27",
        seed=1111, opset=17, chw=(3, 19, 27),
        convs=[(5, 3, 2, 0, False), (7, 3, 1, 0, False)],
        embed=8, text_hidden=16, hidden=20, actions=3, max_tokens=5, pad_word=True,
        fc1_matmul=True, constant_folding=False,
        instructions=["go to the red door", "open the blue door", "go"],
        reference=True, helper=True),
]


def vocabulary(instructions, pad_word=False):
    words = sorted({w for text in instructions for w in text.lower().split(" ") if w})
    return (["<pad>"] if pad_word else []) + ["<unk>"] + words


def tokenize(vocab, text, max_tokens=None, pad_id=0):
    index = {w: i for i, w in enumerate(vocab)}
    ids = [index.get(w, 0) for w in text.lower().split(" ") if w]
    if max_tokens is not None:
        ids += [pad_id] * (max_tokens - len(ids))
    return ids


def conv_out(n, k, s, p):
    return (n + 2 * p - k) // s + 1


class Policy(nn.Module):
    def __init__(self, spec, vocab_size):
        super().__init__()
        c, h, w = spec["chw"]
        layers = []
        ch = c
        for i, (oc, k, s, p, pool) in enumerate(spec["convs"]):
            layers.append(nn.Conv2d(ch, oc, k, stride=s, padding=p))
            if i == 0 and spec.get("first_act") == "leaky_relu":
                layers.append(nn.LeakyReLU())
            else:
                layers.append(nn.ReLU())
            h, w, ch = conv_out(h, k, s, p), conv_out(w, k, s, p), oc
            if pool:
                layers.append(nn.MaxPool2d(2, 2))
                h, w = h // 2, w // 2
        self.cnn = nn.Sequential(*layers)
        self.image_features = ch * h * w
        th = spec["text_hidden"]
        self.embed = nn.Embedding(vocab_size, spec["embed"])
        self.batch_first = spec.get("batch_first", True)
        self.state = spec.get("state", "h_n")
        self.h0 = spec.get("h0")
        self.text_hidden = th
        self.gru = nn.GRU(spec["embed"], th, num_layers=1, batch_first=self.batch_first,
                          bidirectional=spec.get("bidirectional", False))
        k_in = self.image_features + th   # h_n[-1] is one direction: width th
        self.fc1_matmul = spec.get("fc1_matmul", False)
        if self.fc1_matmul:
            # Same initialisation as nn.Linear, kept as bare parameters so forward can
            # use torch.matmul (exported as MatMul + Add rather than Gemm).
            self.w1 = nn.Parameter(torch.empty(spec["hidden"], k_in))
            self.b1 = nn.Parameter(torch.empty(spec["hidden"]))
            nn.init.kaiming_uniform_(self.w1, a=math.sqrt(5))
            bound = 1.0 / math.sqrt(k_in)
            nn.init.uniform_(self.b1, -bound, bound)
        else:
            self.fc1 = nn.Linear(k_in, spec["hidden"])
        self.actor = nn.Linear(spec["hidden"], spec["actions"])
        self.critic = nn.Linear(spec["hidden"], 1)
        with torch.no_grad():
            # Default init gives logits all close to zero; spread them out so that a
            # consumer's argmax / ordering is a meaningful check.
            self.actor.weight.normal_(0.0, ACTOR_INIT_STD)

    def forward(self, image, tokens):
        x = torch.flatten(self.cnn(image), 1)
        e = self.embed(tokens)
        if not self.batch_first:
            e = e.transpose(0, 1)
        if self.h0 == "zero":
            y, h_n = self.gru(e, torch.zeros(1, 1, self.text_hidden))
        else:
            y, h_n = self.gru(e)
        if self.state == "Y":
            text = y[:, -1] if self.batch_first else y[-1]
        else:
            text = h_n[-1]
        z = torch.cat([x, text], dim=1)
        if self.fc1_matmul:
            z = (torch.matmul(z.unsqueeze(0), self.w1.t()) + self.b1).squeeze(0)
        else:
            z = self.fc1(z)
        z = torch.relu(z)
        return self.actor(z), self.critic(z)


def make_images(spec):
    c, h, w = spec["chw"]
    rng = np.random.RandomState(spec["seed"])
    return rng.randint(0, 256, size=(N_IMAGES, h, w, c), dtype=np.uint8)


def image_input(img_hwc_u8):
    x = img_hwc_u8.astype(np.float32) * np.float32(IMAGE_SCALE)
    return torch.from_numpy(np.ascontiguousarray(x.transpose(2, 0, 1)[None]))


def tokens_input(ids):
    return torch.tensor([ids], dtype=torch.int64)


def attr_value(a):
    v = onnx.helper.get_attribute_value(a)
    if isinstance(v, bytes):
        v = v.decode()
    elif isinstance(v, list):
        v = [x.decode() if isinstance(x, bytes) else x for x in v]
    elif isinstance(v, onnx.TensorProto):
        v = "tensor%s" % (list(v.dims),)
    return v


def describe(model):
    """Op types (in first-use order), the GRU attributes and the graph signature."""
    ops = []
    for node in model.graph.node:
        if node.op_type not in ops:
            ops.append(node.op_type)
    grus = [{a.name: attr_value(a) for a in n.attribute}
            for n in model.graph.node if n.op_type == "GRU"]

    def sig(values):
        out = []
        for v in values:
            t = v.type.tensor_type
            dims = [d.dim_param if d.dim_param else d.dim_value for d in t.shape.dim]
            out.append("%s:%s%s" % (v.name, onnx.TensorProto.DataType.Name(t.elem_type),
                                    dims))
        return out
    return ops, grus, sig(model.graph.input), sig(model.graph.output)


def print_nodes(model):
    inits = {i.name: list(i.dims) for i in model.graph.initializer}
    for n in model.graph.node:
        ins = ["%s%s" % (x, inits[x]) if x in inits else x for x in n.input]
        attrs = {a.name: attr_value(a) for a in n.attribute}
        print("    %-10s %s -> %s %s" % (n.op_type, ins, list(n.output),
                                         attrs if attrs else ""))


# --- A small independent NumPy evaluator of the exported graphs --------------------------
# It checks that the ONNX graph (as a consumer reads it, e.g. GRU gate order z, r, h and
# linear_before_reset) computes what PyTorch computed. Only the ops these fixtures use.

def _sigmoid(x):
    return 1.0 / (1.0 + np.exp(-x))


def _conv(x, w, b, strides, pads):
    n, c, h, wd = x.shape
    m, _, kh, kw = w.shape
    x = np.pad(x, ((0, 0), (0, 0), (pads[0], pads[2]), (pads[1], pads[3])))
    oh = (x.shape[2] - kh) // strides[0] + 1
    ow = (x.shape[3] - kw) // strides[1] + 1
    y = np.zeros((n, m, oh, ow), dtype=np.float64)
    for i in range(kh):
        for j in range(kw):
            patch = x[:, :, i:i + strides[0] * oh:strides[0], j:j + strides[1] * ow:strides[1]]
            y += np.einsum("nchw,mc->nmhw", patch, w[:, :, i, j])
    return y + b.reshape(1, m, 1, 1)


def _maxpool(x, k, s):
    n, c, h, w = x.shape
    oh, ow = (h - k[0]) // s[0] + 1, (w - k[1]) // s[1] + 1
    y = np.full((n, c, oh, ow), -np.inf)
    for i in range(k[0]):
        for j in range(k[1]):
            y = np.maximum(y, x[:, :, i:i + s[0] * oh:s[0], j:j + s[1] * ow:s[1]])
    return y


def _gru(x, w, r, b, h0, hidden, direction, linear_before_reset):
    assert linear_before_reset == 1
    t_len, batch, _ = x.shape
    dirs = w.shape[0]
    hsz = hidden
    y = np.zeros((t_len, dirs, batch, hsz))
    y_h = np.zeros((dirs, batch, hsz))
    for d in range(dirs):
        wz, wr, wh = np.split(w[d], 3)
        rz, rr, rh = np.split(r[d], 3)
        wbz, wbr, wbh, rbz, rbr, rbh = np.split(b[d], 6)
        h = h0[d]
        reverse = direction == "reverse" or (direction == "bidirectional" and d == 1)
        steps = range(t_len - 1, -1, -1) if reverse else range(t_len)
        for t in steps:
            xt = x[t]
            z = _sigmoid(xt @ wz.T + h @ rz.T + wbz + rbz)
            rg = _sigmoid(xt @ wr.T + h @ rr.T + wbr + rbr)
            n = np.tanh(xt @ wh.T + rg * (h @ rh.T + rbh) + wbh)
            h = (1.0 - z) * n + z * h
            y[t, d] = h
        y_h[d] = h
    return y, y_h


def run_onnx(model, feeds):
    """Evaluate model's graph in float64 on feeds {name: array}; returns outputs by name."""
    from onnx import numpy_helper
    env = {i.name: numpy_helper.to_array(i).astype(np.float64)
           if i.data_type == onnx.TensorProto.FLOAT else numpy_helper.to_array(i)
           for i in model.graph.initializer}
    env.update(feeds)
    for node in model.graph.node:
        a = {x.name: onnx.helper.get_attribute_value(x) for x in node.attribute}
        ins = [env[i] if i else None for i in node.input]
        op = node.op_type
        if op == "Constant":
            out = [numpy_helper.to_array(a["value"])]
        elif op == "ConstantOfShape":
            v = numpy_helper.to_array(a["value"]) if "value" in a else np.zeros(1, np.float32)
            out = [np.full(tuple(int(d) for d in ins[0]), v.reshape(-1)[0], dtype=v.dtype)]
        elif op == "Conv":
            assert a.get("group", 1) == 1 and list(a.get("dilations", [1, 1])) == [1, 1]
            out = [_conv(ins[0], ins[1], ins[2] if len(ins) > 2 else 0.0,
                         a.get("strides", [1, 1]), a.get("pads", [0, 0, 0, 0]))]
        elif op == "Relu":
            out = [np.maximum(ins[0], 0.0)]
        elif op == "LeakyRelu":
            out = [np.where(ins[0] >= 0, ins[0], ins[0] * np.float64(np.float32(a["alpha"])))]
        elif op == "MaxPool":
            assert not any(a.get("pads", [0])) and a.get("ceil_mode", 0) == 0
            out = [_maxpool(ins[0], a["kernel_shape"], a["strides"])]
        elif op == "Flatten":
            ax = a.get("axis", 1)
            out = [ins[0].reshape(int(np.prod(ins[0].shape[:ax])), -1)]
        elif op == "Shape":
            out = [np.array(ins[0].shape, dtype=np.int64)]
        elif op == "Gather":
            out = [np.take(ins[0], ins[1], axis=a.get("axis", 0))]
        elif op == "Unsqueeze":
            out = [np.expand_dims(ins[0], tuple(int(v) for v in ins[1]))]
        elif op == "Squeeze":
            out = [np.squeeze(ins[0], tuple(int(v) for v in ins[1]))]
        elif op == "Concat":
            out = [np.concatenate(ins, axis=a["axis"])]
        elif op == "Transpose":
            out = [np.transpose(ins[0], a["perm"])]
        elif op == "GRU":
            x, w, r = ins[0], ins[1], ins[2]
            dirs, hsz = w.shape[0], a["hidden_size"]
            b = ins[3] if len(ins) > 3 and ins[3] is not None else np.zeros((dirs, 6 * hsz))
            assert len(ins) <= 4 or ins[4] is None   # sequence_lens
            h0 = ins[5] if len(ins) > 5 and ins[5] is not None else \
                np.zeros((dirs, x.shape[1], hsz))
            direction = a.get("direction", b"forward").decode()
            out = list(_gru(x, w, r, b, h0, hsz, direction, a.get("linear_before_reset", 0)))
        elif op == "Gemm":
            am = ins[0].T if a.get("transA", 0) else ins[0]
            bm = ins[1].T if a.get("transB", 0) else ins[1]
            y = a.get("alpha", 1.0) * (am @ bm)
            if len(ins) > 2 and ins[2] is not None:
                y = y + a.get("beta", 1.0) * ins[2]
            out = [y]
        elif op == "MatMul":
            out = [np.matmul(ins[0], ins[1])]
        elif op == "Add":
            out = [ins[0] + ins[1]]
        elif op in ("Sub", "Mul", "Div", "Equal", "Less", "Greater"):
            f = {"Sub": np.subtract, "Mul": np.multiply, "Equal": np.equal, "Less": np.less,
                 "Greater": np.greater,
                 "Div": (lambda x, y: np.trunc(x / y).astype(x.dtype)
                         if np.issubdtype(x.dtype, np.integer) else x / y)}[op]
            out = [f(ins[0], ins[1])]
        elif op == "Neg":
            out = [-ins[0]]
        elif op == "Not":
            out = [np.logical_not(ins[0])]
        elif op == "Identity":
            out = [ins[0]]
        elif op == "Expand":
            shape = np.broadcast_shapes(ins[0].shape, tuple(int(d) for d in ins[1]))
            out = [np.broadcast_to(ins[0], shape).copy()]
        elif op == "Tile":
            out = [np.tile(ins[0], tuple(int(d) for d in ins[1]))]
        elif op == "Where":
            out = [np.where(ins[0], ins[1], ins[2])]
        elif op == "Range":
            out = [np.arange(ins[0], ins[1], ins[2]).astype(np.asarray(ins[0]).dtype)]
        elif op == "Cast":
            to = a["to"]
            dt = {onnx.TensorProto.FLOAT: np.float64, onnx.TensorProto.DOUBLE: np.float64,
                  onnx.TensorProto.INT64: np.int64, onnx.TensorProto.INT32: np.int32,
                  onnx.TensorProto.BOOL: np.bool_}[to]
            out = [np.asarray(ins[0]).astype(dt)]
        elif op == "Reshape":
            shape = [int(d) for d in ins[1]]
            shape = [ins[0].shape[k] if d == 0 else d for k, d in enumerate(shape)]
            out = [ins[0].reshape(shape)]
        elif op == "Slice":
            x = ins[0]
            starts, ends = [int(v) for v in ins[1]], [int(v) for v in ins[2]]
            axes = [int(v) for v in ins[3]] if len(ins) > 3 and ins[3] is not None else list(range(len(starts)))
            steps = [int(v) for v in ins[4]] if len(ins) > 4 and ins[4] is not None else [1] * len(starts)
            index = [slice(None)] * x.ndim
            for st, en, ax, sp in zip(starts, ends, axes, steps):
                index[ax] = slice(st, en, sp)
            out = [x[tuple(index)]]
        else:
            raise NotImplementedError("run_onnx: op %s" % op)
        for name, v in zip(node.output, out):
            if name:
                env[name] = v
    return {o.name: env[o.name] for o in model.graph.output}


def build(spec, out_dir, verbose):
    name = spec["name"]
    torch.manual_seed(spec["seed"])
    vocab = vocabulary(spec["instructions"], spec.get("pad_word", False))
    max_tokens = spec.get("max_tokens")
    pad_id = 0  # "<pad>" when the vocabulary has one (it is id 0), else "<unk>" (id 0)
    actions = ["action%d" % i for i in range(spec["actions"])]
    model = Policy(spec, len(vocab)).eval()
    images = make_images(spec)

    # Check the computed feature width against an actual forward pass.
    with torch.no_grad():
        feat = torch.flatten(model.cnn(image_input(images[0])), 1)
    assert feat.shape[1] == model.image_features, (feat.shape, model.image_features)

    path = os.path.join(out_dir, name + ".onnx")
    if spec.get("helper"):
        export_with_helper(spec, model, path, vocab, actions)
    else:
        export_plain(spec, model, path, vocab, actions, images)
    m = onnx.load(path)

    ops, grus, ins, outs = describe(m)
    print("%s (opset %d, %d bytes)" % (name, spec["opset"], os.path.getsize(path)))
    print("  ops:     %s" % ", ".join(ops))
    for g in grus:
        print("  GRU:     %s" % g)
        if g.get("linear_before_reset") != 1:
            sys.exit("%s: GRU node lacks linear_before_reset=1" % name)
    print("  inputs:  %s" % ", ".join(ins))
    print("  outputs: %s" % ", ".join(outs))
    if verbose:
        print_nodes(m)

    cases = []
    with torch.no_grad():
        for i in range(N_IMAGES):
            x = image_input(images[i])
            for text in spec["instructions"]:
                ids = tokenize(vocab, text, max_tokens, pad_id)
                logits, value = model(x, tokens_input(ids))
                cases.append({"image": i, "instruction": text, "tokens": ids,
                              "logits": [float(v) for v in logits.reshape(-1).tolist()],
                              "value": float(value.reshape(-1)[0])})
    finish(spec, m, images, vocab, actions, cases, out_dir)


def export_with_helper(spec, model, path, vocab, actions):
    """Through tools/python/glider_export.py, as docs/onnx.md tells users to export."""
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tools", "python"))
    import glider_export
    max_tokens = spec.get("max_tokens")
    folding = spec.get("constant_folding", True)
    if spec.get("dynamic_export"):
        # A dynamic-length export of a model trained on padded instructions: the helper
        # exports dynamic T; the padding convention goes in as metadata.
        glider_export.export_policy(model, path, spec["chw"], vocab, spec["instructions"], actions,
                                    image_scale=IMAGE_SCALE, opset=spec["opset"],
                                    constant_folding=folding, check=False)
        m = onnx.load(path)
        for key, value in [("glider.max_tokens", str(max_tokens)), ("glider.pad_id", "0")]:
            entry = m.metadata_props.add()
            entry.key, entry.value = key, value
        onnx.save(m, path)
        return
    glider_export.export_policy(model, path, spec["chw"], vocab, spec["instructions"], actions,
                                image_scale=IMAGE_SCALE, max_tokens=max_tokens,
                                pad_id=0 if max_tokens else None, opset=spec["opset"],
                                constant_folding=folding, check=False)


def export_plain(spec, model, path, vocab, actions, images):
    """The original fixtures: torch.onnx.export with dynamic T, metadata added after."""
    example = (image_input(images[0]), tokens_input(tokenize(vocab, spec["instructions"][0])))
    with warnings.catch_warnings():
        # The GRU-with-batch_first and dynamic-axes advisories are expected.
        warnings.simplefilter("ignore")
        torch.onnx.export(model, example, path,
                          input_names=["image", "tokens"],
                          output_names=["logits", "value"],
                          dynamic_axes={"tokens": {1: "T"}},
                          opset_version=spec["opset"],
                          do_constant_folding=True)

    m = onnx.load(path)
    for key, value in [("glider.vocabulary", json.dumps(vocab)),
                       ("glider.instructions", json.dumps(spec["instructions"])),
                       ("glider.actions", json.dumps(actions)),
                       ("glider.image_scale", repr(IMAGE_SCALE))]:
        entry = m.metadata_props.add()
        entry.key = key
        entry.value = value
    onnx.save(m, path)
    onnx.checker.check_model(onnx.load(path), full_check=True)   # includes shape inference


def finish(spec, m, images, vocab, actions, cases, out_dir):
    """Checks the graph with the NumPy evaluator and writes the images and references."""
    name = spec["name"]
    c, h, w = spec["chw"]
    # Cross-check: the ONNX graph, evaluated independently in float64, agrees with torch.
    worst = 0.0
    for case in cases:
        got = run_onnx(m, {"image": image_input(images[case["image"]]).numpy().astype(np.float64),
                           "tokens": np.array([case["tokens"]], dtype=np.int64)})
        assert got["logits"].shape == (1, spec["actions"]) and got["value"].shape == (1, 1)
        worst = max(worst, float(np.max(np.abs(got["logits"][0] - case["logits"]))),
                    abs(float(got["value"][0, 0]) - case["value"]))
    print("  numpy evaluation of the ONNX graph vs torch: max |diff| %.3g over %d cases"
          % (worst, len(cases)))
    if worst > 1e-4:
        sys.exit("%s: the exported graph disagrees with PyTorch" % name)

    if not spec["reference"]:
        return
    np.save(os.path.join(out_dir, name + ".images.npy"), images)
    ref = {"format": FORMAT, "version": FORMAT_VERSION, "fixture": name,
           "regenerate": REGENERATE,
           "torch_version": torch.__version__, "onnx_version": onnx.__version__,
           "opset": spec["opset"], "onnx_file": name + ".onnx",
           "images_file": name + ".images.npy",
           "image_shape_hwc": [h, w, c], "image_scale": IMAGE_SCALE,
           "vocabulary": vocab, "actions": actions,
           "cases": cases}
    with open(os.path.join(out_dir, name + ".ref.json"), "w") as f:
        f.write(dump_ref(ref))


def dump_ref(ref):
    """JSON with one case per line; floats via repr (shortest round-trip form)."""
    head = {k: v for k, v in ref.items() if k != "cases"}
    lines = ["{"]
    for k, v in head.items():
        lines.append("  %s: %s," % (json.dumps(k), json.dumps(v)))
    lines.append('  "cases": [')
    body = [("    " + json.dumps(c)) for c in ref["cases"]]
    lines.append(",\n".join(body))
    lines.append("  ]")
    lines.append("}")
    return "\n".join(lines) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=os.path.dirname(os.path.abspath(__file__)),
                    help="output directory (default: this script's directory)")
    ap.add_argument("--only", nargs="+", metavar="NAME", help="only these fixtures")
    ap.add_argument("--verbose", action="store_true", help="print every graph node")
    args = ap.parse_args()
    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    os.makedirs(args.out, exist_ok=True)
    names = [s["name"] for s in FIXTURES]
    for n in args.only or []:
        if n not in names:
            sys.exit("unknown fixture %r (have: %s)" % (n, ", ".join(names)))
    for spec in FIXTURES:
        if args.only and spec["name"] not in args.only:
            continue
        build(spec, args.out, args.verbose)


if __name__ == "__main__":
    main()
