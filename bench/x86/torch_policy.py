#!/usr/bin/python3
"""A glider model as a PyTorch module: the deployed policy for one instruction.

    torch_policy.py MODEL_DIR --image IMG.u8 --instruction I
                    [--export OUT.onnx] [--logits OUT.json]
                    [--time] [--threads T] [--warmup W] [--runs N]

MODEL_DIR holds model.json + model.safetensors (docs/model-format.md); a path to the
.json itself works too. IMG.u8 is the raw frame, H*W*C bytes in HWC order.

The module is what glider deploys for a fixed instruction: the text feature (Embedding +
GRU, or the vector-map table row) is computed once and is a constant; forward() takes the
image as float32 NCHW [1, C, H, W], already multiplied by the input's scale, and returns
the action logits [1, A]. The value head and anything else the logits do not need is left
out. glider flattens HWC while torch's tensors are NCHW: rather than a transpose in the
timed graph, the columns of the dense layer that reads the flattened features are
permuted once when the module is built.

Before anything else the module's logits are checked against a float64 numpy evaluation
of the graph in glider's own HWC layout, straight from the format's semantics, so a
layout slip cannot go unnoticed.

Needs Debian's python3-torch / python3-numpy (/usr/bin/python3), and python3-onnx for
--export. Errors in the input (files, shapes, ops, words) exit with status 2; a numpy /
torch disagreement exits with status 1. Only --time prints to stdout (one JSON line).
"""

import argparse
import inspect
import json
import os
import struct
import sys
import time
import warnings

import numpy as np

IMAGE_KIND = "image"
TOKENS_KIND = "tokens"
INSTRUCTION_ID_KIND = "instruction_id"

# Attributes glider accepts per op. Only relu/stride/pad/kernel change the float
# semantics; mem/tile are placement decisions, sparse says the stored weights were pruned.
KNOWN_ATTRS = {
    "embedding": set(),
    "gru": set(),
    "conv2d": {"stride", "pad", "relu", "mem", "tile"},
    "relu": set(),
    "maxpool2d": {"kernel", "stride", "pad", "mem", "tile"},
    "flatten": set(),
    "concat": set(),
    "dense": {"relu", "mem", "tile", "sparse"},
    "vector_map": set(),
    "dense_bias_table": {"relu", "mem", "tile", "sparse"},
}
ARITY = {"embedding": (2, 2), "gru": (5, 5), "conv2d": (3, 3), "relu": (1, 1), "maxpool2d": (1, 1),
         "flatten": (1, 1), "concat": (1, None), "dense": (3, 3), "vector_map": (2, 2),
         "dense_bias_table": (4, 4)}

REL_TOL = 1e-4


class InputError(Exception):
    """A problem with what the user gave us: reported on stderr, exit status 2."""


def log(msg):
    print(msg, file=sys.stderr)


# ---------------------------------------------------------------------------- model files

SAFETENSORS_DTYPES = {"F32": np.dtype("<f4"), "I32": np.dtype("<i4"), "I8": np.dtype("i1"), "U8": np.dtype("u1")}


