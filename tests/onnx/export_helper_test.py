#!/usr/bin/python3
"""tools/python/glider_export.py, as a user calls it: export a small policy trained on
padded instructions, let the helper check it with `glider inspect`, and check that a
model glider cannot read fails in the helper with glider's own message.

Usage: GLIDER=build/bin/glider /usr/bin/python3 tests/onnx/export_helper_test.py SCRATCH_DIR
"""
import os
import sys

import torch
from torch import nn

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tools", "python"))
import glider_export  # noqa: E402


class Tiny(nn.Module):
    def __init__(self, vocab, leaky=False):
        super().__init__()
        self.cnn = nn.Sequential(nn.Conv2d(3, 4, 3, stride=2), nn.LeakyReLU() if leaky else nn.ReLU())
        self.embed = nn.Embedding(vocab, 4)
        self.gru = nn.GRU(4, 8, batch_first=True)
        self.fc = nn.Linear(4 * 5 * 7 + 8, 16)
        self.actor = nn.Linear(16, 3)

    def forward(self, image, tokens):
        _, h = self.gru(self.embed(tokens))
        z = torch.relu(self.fc(torch.cat([torch.flatten(self.cnn(image), 1), h[-1]], 1)))
        return self.actor(z)


def main():
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    torch.manual_seed(0)
    vocab = ["<pad>", "<unk>", "fly", "to", "the", "red", "blue", "sphere"]
    instructions = ["fly to the red sphere", "fly to the blue sphere"]
    path = os.path.join(out, "tiny.onnx")
    report = glider_export.export_policy(Tiny(len(vocab)), path, (3, 12, 16), vocab, instructions,
                                         max_tokens=6)
    for want in ["tokens i32[6] (padded: every instruction right-padded with id 0 \"<pad>\" to 6 tokens",
                 "2 declared instructions, vocabulary of 8 words, 3 actions",
                 "text-branch MACs per inference"]:
        if want not in report:
            sys.exit("FAIL: glider inspect of the helper's export lacks %r:\n%s" % (want, report))
    assert glider_export.tokenize(vocab, "fly to the red sphere", 6, 0) == [2, 3, 4, 5, 7, 0]
    try:
        glider_export.tokenize(vocab, "fly to the green sphere")
        sys.exit("FAIL: an unknown word tokenised")
    except ValueError as e:
        assert "green" in str(e)
    # Dynamic length: no max_tokens.
    report = glider_export.export_policy(Tiny(len(vocab)), os.path.join(out, "dyn.onnx"), (3, 12, 16), vocab,
                                         instructions, actions=["left", "right", "forward"], opset=17)
    assert "tokens i32[?] (dynamic length" in report, report
    # Something glider refuses: the helper raises with glider's message, naming the node.
    try:
        glider_export.export_policy(Tiny(len(vocab), leaky=True), os.path.join(out, "leaky.onnx"), (3, 12, 16),
                                    vocab, instructions, max_tokens=6)
        sys.exit("FAIL: the helper accepted a model glider cannot read")
    except RuntimeError as e:
        if "LeakyRelu" not in str(e) or "is not supported" not in str(e):
            sys.exit("FAIL: the helper's error does not carry glider's message: %s" % e)
    print("PASS: export helper (static and dynamic token length; glider's error surfaced)")


if __name__ == "__main__":
    main()
