#!/usr/bin/python3
"""The generator of a model file as ONNX, for the ONNX Runtime peer.

tests/ref/reactgan_ref.py's Generator.forward, loaded in float32 from a
reactgan-1 .safetensors file, traced by torch.onnx.export at a fixed
length T (40 by default; the loop over frames is unrolled) with opset 13.
The attention mode (offline or causal) is the model's, fixed in the graph.

  inputs   actor [B, T, D]  standardized actor features (canonical frame)
           x0    [B, D]     standardized seed pose; zeros for zero-start
                            models (the same as forward's x0=None)
  outputs  reaction  [B, T, D]  standardized x̂
           attention [B, T, T]  row t = α(·, t)

B is a dynamic axis.  tests/bench/onnx/ort_peer.js runs the file;
tests/integration/test_onnx_peer.py checks it against build/reactgan."""
import argparse
import os
import sys

import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import reactgan_ref as R  # noqa: E402

OPSET = 13


class _Forward(torch.nn.Module):
    """Generator.forward with the attention mode bound and x0 always given."""

    def __init__(self, gen, causal):
        super().__init__()
        self.gen, self.causal = gen, causal

    def forward(self, actor, x0):
        return self.gen(actor, x0, self.causal)


def export(model_path, out_path, T=40, causal=None):
    """Write out_path; returns the float32 model it was traced from."""
    model = R.Model.load(model_path, dtype=torch.float32)
    if model.preroll:  # the graph runs the shown frames only
        raise ValueError(f"{model_path}: a pre-roll of {model.preroll} frames (metadata preroll); "
                         "the exported graph would not run it: export the file with "
                         "`reactgan set --preroll 0` and prepend the frames yourself")
    model.eval()
    causal = model.attention == "causal" if causal is None else causal
    D = model.gen.D
    actor = torch.zeros(1, T, D, dtype=torch.float32)
    x0 = torch.zeros(1, D, dtype=torch.float32)
    with torch.no_grad():
        torch.onnx.export(_Forward(model.gen, causal), (actor, x0), out_path,
                          input_names=["actor", "x0"], output_names=["reaction", "attention"],
                          dynamic_axes={"actor": {0: "B"}, "x0": {0: "B"},
                                        "reaction": {0: "B"}, "attention": {0: "B"}},
                          opset_version=OPSET, do_constant_folding=True)
    return model


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", required=True, help="reactgan-1 .safetensors")
    ap.add_argument("--out", required=True, help="the .onnx file to write")
    ap.add_argument("--frames", type=int, default=40, help="T, fixed in the graph")
    ap.add_argument("--causal", action="store_true", help="force causal attention")
    args = ap.parse_args(argv)
    if args.frames < 1:
        ap.error("--frames must be >= 1")
    export(args.model, args.out, args.frames, True if args.causal else None)
    return 0


if __name__ == "__main__":
    sys.exit(main())
