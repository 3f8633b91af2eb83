"""Trains the thesis's goto-tag policy (§5.2.6) on demonstrations and exports it as ONNX.

Model: MLP 8 → 16 → 8 → 3 with ELU, mean-squared error, Adam. Input: the tag's four corners
normalised by image width and height; output: (forward, left, yaw) in fractions of full stick,
as the scripted human's quantised sticks sgn(a)·0.5. The ONNX file carries its contract in the
metadata (``hitl.contract``), which the policy operator checks on load.

    .venv-train/bin/python training/train.py --data target/demos/demos.npz --out policies/goto-tag.onnx
"""

import argparse
import json
import sys

import numpy as np
import onnx
import torch
from torch import nn

CONTRACT = {"input": {"name": "features", "shape": [1, 8]}, "output": {"name": "action", "shape": [1, 3]}}


def model():
    return nn.Sequential(nn.Linear(8, 16), nn.ELU(), nn.Linear(16, 8), nn.ELU(), nn.Linear(8, 3))


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", required=True, help=".npz from training/collect.py")
    parser.add_argument("--out", required=True, help="where to write the .onnx")
    parser.add_argument("--epochs", type=int, default=400)
    parser.add_argument("--lr", type=float, default=3e-3)
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    data = np.load(args.data)
    x, y, episodes = data["features"], data["actions"], data["episodes"]
    if len(x) < 100:
        sys.exit(f"train: only {len(x)} samples in {args.data}; collect more episodes (training/run EPISODES)")
    print(f"train: {len(x)} samples from {len(np.unique(episodes))} episodes", flush=True)

    torch.manual_seed(args.seed)
    net = model()
    optimiser = torch.optim.Adam(net.parameters(), lr=args.lr)
    loss_fn = nn.MSELoss()
    xt, yt = torch.from_numpy(x), torch.from_numpy(y)
    generator = torch.Generator().manual_seed(args.seed)
    for epoch in range(1, args.epochs + 1):
        order = torch.randperm(len(xt), generator=generator)
        total = 0.0
        for start in range(0, len(xt), args.batch):
            batch = order[start : start + args.batch]
            optimiser.zero_grad()
            loss = loss_fn(net(xt[batch]), yt[batch])
            loss.backward()
            optimiser.step()
            total += loss.item() * len(batch)
        if epoch == 1 or epoch % 50 == 0 or epoch == args.epochs:
            print(f"train: epoch {epoch}/{args.epochs}  mse {total / len(xt):.4f}", flush=True)

    net.eval()
    torch.onnx.export(
        net,
        (torch.zeros(1, 8),),
        args.out,
        input_names=["features"],
        output_names=["action"],
        opset_version=17,
        dynamo=False,
    )
    exported = onnx.load(args.out)
    exported.graph.name = "goto-tag-mlp"
    onnx.helper.set_model_props(
        exported,
        {
            "hitl.contract": json.dumps(CONTRACT),
            "hitl.training": json.dumps(
                {"samples": int(len(x)), "episodes": int(len(np.unique(episodes))), "epochs": args.epochs, "final_mse": round(total / len(xt), 5)}
            ),
        },
    )
    onnx.checker.check_model(exported)
    onnx.save(exported, args.out)
    print(f"train: wrote {args.out}", flush=True)


if __name__ == "__main__":
    main()