def read_safetensors(path):
    """name -> numpy array (a copy, so it is writable and aligned)."""
    try:
        with open(path, "rb") as f:
            blob = f.read()
    except OSError as e:
        raise InputError(f"{path}: cannot read the weights file: {e.strerror}")
    if len(blob) < 8:
        raise InputError(f"{path}: too short for a safetensors file ({len(blob)} bytes)")
    (header_len,) = struct.unpack("<Q", blob[:8])
    if header_len > 64 * 1024 * 1024 or 8 + header_len > len(blob):
        raise InputError(f"{path}: header length {header_len} does not fit in the file ({len(blob)} bytes)")
    try:
        header = json.loads(blob[8:8 + header_len].decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise InputError(f"{path}: the safetensors header is not JSON: {e}")
    if not isinstance(header, dict):
        raise InputError(f"{path}: the safetensors header must be a JSON object")
    data = memoryview(blob)[8 + header_len:]
    tensors = {}
    for name, info in header.items():
        if name == "__metadata__":
            continue
        where = f"{path}: tensor '{name}'"
        if not isinstance(info, dict) or not {"dtype", "shape", "data_offsets"} <= set(info):
            raise InputError(f"{where}: needs dtype, shape and data_offsets")
        dtype = SAFETENSORS_DTYPES.get(info["dtype"])
        if dtype is None:
            raise InputError(f"{where}: dtype {info['dtype']!r} is not one of {sorted(SAFETENSORS_DTYPES)}")
        shape = info["shape"]
        if not isinstance(shape, list) or not all(isinstance(d, int) and d >= 0 for d in shape):
            raise InputError(f"{where}: shape {shape!r} must be a list of non-negative integers")
        begin, end = info["data_offsets"]
        count = int(np.prod(shape, dtype=np.int64))
        if not (0 <= begin <= end <= len(data)):
            raise InputError(f"{where}: data_offsets [{begin}, {end}] lie outside the {len(data)} data bytes")
        if end - begin != count * dtype.itemsize:
            raise InputError(f"{where}: {end - begin} bytes for shape {shape} of {info['dtype']}")
        arr = np.frombuffer(data[begin:end], dtype=dtype).reshape(shape).copy()
        if dtype.kind == "f" and not np.all(np.isfinite(arr)):
            raise InputError(f"{where}: holds NaN or Inf")
        tensors[name] = arr
    return tensors


def load_model(path):
    json_path = os.path.join(path, "model.json") if os.path.isdir(path) else path
    try:
        with open(json_path, "r", encoding="utf-8") as f:
            model = json.load(f)
    except OSError as e:
        raise InputError(f"{json_path}: cannot read the model: {e.strerror}")
    except json.JSONDecodeError as e:
        raise InputError(f"{json_path}: not valid JSON: {e}")
    if not isinstance(model, dict) or model.get("format") != "glider-model" or model.get("version") != 1:
        raise InputError(f"{json_path}: not a glider model (needs \"format\": \"glider-model\", \"version\": 1)")
    for key in ("inputs", "nodes", "outputs", "weights"):
        if key not in model:
            raise InputError(f"{json_path}: missing field '{key}'")
    weights_path = os.path.join(os.path.dirname(os.path.abspath(json_path)), model["weights"])
    return json_path, model, read_safetensors(weights_path)


def tokenize(model, json_path, instruction):
    vocab = model.get("vocabulary", [])
    index = {w: i for i, w in enumerate(vocab)}
    words = instruction.lower().split()
    if not words:
        raise InputError("--instruction: the instruction is empty")
    ids = []
    for w in words:
        if w not in index:
            raise InputError(f"{json_path}: word '{w}' of instruction \"{instruction}\" is not in 'vocabulary'")
        ids.append(index[w])
    return np.array(ids, dtype=np.int64)


def instruction_index(model, json_path, instruction):
    """Index of the instruction among the declared ones (same tokenisation), or None."""
    want = instruction.lower().split()
    for i, text in enumerate(model.get("instructions", [])):
        if text.lower().split() == want:
            return i
    return None


# ---------------------------------------------------------------------------- the graph

class Graph:
    """The nodes the action logits need, checked, in topological order."""

    def __init__(self, json_path, model, tensors):
        self.json_path = json_path
        self.model = model
        self.tensors = tensors
        self.inputs = {}
        for i, inp in enumerate(model["inputs"]):
            if not isinstance(inp, dict) or "name" not in inp or "kind" not in inp:
                raise InputError(f"{json_path}: inputs[{i}] needs 'name' and 'kind'")
            self.inputs[inp["name"]] = inp
        self.image = None
        for inp in self.inputs.values():
            if inp["kind"] == IMAGE_KIND:
                if self.image is not None:
                    raise InputError(f"{json_path}: more than one image input")
                self.image = inp
            elif inp["kind"] not in (TOKENS_KIND, INSTRUCTION_ID_KIND):
                raise InputError(f"{json_path}: input '{inp['name']}': unknown kind {inp['kind']!r}")
        if self.image is None:
            raise InputError(f"{json_path}: no input of kind 'image'")
        shape = self.image.get("shape")
        if not (isinstance(shape, list) and len(shape) == 3 and all(isinstance(d, int) and d > 0 for d in shape)):
            raise InputError(f"{json_path}: input '{self.image['name']}': shape must be [H, W, C], got {shape!r}")
        if self.image.get("dtype", "u8") != "u8":
            raise InputError(f"{json_path}: input '{self.image['name']}': dtype must be u8")
        self.hwc = tuple(shape)
        self.scale = float(np.float32(self.image.get("scale", 1.0 / 255.0)))

        logits = [o for o in model["outputs"] if isinstance(o, dict) and o.get("role") == "action_logits"]
        if len(logits) != 1:
            raise InputError(f"{json_path}: 'outputs' must have exactly one entry with role 'action_logits'")
        self.output = logits[0].get("name")

        by_name = {}
        for i, node in enumerate(model["nodes"]):
            where = f"{json_path}: nodes[{i}]"
            if not isinstance(node, dict) or not {"name", "op", "inputs"} <= set(node):
                raise InputError(f"{where}: needs 'name', 'op' and 'inputs'")
            extra = set(node) - {"name", "op", "inputs", "attrs"}
            if extra:
                raise InputError(f"{where} ('{node['name']}'): unknown field(s) {sorted(extra)}")
            name, op = node["name"], node["op"]
            where = f"{json_path}: node '{name}'"
            if op not in KNOWN_ATTRS:
                raise InputError(f"{where}: unknown op {op!r} (this script knows {sorted(KNOWN_ATTRS)})")
            lo, hi = ARITY[op]
            n_in = len(node["inputs"])
            if n_in < lo or (hi is not None and n_in > hi):
                raise InputError(f"{where}: {op} takes {lo}{'' if hi == lo else '+' if hi is None else '-' + str(hi)}"
                                 f" inputs, got {n_in}")
            attrs = node.get("attrs", {})
            bad = set(attrs) - KNOWN_ATTRS[op]
            if bad:
                raise InputError(f"{where}: unknown attribute(s) {sorted(bad)} for {op}")
            for ref in node["inputs"]:
                if ref not in by_name and ref not in self.inputs and ref not in tensors:
                    raise InputError(f"{where}: input '{ref}' is neither a graph input, an earlier node "
                                     f"nor a tensor in the weights")
            if name in by_name or name in self.inputs:
                raise InputError(f"{where}: the name is defined twice")
            by_name[name] = node
        if self.output not in by_name:
            raise InputError(f"{json_path}: output '{self.output}' is not a node")

        # Keep only what the logits need (prunes the value head).
        needed, stack = set(), [self.output]
        while stack:
            n = stack.pop()
            if n in needed or n not in by_name:
                continue
            needed.add(n)
            stack.extend(by_name[n]["inputs"])
        self.nodes = [n for n in model["nodes"] if n["name"] in needed]
        self.by_name = by_name

    def is_value(self, ref):
        return ref in self.by_name or ref in self.inputs

    def weight(self, node, ref, rank, what):
        where = f"{self.json_path}: node '{node['name']}'"
        if self.is_value(ref):
            raise InputError(f"{where}: {what} '{ref}' must be a weight tensor, not a computed value")
        t = self.tensors[ref]
        if t.dtype != np.float32:
            raise InputError(f"{where}: {what} '{ref}' is {t.dtype}; this script evaluates float (F32) models only")
        if t.ndim != rank:
            raise InputError(f"{where}: {what} '{ref}' must have rank {rank}, has shape {list(t.shape)}")
        return t

    def attr(self, node, key, default, length):
        v = node.get("attrs", {}).get(key, default)
        if v is None or not isinstance(v, list) or len(v) != length or not all(isinstance(x, int) for x in v):
            raise InputError(f"{self.json_path}: node '{node['name']}': attribute '{key}' must be {length} integers,"
                             f" got {v!r}")
        return v

    def relu_attr(self, node):
        v = node.get("attrs", {}).get("relu")
        return bool(v) and v[0] != 0

    def window(self, node, op_kernel=None):
        """(kh, kw, sh, sw, pt, pl, pb, pr)"""
        if op_kernel is None:
            kernel = self.attr(node, "kernel", None, 2)
        else:
            kernel = op_kernel
        stride = self.attr(node, "stride", [1, 1] if op_kernel is not None else kernel, 2)
        pad = self.attr(node, "pad", [0, 0, 0, 0], 4)
        if min(stride) < 1 or min(pad) < 0 or min(kernel) < 1:
            raise InputError(f"{self.json_path}: node '{node['name']}': kernel/stride must be >= 1, pad >= 0")
        return kernel[0], kernel[1], stride[0], stride[1], pad[0], pad[1], pad[2], pad[3]

    def out_size(self, node, h, w, win):
        kh, kw, sh, sw, pt, pl, pb, pr = win
        ho = (h + pt + pb - kh) // sh + 1
        wo = (w + pl + pr - kw) // sw + 1
        if h + pt + pb < kh or w + pl + pr < kw or ho < 1 or wo < 1:
            raise InputError(f"{self.json_path}: node '{node['name']}': the window does not fit the {h}x{w} input")
        return ho, wo


# ---------------------------------------------------------------------------- numpy reference

def np_sigmoid(x):
    return 1.0 / (1.0 + np.exp(-x))


def np_gru(x, w_ih, w_hh, b_ih, b_hh):
    hdim = w_hh.shape[1]
    h = np.zeros(hdim)
    for t in range(x.shape[0]):
        gi = w_ih @ x[t] + b_ih
        gh = w_hh @ h + b_hh
        r = np_sigmoid(gi[:hdim] + gh[:hdim])
        z = np_sigmoid(gi[hdim:2 * hdim] + gh[hdim:2 * hdim])
        n = np.tanh(gi[2 * hdim:] + r * gh[2 * hdim:])
        h = (1.0 - z) * n + z * h
    return h


def np_windows(x, win, pad_value):
    """x [H, W, C] -> strided windows [Ho, Wo, C, Kh, Kw] (a view of the padded input)."""
    kh, kw, sh, sw, pt, pl, pb, pr = win
    xp = np.pad(x, ((pt, pb), (pl, pr), (0, 0)), constant_values=pad_value)
    v = np.lib.stride_tricks.sliding_window_view(xp, (kh, kw), axis=(0, 1))
    return v[::sh, ::sw]


def numpy_reference(graph, image_u8, tokens, instr_id):
    """The graph in glider's layouts (HWC images, [K] vectors), float64, no torch."""
    vals = {}
    for inp in graph.inputs.values():
        if inp["kind"] == IMAGE_KIND:
            vals[inp["name"]] = image_u8.astype(np.float64) * graph.scale
        elif inp["kind"] == TOKENS_KIND:
            vals[inp["name"]] = tokens
        else:
            vals[inp["name"]] = instr_id

    def get(ref):
        return vals[ref] if graph.is_value(ref) else graph.tensors[ref].astype(np.float64)

    for node in graph.nodes:
        op, ins = node["op"], node["inputs"]
        if op == "embedding":
            ids = vals[ins[0]]
            table = get(ins[1])
            if ids is None:
                raise InputError(f"{graph.json_path}: node '{node['name']}' needs the instruction's tokens")
            y = table[ids]
        elif op == "gru":
            y = np_gru(*[get(r) for r in ins])
        elif op == "conv2d":
            x, w, b = get(ins[0]), get(ins[1]), get(ins[2])
            win = graph.window(node, op_kernel=[w.shape[1], w.shape[2]])
            cols = np_windows(x, win, 0.0)                     # [Ho, Wo, Cin, Kh, Kw]
            y = np.einsum("hwcij,oijc->hwo", cols, w, optimize=True) + b
            if graph.relu_attr(node):
                y = np.maximum(y, 0.0)
        elif op == "relu":
            y = np.maximum(get(ins[0]), 0.0)
        elif op == "maxpool2d":
            win = graph.window(node)
            y = np_windows(get(ins[0]), win, -np.inf).max(axis=(3, 4))
        elif op == "flatten":
            y = get(ins[0]).reshape(-1)
        elif op == "concat":
            y = np.concatenate([get(r) for r in ins])
        elif op == "dense":
            y = get(ins[1]) @ get(ins[0]) + get(ins[2])
            if graph.relu_attr(node):
                y = np.maximum(y, 0.0)
        elif op == "vector_map":
            y = get(ins[1])[int(vals[ins[0]][0])]
        elif op == "dense_bias_table":
            y = get(ins[1]) @ get(ins[0]) + get(ins[2])[int(vals[ins[3]][0])]
            if graph.relu_attr(node):
                y = np.maximum(y, 0.0)
        else:  # the Graph constructor rejects unknown ops
            raise AssertionError(op)
        vals[node["name"]] = y
    return vals[graph.output]


# ---------------------------------------------------------------------------- torch module

def build_policy(graph, tokens, instr_id):
    """The deployed policy as an nn.Module: (image NCHW float32) -> logits [1, A]."""
    import torch
    import torch.nn.functional as F

    class Const:
        """A value that does not depend on the image: a glider-layout torch tensor."""

        def __init__(self, t):
            self.t = t

    class Spatial:
        """An image-dependent [H, W, C] value, held by torch as NCHW [1, C, H, W]."""

        def __init__(self, slot, h, w, c):
            self.slot, self.h, self.w, self.c = slot, h, w, c

    class Vector:
        """An image-dependent [K] value held as [1, K]; torch element i is glider element perm[i]."""

        def __init__(self, slot, perm):
            self.slot, self.perm = slot, perm

    def fail(node, msg):
        raise InputError(f"{graph.json_path}: node '{node['name']}': {msg}")

    def wt(ref):
        return torch.from_numpy(graph.tensors[ref])

    steps = []          # (kind, params) run by forward(); each writes a new slot
    params = {}         # name -> tensor, registered as buffers
    n_slots = [1]       # slot 0 is the image

    def new_slot():
        n_slots[0] += 1
        return n_slots[0] - 1

    def add_param(name, t):
        key = f"p{len(params)}"
        params[key] = t.detach().to(torch.float32).contiguous()
        return key

    def as_vector_slot(node, v):
        """Returns (slot or const key, perm, is_const) for a vector operand."""
        if isinstance(v, Const):
            if v.t.dim() != 1:
                fail(node, f"expects vectors, got a constant of shape {list(v.t.shape)}")
            return v.t, np.arange(v.t.shape[0]), True
        if isinstance(v, Spatial):
            fail(node, "expects a vector; flatten the [H, W, C] value first")
        return v.slot, v.perm, False

    vals = {}
    for inp in graph.inputs.values():
        if inp["kind"] == IMAGE_KIND:
            h, w, c = graph.hwc
            vals[inp["name"]] = Spatial(0, h, w, c)
        elif inp["kind"] == TOKENS_KIND:
            vals[inp["name"]] = Const(None if tokens is None else torch.from_numpy(tokens))
        else:
            vals[inp["name"]] = Const(None if instr_id is None else torch.from_numpy(instr_id.astype(np.int64)))

    def get(ref):
        return vals[ref] if graph.is_value(ref) else Const(wt(ref))

    with torch.no_grad():
        for node in graph.nodes:
            op, ins, name = node["op"], node["inputs"], node["name"]
            args = [get(r) for r in ins]
            image_dep = any(not isinstance(a, Const) for a in args)

            if op in ("embedding", "gru", "vector_map") and image_dep:
                fail(node, f"{op} reads the image; only the text path may use it")

            if op == "embedding":
                ids, table = args[0].t, graph.weight(node, ins[1], 2, "weight")
                if ids is None:
                    fail(node, "the model reads tokens but no instruction was given")
                if int(ids.max()) >= table.shape[0]:
                    fail(node, f"token id {int(ids.max())} is outside the {table.shape[0]}-row table")
                vals[name] = Const(F.embedding(ids, torch.from_numpy(table)))
            elif op == "gru":
                x = args[0].t
                w_ih, w_hh = graph.weight(node, ins[1], 2, "w_ih"), graph.weight(node, ins[2], 2, "w_hh")
                b_ih, b_hh = graph.weight(node, ins[3], 1, "b_ih"), graph.weight(node, ins[4], 1, "b_hh")
                hdim = w_hh.shape[1]
                if (x.dim() != 2 or w_ih.shape != (3 * hdim, x.shape[1]) or w_hh.shape != (3 * hdim, hdim)
                        or b_ih.shape != (3 * hdim,) or b_hh.shape != (3 * hdim,)):
                    fail(node, f"GRU shapes do not fit: x {list(x.shape)}, w_ih {list(w_ih.shape)}, "
                               f"w_hh {list(w_hh.shape)}, b_ih {list(b_ih.shape)}, b_hh {list(b_hh.shape)}")
                gru = torch.nn.GRU(input_size=x.shape[1], hidden_size=hdim, num_layers=1, batch_first=False)
                gru.weight_ih_l0.copy_(torch.from_numpy(w_ih))
                gru.weight_hh_l0.copy_(torch.from_numpy(w_hh))
                gru.bias_ih_l0.copy_(torch.from_numpy(b_ih))
                gru.bias_hh_l0.copy_(torch.from_numpy(b_hh))
                _, h_n = gru(x.unsqueeze(1).to(torch.float32))   # [T, 1, E] -> h_n [1, 1, H]
                vals[name] = Const(h_n.reshape(hdim))
            elif op == "vector_map":
                ids, table = args[0].t, graph.weight(node, ins[1], 2, "table")
                if ids is None:
                    fail(node, "reads an instruction id but the instruction is not a declared one")
                k = int(ids.reshape(-1)[0])
                if not 0 <= k < table.shape[0]:
                    fail(node, f"instruction id {k} is outside the {table.shape[0]}-row table")
                vals[name] = Const(torch.from_numpy(table[k]))

            elif not image_dep:
                # A text-only node after the GRU (e.g. a dense on the text feature): fold it.
                ts = [a.t for a in args]
                if op == "relu":
                    y = F.relu(ts[0])
                elif op == "flatten":
                    y = ts[0].reshape(-1)
                elif op == "concat":
                    y = torch.cat(ts)
                elif op == "dense":
                    y = F.linear(ts[0], ts[1], ts[2])
                    y = F.relu(y) if graph.relu_attr(node) else y
                else:
                    fail(node, f"{op} on constant inputs is not supported by this script")
                vals[name] = Const(y)

            elif op == "conv2d":
                x = args[0]
                if not isinstance(x, Spatial):
                    fail(node, "input must be [H, W, Cin]")
                w = graph.weight(node, ins[1], 4, "weight")
                b = graph.weight(node, ins[2], 1, "bias")
                cout, kh, kw, cin = w.shape
                if cin != x.c or b.shape[0] != cout:
                    fail(node, f"weight {list(w.shape)} / bias {list(b.shape)} do not fit input channels {x.c}")
                win = graph.window(node, op_kernel=[kh, kw])
                ho, wo = graph.out_size(node, x.h, x.w, win)
                _, _, sh, sw, pt, pl, pb, pr = win
                # [Cout, Kh, Kw, Cin] -> torch's [Cout, Cin, Kh, Kw]
                wk = add_param(name + ".w", torch.from_numpy(w).permute(0, 3, 1, 2))
                bk = add_param(name + ".b", torch.from_numpy(b))
                if (pt, pl) == (pb, pr):
                    pre_pad, padding = None, (pt, pl)
                else:
                    pre_pad, padding = (pl, pr, pt, pb), (0, 0)
                s = new_slot()
                steps.append(("conv", dict(src=x.slot, dst=s, w=wk, b=bk, stride=(sh, sw), padding=padding,
                                           pre_pad=pre_pad, relu=graph.relu_attr(node))))
                vals[name] = Spatial(s, ho, wo, cout)
            elif op == "relu":
                x = args[0]
                s = new_slot()
                steps.append(("relu", dict(src=x.slot, dst=s)))
                vals[name] = Spatial(s, x.h, x.w, x.c) if isinstance(x, Spatial) else Vector(s, x.perm)
            elif op == "maxpool2d":
                x = args[0]
                if not isinstance(x, Spatial):
                    fail(node, "input must be [H, W, C]")
                win = graph.window(node)
                kh, kw, sh, sw, pt, pl, pb, pr = win
                if max(pt, pb) >= kh or max(pl, pr) >= kw:
                    fail(node, "pad must be smaller than the kernel")
                ho, wo = graph.out_size(node, x.h, x.w, win)
                # torch's implicit padding is symmetric and at most half the kernel.
                if (pt, pl) == (pb, pr) and 2 * pt <= kh and 2 * pl <= kw:
                    pre_pad, padding = None, (pt, pl)
                else:
                    pre_pad, padding = (pl, pr, pt, pb), (0, 0)
                s = new_slot()
                steps.append(("pool", dict(src=x.slot, dst=s, kernel=(kh, kw), stride=(sh, sw), padding=padding,
                                           pre_pad=pre_pad)))
                vals[name] = Spatial(s, ho, wo, x.c)
            elif op == "flatten":
                x = args[0]
                if isinstance(x, Vector):
                    vals[name] = x
                    continue
                # torch flattens [C, H, W]: element c*H*W + y*W + x is glider's (y*W + x)*C + c.
                c, h, w = np.meshgrid(np.arange(x.c), np.arange(x.h), np.arange(x.w), indexing="ij")
                perm = ((h * x.w + w) * x.c + c).reshape(-1)
                s = new_slot()
                steps.append(("flatten", dict(src=x.slot, dst=s)))
                vals[name] = Vector(s, perm)
            elif op == "concat":
                parts, perms, offset = [], [], 0
                for ref, a in zip(ins, args):
                    src, perm, is_const = as_vector_slot(node, a)
                    if is_const:
                        parts.append(("const", add_param(f"{name}.{ref}", src.reshape(1, -1))))
                    else:
                        parts.append(("slot", src))
                    perms.append(perm + offset)
                    offset += len(perm)
                s = new_slot()
                steps.append(("concat", dict(parts=parts, dst=s)))
                vals[name] = Vector(s, np.concatenate(perms))
            elif op in ("dense", "dense_bias_table"):
                src, perm, is_const = as_vector_slot(node, args[0])
                w = graph.weight(node, ins[1], 2, "weight")
                if w.shape[1] != len(perm):
                    fail(node, f"weight {list(w.shape)} does not fit the input length {len(perm)}")
                if op == "dense":
                    b = graph.weight(node, ins[2], 1, "bias")
                else:
                    table = graph.weight(node, ins[2], 2, "table")
                    ids = args[3].t
                    if ids is None:
                        fail(node, "reads an instruction id but the instruction is not a declared one")
                    k = int(ids.reshape(-1)[0])
                    if not 0 <= k < table.shape[0]:
                        fail(node, f"instruction id {k} is outside the {table.shape[0]}-row table")
                    b = table[k]
                if b.shape != (w.shape[0],):
                    fail(node, f"bias {list(b.shape)} does not fit weight {list(w.shape)}")
                # torch's input element i is glider's element perm[i]: permute the columns once.
                wk = add_param(name + ".w", torch.from_numpy(np.ascontiguousarray(w[:, perm])))
                bk = add_param(name + ".b", torch.from_numpy(b))
                s = new_slot()
                steps.append(("dense", dict(src=src, dst=s, w=wk, b=bk, relu=graph.relu_attr(node))))
                vals[name] = Vector(s, np.arange(w.shape[0]))
            else:
                fail(node, f"{op} on image-dependent values is not supported by this script")

    out = vals[graph.output]
    if isinstance(out, Const):
        raise InputError(f"{graph.json_path}: the action logits do not depend on the image")
    if isinstance(out, Spatial):
        raise InputError(f"{graph.json_path}: the action logits '{graph.output}' must be a vector")
    out_perm = None if np.array_equal(out.perm, np.arange(len(out.perm))) else np.argsort(out.perm)

    class Policy(torch.nn.Module):
        def __init__(self):
            super().__init__()
            for k, t in params.items():
                self.register_buffer(k, t)
            self.steps = steps
            self.n_slots = n_slots[0]
            self.out_slot = out.slot
            if out_perm is not None:
                self.register_buffer("out_perm", torch.from_numpy(out_perm.astype(np.int64)))
            else:
                self.out_perm = None

        def forward(self, image):
            v = [None] * self.n_slots
            v[0] = image
            for kind, p in self.steps:
                if kind == "conv":
                    x = v[p["src"]]
                    if p["pre_pad"] is not None:
                        x = F.pad(x, p["pre_pad"])
                    y = F.conv2d(x, getattr(self, p["w"]), getattr(self, p["b"]), stride=p["stride"],
                                 padding=p["padding"])
                    v[p["dst"]] = F.relu(y) if p["relu"] else y
                elif kind == "relu":
                    v[p["dst"]] = F.relu(v[p["src"]])
                elif kind == "pool":
                    x = v[p["src"]]
                    if p["pre_pad"] is not None:
                        x = F.pad(x, p["pre_pad"], value=float("-inf"))
                    v[p["dst"]] = F.max_pool2d(x, p["kernel"], p["stride"], p["padding"])
                elif kind == "flatten":
                    v[p["dst"]] = torch.flatten(v[p["src"]], 1)
                elif kind == "concat":
                    v[p["dst"]] = torch.cat([getattr(self, s) if k == "const" else v[s] for k, s in p["parts"]], 1)
                elif kind == "dense":
                    y = F.linear(v[p["src"]], getattr(self, p["w"]), getattr(self, p["b"]))
                    v[p["dst"]] = F.relu(y) if p["relu"] else y
            y = v[self.out_slot]
            if self.out_perm is not None:
                y = torch.index_select(y, 1, self.out_perm)
            return y

    return Policy().eval()


# ---------------------------------------------------------------------------- main

def read_image(path, hwc):
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except OSError as e:
        raise InputError(f"{path}: cannot read the image: {e.strerror}")
    h, w, c = hwc
    if len(raw) != h * w * c:
        raise InputError(f"{path}: {len(raw)} bytes, the model's image is {h}x{w}x{c} (HWC) = {h * w * c} bytes")
    return np.frombuffer(raw, dtype=np.uint8).reshape(h, w, c).copy()


def export_onnx(torch, policy, example, path):
    kwargs = dict(input_names=["image"], output_names=["logits"], opset_version=17, do_constant_folding=True)
    if "dynamo" in inspect.signature(torch.onnx.export).parameters:
        kwargs["dynamo"] = False   # the TorchScript exporter: fixed shapes, no onnxscript needed
    with warnings.catch_warnings():
        # torch 1.13 exports F.pad's pads through a Slice/Transpose subgraph and warns about
        # it; ONNX Runtime folds that subgraph at load time.
        warnings.filterwarnings("ignore", message=r"Constant folding - Only steps=1")
        warnings.filterwarnings("ignore", message=r"The shape inference of prim::Constant")
        torch.onnx.export(policy, (example,), path, **kwargs)
    import onnx
    m = onnx.load(path)
    onnx.checker.check_model(m, full_check=True)
    ops = sorted({n.op_type for n in m.graph.node})
    log(f"exported {path}: opset {m.opset_import[0].version}, ops {ops}, "
        f"input {[d.dim_value for d in m.graph.input[0].type.tensor_type.shape.dim]}")


def percentile(sorted_ms, p):
    return float(np.percentile(sorted_ms, p))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("model", help="model directory (model.json + model.safetensors) or the .json")
    ap.add_argument("--image", required=True, help="raw H*W*C uint8 frame, HWC")
    ap.add_argument("--instruction", required=True, help="instruction text")
    ap.add_argument("--export", metavar="OUT.onnx", help="export the module to ONNX (opset 17)")
    ap.add_argument("--logits", metavar="OUT.json", help="write the torch logits as JSON")
    ap.add_argument("--time", action="store_true", help="time forward(); one JSON line on stdout")
    ap.add_argument("--threads", type=int, default=1, help="intra-op threads for --time (default 1)")
    ap.add_argument("--warmup", type=int, default=20, help="warm-up runs (default 20)")
    ap.add_argument("--runs", type=int, default=200, help="timed runs (default 200)")
    args = ap.parse_args(argv)
    if args.threads < 1 or args.warmup < 0 or args.runs < 1:
        raise InputError("--threads and --runs must be >= 1, --warmup >= 0")

    import torch
    if args.time:
        # Before any parallel work: set_num_interop_threads may only be called once, early.
        torch.set_num_threads(args.threads)
        try:
            torch.set_num_interop_threads(1)
        except RuntimeError as e:
            log(f"note: could not set inter-op threads to 1 ({e}); it is {torch.get_num_interop_threads()}")

    json_path, model, tensors = load_model(args.model)
    graph = Graph(json_path, model, tensors)
    image = read_image(args.image, graph.hwc)

    uses_tokens = any(graph.inputs.get(r, {}).get("kind") == TOKENS_KIND for n in graph.nodes for r in n["inputs"])
    uses_id = any(graph.inputs.get(r, {}).get("kind") == INSTRUCTION_ID_KIND for n in graph.nodes for r in n["inputs"])
    tokens = tokenize(model, json_path, args.instruction) if uses_tokens else None
    k = instruction_index(model, json_path, args.instruction)
    if uses_id and k is None:
        raise InputError(f"{json_path}: instruction \"{args.instruction}\" is not in 'instructions' (the model "
                         f"reads a declared instruction's id)")
    if k is None and uses_tokens:
        log(f"note: \"{args.instruction}\" is not a declared instruction; its text feature comes from the GRU")
    instr_id = None if k is None else np.array([k], dtype=np.int32)

    policy = build_policy(graph, tokens, instr_id)
    h, w, c = graph.hwc
    x = torch.from_numpy((image.astype(np.float32) * np.float32(graph.scale)).transpose(2, 0, 1).copy())
    x = x.unsqueeze(0).contiguous()

    with torch.inference_mode():
        got = policy(x).numpy().reshape(-1).astype(np.float64)
    want = numpy_reference(graph, image, tokens, instr_id).reshape(-1)
    if got.shape != want.shape:
        log(f"error: torch gives {got.shape[0]} logits, the numpy reference {want.shape[0]}")
        return 1
    err = float(np.max(np.abs(got - want)) / max(1e-6, float(np.max(np.abs(want)))))
    if not err <= REL_TOL:
        log(f"error: torch and the numpy HWC reference disagree: max |diff| / max |ref| = {err:.3g} "
            f"> {REL_TOL}\n  torch {got.tolist()}\n  numpy {want.tolist()}")
        return 1
    log(f"{graph.model.get('name', json_path)}: {len(got)} logits, torch == numpy reference "
        f"(relative error {err:.2e}); action {int(np.argmax(got))}")

    if args.logits:
        with open(args.logits, "w") as f:
            json.dump({"logits": [float(v) for v in got], "instruction": args.instruction}, f)
            f.write("\n")
    if args.export:
        export_onnx(torch, policy, x, args.export)

    if args.time:
        times = []
        with torch.inference_mode():
            for _ in range(args.warmup):
                policy(x)
            for _ in range(args.runs):
                t0 = time.perf_counter_ns()
                policy(x)
                times.append(time.perf_counter_ns() - t0)
        ms = np.sort(np.array(times, dtype=np.float64) / 1e6)
        print(json.dumps({"runtime": "pytorch", "threads": args.threads,
                          "median_ms": float(np.median(ms)), "p10_ms": percentile(ms, 10),
                          "p90_ms": percentile(ms, 90), "min_ms": float(ms[0]), "runs": args.runs,
                          "torch_version": torch.__version__}), flush=True)
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except InputError as e:
        log(f"error: {e}")
        sys.exit(2)
