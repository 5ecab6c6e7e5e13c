"""What every benchmark writes: ``<out>/<name>.md`` (tables, the command, the hardware), ``<name>.png`` and ``<name>.json``."""

from __future__ import annotations

import io
import os
import platform
import shlex
import sys
import time
from pathlib import Path
from typing import Any, Sequence

from tamp.io import atomic_write_bytes, atomic_write_json


def hardware() -> str:
    import torch

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    gpu = f", {torch.cuda.get_device_name(0)}" if torch.cuda.is_available() else ", no GPU"
    return f"{cpu}, {os.cpu_count()} cores, torch {torch.__version__} with {torch.get_num_threads()} threads{gpu}, python {platform.python_version()}"


def md_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    def cell(v: Any) -> str:
        if v is None:
            return "n/a"
        if isinstance(v, float):
            return f"{v:.3f}"
        return str(v)

    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" if k == 0 else "---:" for k in range(len(header))) + "|"]
    lines += ["| " + " | ".join(cell(v) for v in r) + " |" for r in rows]
    return "\n".join(lines)


def pct(v: float | None) -> str:
    return "n/a" if v is None or v != v else f"{100 * v:.0f}%"


class Report:
    """Sections of Markdown and one figure, written atomically at the end (or on ``save`` after each part)."""

    def __init__(self, out: str | Path, name: str, title: str, quick: bool) -> None:
        self.out, self.name, self.title, self.quick = Path(out), name, title, quick
        self.sections: list[str] = []
        self.data: dict[str, Any] = {}
        self.t0 = time.perf_counter()
        self.command = "tamp bench " + " ".join(shlex.quote(a) for a in sys.argv[2:]) if len(sys.argv) > 1 and sys.argv[1] == "bench" \
            else " ".join(shlex.quote(a) for a in sys.argv)
        self.out.mkdir(parents=True, exist_ok=True)

    def add(self, heading: str, text: str) -> None:
        self.sections.append(f"## {heading}\n\n{text.strip()}\n")

    def markdown(self) -> str:
        mode = "quick mode (small counts: a smoke test, not a result)" if self.quick else "full mode"
        head = [f"# {self.title}", "", f"- command: `{self.command}`", f"- hardware: {hardware()}",
                f"- {mode}; run time {time.perf_counter() - self.t0:.0f} s", f"- plot: `{self.name}.png`", ""]
        return "\n".join(head) + "\n" + "\n".join(self.sections)

    def save(self, fig=None) -> Path:
        md = self.out / f"{self.name}.md"
        atomic_write_bytes(md, self.markdown().encode())
        atomic_write_json(self.out / f"{self.name}.json", {"command": self.command, "quick": self.quick, "hardware": hardware(), **self.data})
        if fig is not None:
            buf = io.BytesIO()
            fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
            atomic_write_bytes(self.out / f"{self.name}.png", buf.getvalue())
            import matplotlib.pyplot as plt

            plt.close(fig)
        return md


def figure(ncols: int, width: float = 4.6, height: float = 3.4):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, ncols, figsize=(width * ncols, height), squeeze=False)
    return fig, list(axes[0])
