"""Shared figure plumbing: the Agg backend and atomic PNG writes."""

import io
from pathlib import Path

from cornerlab.runs.atomic import write_bytes_atomic


def new_figure(*args, **kwargs):
    import matplotlib

    matplotlib.use("Agg")  # files only: no display on lab servers or in CI
    import matplotlib.pyplot as plt

    return plt.subplots(*args, **kwargs)


def save_figure(fig, path: Path, dpi: int = 120) -> Path:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    write_bytes_atomic(Path(path), buf.getvalue())
    return Path(path)
