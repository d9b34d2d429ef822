"""Export a PyTorch policy to ONNX with the metadata glider reads, and check the file.

    import sys; sys.path.insert(0, "tools/python")
    from glider_export import export_policy
    export_policy(policy, "policy.onnx",
                  image_shape=(3, 97, 129),              # C, H, W of the camera image
                  vocabulary=["<pad>", "<unk>", "fly", "to", "the", "red", "sphere"],
                  instructions=["fly to the red sphere"],
                  actions=["forward", "left", "right"],
                  max_tokens=8)                           # trained on padded instructions

`policy(image, tokens)` must return the action logits (optionally also the value, as a
second output): `image` float32 [1, C, H, W] already multiplied by `image_scale`, `tokens`
int64 [1, T]. With `max_tokens` the export has a static token length and glider pads every
instruction on the right with `pad_id` (default: the vocabulary's "<pad>", else 0) to
exactly that length, as training did; without it the token length is dynamic and glider
runs the GRU over the instruction's words only. The function writes the file atomically,
then runs `glider inspect` on it (unless check=False) so a model glider cannot read fails
here, with glider's message. Needs Debian's python3-torch and python3-onnx
(/usr/bin/python3). docs/onnx.md has the whole contract.
"""
import json
import os
import shutil
import subprocess
import tempfile
import warnings

import onnx
import torch

IMAGE_SCALE = float(torch.tensor(1.0 / 255.0, dtype=torch.float32).item())


def tokenize(vocabulary, text, max_tokens=None, pad_id=0):
    """Token ids of `text` as glider computes them (lower-case, split on white space),
    right-padded with pad_id to max_tokens when given. Unknown words raise ValueError."""
    index = {w: i for i, w in enumerate(vocabulary)}
    ids = []
    for w in text.lower().split():
        if w not in index:
            raise ValueError("instruction %r: word %r is not in the vocabulary" % (text, w))
        ids.append(index[w])
    if max_tokens is not None:
        if len(ids) > max_tokens:
            raise ValueError("instruction %r has %d words, more than max_tokens %d" % (text, len(ids), max_tokens))
        ids += [pad_id] * (max_tokens - len(ids))
    return ids


def default_pad_id(vocabulary):
    for i, w in enumerate(vocabulary):
        if "".join(ch for ch in w.lower() if ch.isalnum()) in ("pad", "padding"):
            return i
    return 0


def find_glider():
    """glider's CLI: $GLIDER, else build/bin/glider of this checkout, else `glider` on PATH."""
    if os.environ.get("GLIDER"):
        return os.environ["GLIDER"]
    here = os.path.dirname(os.path.abspath(__file__))
    built = os.path.join(here, "..", "..", "build", "bin", "glider")
    if os.path.exists(built):
        return os.path.normpath(built)
    return shutil.which("glider")


def export_policy(policy, path, image_shape, vocabulary, instructions, actions=None,
                  image_scale=IMAGE_SCALE, max_tokens=None, pad_id=None, opset=13,
                  output_names=None, constant_folding=True, check=True, calibration=None):
    """Exports `policy` to `path` (opset 13..17) with glider.* metadata; returns the
    output of `glider inspect` (or None when check=False).

    image_shape: (C, H, W). vocabulary: word id -> word. instructions: the declared set.
    actions: names in logit order (default a0..aN-1, as glider names them).
    max_tokens: the static token length the policy was trained with (None: dynamic).
    pad_id: the padding word id (default: "<pad>" in the vocabulary, else 0).
    output_names: default ["logits", "value"] when the policy returns two outputs.
    calibration: optional file name of a calibration .npy beside the model (N x H x W x C
    uint8 frames), recorded in the metadata so glider compile uses it.
    """
    if not 13 <= opset <= 17:
        raise ValueError("glider reads opsets 13..17, not %d" % opset)
    c, h, w = image_shape
    if pad_id is None:
        pad_id = default_pad_id(vocabulary)
    example_ids = tokenize(vocabulary, instructions[0], max_tokens, pad_id)
    image = torch.zeros(1, c, h, w, dtype=torch.float32)
    tokens = torch.tensor([example_ids], dtype=torch.int64)
    was_training = policy.training
    policy.eval()
    with torch.no_grad():
        out = policy(image, tokens)
    n_out = len(out) if isinstance(out, (tuple, list)) else 1
    if output_names is None:
        output_names = ["logits", "value"][:n_out] if n_out <= 2 else ["logits"] + ["out%d" % k for k in range(1, n_out)]
    logits = out[0] if isinstance(out, (tuple, list)) else out
    if actions is None:
        actions = ["a%d" % k for k in range(logits.shape[-1])]
    meta = [("glider.vocabulary", json.dumps(list(vocabulary))),
            ("glider.instructions", json.dumps(list(instructions))),
            ("glider.actions", json.dumps(list(actions))),
            ("glider.image_scale", repr(float(image_scale)))]
    if max_tokens is not None:
        meta += [("glider.max_tokens", str(int(max_tokens))), ("glider.pad_id", str(int(pad_id)))]
    if calibration:
        meta.append(("glider.calibration", calibration))
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".export-", suffix=".onnx", dir=directory)
    os.close(fd)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")   # the exporter's GRU/batch_first advisories
            torch.onnx.export(policy, (image, tokens), tmp, input_names=["image", "tokens"],
                              output_names=output_names, opset_version=opset,
                              dynamic_axes=None if max_tokens is not None else {"tokens": {1: "T"}},
                              do_constant_folding=constant_folding)
        model = onnx.load(tmp)
        del model.metadata_props[:]
        for key, value in meta:
            entry = model.metadata_props.add()
            entry.key, entry.value = key, value
        onnx.save(model, tmp)
        onnx.checker.check_model(onnx.load(tmp), full_check=True)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
        policy.train(was_training)
    if not check:
        return None
    glider = find_glider()
    if not glider:
        raise RuntimeError("glider not found to check %s: set GLIDER=/path/to/glider or pass check=False" % path)
    res = subprocess.run([glider, "inspect", path], capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError("glider cannot read %s:\n%s" % (path, res.stderr.strip()))
    return res.stdout
