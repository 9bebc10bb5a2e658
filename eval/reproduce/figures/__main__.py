"""``python -m eval.reproduce.figures NAME [NAME ...] [--out DIR]``: write the named figures
(default all)."""

from __future__ import annotations

import argparse
import pathlib
import sys

from eval.reproduce.figures import FIGURES, get


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m eval.reproduce.figures", description=__doc__)
    parser.add_argument(
        "names", nargs="*", help=f"figures to draw (default: all of {sorted(FIGURES)})"
    )
    parser.add_argument("--out", default="out/figures", help="output folder (default out/figures)")
    args = parser.parse_args(argv)
    names = args.names or sorted(FIGURES)
    unknown = [n for n in names if n not in FIGURES]
    if unknown:
        print(
            f"error: unknown figure(s) {', '.join(unknown)}; known: {', '.join(sorted(FIGURES))}",
            file=sys.stderr,
        )
        return 2
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    import matplotlib

    matplotlib.use("Agg")
    for name in names:
        merits = get(name)(out)
        figures = ", ".join(
            f"{k} = {v:.4g}" if isinstance(v, float) else f"{k} = {v}" for k, v in merits.items()
        )
        print(f"{name}: {out / (name + '.png')}  {figures}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
