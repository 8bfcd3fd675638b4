"""Render the square's block diagram (Graphviz), like the thesis' Simulink figures.

    python examples/render_square_diagram.py [OUT_DIR]
"""

import sys
from pathlib import Path

from cornerlab.diagrams.registry import render_diagram


def main(out_dir: Path) -> Path:
    path, note = render_diagram("square_abb", out_dir / "square_abb.svg")
    print(f"wrote {path} {note}")
    return path


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "out/examples"))
