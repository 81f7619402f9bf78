"""Let a tool run another tool's trained dynamics weights (see :func:`robocook.models.card.share`):

    python -m robocook.models.share punch_circle punch_square [--dir models/dynamics]

then measure it on the tool's own held-out episodes with ``python -m robocook.train.evaluate --tool punch_square
--data DATA --write``.
"""
import argparse
import sys

from robocook.models.card import ModelError, share


def main() -> None:
    parser = argparse.ArgumentParser(prog="python -m robocook.models.share", description=share.__doc__.split("\n\n")[0])
    parser.add_argument("source", help="the tool whose trained model to share")
    parser.add_argument("tool", help="the tool that will run it")
    parser.add_argument("--dir", default=None, help="model folder (default: the repository's models/dynamics)")
    args = parser.parse_args()
    try:
        print(share(args.source, args.tool, args.dir))
    except ModelError as e:  # a missing or corrupt model, or tools whose particles differ
        sys.exit(f"share: {e}")


if __name__ == "__main__":
    main()
