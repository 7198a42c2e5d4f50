"""Success rate against a difficulty, from several evaluations:

    python -m quadsbs.evaluate --multirun scenario.random_wrench.bound=5,10,15,20 episodes=10
    python scripts/plot_success_vs_push.py outputs/evaluate-sweep/random_wrench_20/*/ --out success_vs_push.png
    python scripts/plot_success_vs_push.py outputs/terrain/slope_*/ --key terrain.angle --label "slope [deg]"
"""

import argparse
from pathlib import Path

from quadsbs.experiments.figures import success_against


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("evaluations", nargs="+", type=Path, help="evaluation folders holding summary.json")
    parser.add_argument("--out", type=Path, default=Path("success_vs_push.png"))
    parser.add_argument("--key", default="random_wrench_bound", help="the summary's dotted entry on the x axis")
    parser.add_argument("--label", default="random wrench bound [N, N m]")
    args = parser.parse_args()
    print(f"wrote {success_against(args.evaluations, args.out, args.key, args.label)}")


if __name__ == "__main__":
    main()
