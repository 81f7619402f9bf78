"""Train a small dynamics model end to end on a small collection: the whole loop of issue 6 in a few minutes.

    python py/examples/train_small_dynamics.py [--tool press_square] [--episodes 6] [--sequences 2] [--work WORK]

1. ``robocook collect`` runs a few random episodes of the tool in the simulated cell (6 mm cells, small cameras);
2. ``robocook.data.build_dataset`` perceives every frame and writes the train/valid/test samples;
3. ``robocook.train.dynamics`` trains a narrow network for a few epochs and exports it with its model card;
4. ``robocook.models.load_dynamics`` loads it back and predicts a held-out action.
The shipped models are trained the same way on whole collections (``make train-dynamics``).
"""
import argparse
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np

from robocook import data, metrics
from robocook.models import load_dynamics
from robocook.train import dynamics as train

ROOT = Path(__file__).resolve().parents[2]


def robocook_binary() -> str:
    if os.environ.get("ROBOCOOK_BIN"):
        return os.environ["ROBOCOOK_BIN"]
    built = [p for p in (ROOT / "target" / d / "robocook" for d in ("release", "debug")) if p.is_file()]
    if built:
        return str(max(built, key=lambda p: p.stat().st_mtime))
    found = shutil.which("robocook")
    if not found:
        raise SystemExit("no robocook program: cargo build --release -p robocook-executive, or set ROBOCOOK_BIN")
    return found


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tool", default="press_square")
    ap.add_argument("--episodes", type=int, default=6)
    ap.add_argument("--sequences", type=int, default=2)
    ap.add_argument("--epochs", type=int, default=3)
    ap.add_argument("--width", type=int, default=16)
    ap.add_argument("--work", default="out/small_dynamics")
    args = ap.parse_args(argv)
    work = Path(args.work)
    collect, dataset, models = work / "collect", work / "dataset", work / "models"
    print(f"1. collecting {args.episodes} episodes of {args.sequences} {args.tool} actions into {collect}", flush=True)
    subprocess.run([robocook_binary(), "collect", "--tool", args.tool, "--episodes", str(args.episodes),
                    "--sequences", str(args.sequences), "--dx", "0.006", "--camera-size", "160x90",
                    "--out", str(collect)], check=True)
    print("2. building the dataset (perception on every frame)", flush=True)
    index = data.build_dataset(collect, dataset, split=(0.5, 0.25, 0.25))
    print(f"   samples: {index['samples']}", flush=True)
    print(f"3. training a width-{args.width} network for {args.epochs} epochs", flush=True)
    train.main(["--data", str(dataset), "--tool", args.tool, "--out", str(models), "--width", str(args.width),
                "--epochs", str(args.epochs), "--minutes", "10"])
    model = load_dynamics(args.tool, models)
    test = sorted((dataset / "test").glob("*.npz")) or sorted((dataset / "valid").glob("*.npz"))
    z = np.load(test[0])
    pred = model.rollout(z["particles"][0], z["tool_particles"])[-1]
    end = z["particles"][-1]
    result = {"gnn_chamfer": metrics.chamfer(pred, end), "no_change_chamfer": metrics.chamfer(z["particles"][0], end),
              "floor_chamfer": metrics.chamfer(z["end_again"], end), "card": model.card}
    print(f"4. {test[0].name}: Chamfer to the observed end: GNN {result['gnn_chamfer']:.4f} m, no change "
          f"{result['no_change_chamfer']:.4f} m, floor {result['floor_chamfer']:.4f} m", flush=True)
    return result


if __name__ == "__main__":
    main()
