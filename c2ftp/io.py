"""Atomic file output (the runtime's implementation, c2ftp_runtime.io), and a figure as a PNG."""
from pathlib import Path

from c2ftp_runtime.io import atomic_dir, atomic_write_bytes, atomic_write_json  # noqa: F401


def write_png(fig, path, dpi: int) -> None:
    """A matplotlib figure as a PNG at path, written atomically; the figure is closed."""
    import io

    import matplotlib.pyplot as plt
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    atomic_write_bytes(Path(path), buf.getvalue())
