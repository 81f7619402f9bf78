"""Re-export shipped dynamics models with the current network code (see :func:`robocook.models.card.reexport`):

    python -m robocook.models.reexport gripper_sym_rod [TOOL...] [--dir models/dynamics]
"""
import argparse
import sys

from robocook.models.card import ModelError, reexport


def main() -> None:
    parser = argparse.ArgumentParser(description=reexport.__doc__.split("\n\n")[0])
    parser.add_argument("tools", nargs="+", help="tools whose shipped model to re-export")
    parser.add_argument("--dir", default=None, help="model folder (default: the repository's models/dynamics)")
    args = parser.parse_args()
    for t in args.tools:
        try:
            print(reexport(t, args.dir))
        except ModelError as e:  # a missing or corrupt model, or an export that would change its predictions
            sys.exit(f"reexport: {e}")


if __name__ == "__main__":
    main()
