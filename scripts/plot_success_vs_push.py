"""Success rate against the random-wrench bound, from several evaluations:

    python -m quadsbs.evaluate --multirun scenario.random_wrench_bound=5,10,15,20 episodes=10
    python scripts/plot_success_vs_push.py outputs/evaluate-sweep/random_wrench_20/*/ --out success_vs_push.png
"""

import argparse
from pathlib import Path

from quadsbs.experiments.figures import success_against_push


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("evaluations", nargs="+", type=Path, help="evaluation folders holding summary.json")
    parser.add_argument("--out", type=Path, default=Path("success_vs_push.png"))
    args = parser.parse_args()
    print(f"wrote {success_against_push(args.evaluations, args.out)}")


if __name__ == "__main__":
    main()
