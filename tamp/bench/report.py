"""What every benchmark writes: ``<out>/<name>.md`` (tables, the command, the hardware), ``<name>.png``, ``<name>.svg`` and ``<name>.json``.

``python -m tamp.bench.report [ROOT] [DOCS]`` collects the full-mode reports
under ROOT (default ``runs/bench``) into ``DOCS/results.md`` (default
``docs``), with each plot copied as ``DOCS/results/<name>.svg`` (text, so it
can live in git).
"""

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

    def add(self, heading: str, text: str) -> None:
        self.sections.append(f"## {heading}\n\n{text.strip()}\n")

    def markdown(self) -> str:
        mode = "quick mode (small counts: a smoke test, not a result)" if self.quick else "full mode"
        head = [f"# {self.title}", "", f"- command: `{self.command}`", f"- hardware: {hardware()}",
                f"- {mode}; run time {time.perf_counter() - self.t0:.0f} s", f"- plot: `{self.name}.png`", ""]
        return "\n".join(head) + "\n" + "\n".join(self.sections)

    def save(self, fig=None) -> Path:
        self.out.mkdir(parents=True, exist_ok=True)  # only now: a run that fails early leaves no empty folder
        md = self.out / f"{self.name}.md"
        atomic_write_bytes(md, self.markdown().encode())
        atomic_write_json(self.out / f"{self.name}.json", {"command": self.command, "quick": self.quick, "hardware": hardware(), **self.data})
        if fig is not None:
            for fmt in ("png", "svg"):
                buf = io.BytesIO()
                fig.savefig(buf, format=fmt, dpi=110, bbox_inches="tight", **({"metadata": {"Date": None}} if fmt == "svg" else {}))
                atomic_write_bytes(self.out / f"{self.name}.{fmt}", buf.getvalue())
            import matplotlib.pyplot as plt

            plt.close(fig)
        return md


def figure(ncols: int, width: float = 4.6, height: float = 3.4, nrows: int = 1):
    """A figure and its axes as one flat list (row by row)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(nrows, ncols, figsize=(width * ncols, height * nrows), squeeze=False)
    fig.set_layout_engine("tight")
    return fig, [a for row in axes for a in row]


ORDER = ("f1", "planning", "generalisation", "speed")
INTRO = """# Results

Full-mode results of `tamp bench`, one section per benchmark, each with the
command that regenerates every number in it and the hardware it ran on.
Assembled by `python -m tamp.bench.report runs/bench docs` from the reports the
commands wrote (`runs/bench/<name>/<name>.md`); the plots are the same figures
as the PNGs, saved as SVG.
"""


# What the figures mean, for docs/results.md (no numbers here: those come from the reports).
NOTES = {
    "f1": """The full recipe gives every row the first shipped checkpoint's budget (6,000 transitions, 30 epochs), and the
last column of the F1 table says whether each row's validation curve had plateaued by its end (the curves are the
plot's right panel); a row still rising is not yet converged, and its place in the order may change with a longer
recipe (`--epochs`). Some rows' training times include time shared with other runs on the same two cores.""",
    "planning": """Goals come from random skill sequences in seeded test scenes, so every goal is achievable; success is read from
the simulator's ground truth after execution, never from the model. In the model-against-model rows, `ergnn` and
`erdt-mlp-dyn` were trained with the earlier table recipe (6,000 carried transitions, 30 epochs; into `runs/ergnn-table`
and `runs/mlpdyn-table`), while the shipped `erdt-table` has three times the data, a third of it `--no-carry`; its model
card has both recipes and the F1 of all three.""",
    "generalisation": """Each variation changes one thing against the training distribution and uses the shipped checkpoints
unchanged. The shelf model was trained on two-board shelves only; four and six boards add fixtures and lower the headroom.""",
    "speed": """The physics planner is privileged (it simulates the true scene) and still fails some plans at execution: it
judges each candidate in a planning copy of the scene put back into the observed poses at rest, and when an outcome is
marginal (a push that barely reaches contact, a placement near an edge) the executed step does not repeat what the copy
showed.""",
}


def collect(root: str | Path = "runs/bench", docs: str | Path = "docs") -> Path:
    """Assemble ``docs/results.md`` from the full-mode reports under ``root``; a quick-mode or missing report is an error."""
    import json

    root, docs = Path(root), Path(docs)
    parts = [INTRO]
    summary = _summary(root)
    if summary:
        parts.append("## At a glance\n\n" + "\n".join(f"- {line}" for line in summary) + "\n")
    (docs / "results").mkdir(parents=True, exist_ok=True)
    for name in ORDER:
        md, js, svg = root / name / f"{name}.md", root / name / f"{name}.json", root / name / f"{name}.svg"
        for f in (md, js, svg):
            if not f.exists():
                raise FileNotFoundError(f"{f}: missing; run `tamp bench {name} --out {root / name}` first")

        if json.loads(js.read_text()).get("quick"):
            raise ValueError(f"{js}: a --quick report; docs/results.md takes full-mode results only")
        text = md.read_text().replace(f"- plot: `{name}.png`", f"- plot: ![{name}](results/{name}.svg)")
        lines = [("#" + ln) if ln.startswith("#") else ln for ln in text.splitlines()]  # one level down: "# Title" -> "## Title"
        parts.append("\n".join(lines).rstrip()
                     + f"\n\n### Reading it\n\n{NOTES[name]}")
        atomic_write_bytes(docs / "results" / f"{name}.svg", svg.read_bytes())
    out = docs / "results.md"
    atomic_write_bytes(out, ("\n\n".join(parts).rstrip() + "\n").encode())
    return out


def _summary(root: Path) -> list[str]:
    """Headline figures read from the reports' JSON (so they are regenerated with them)."""
    import json

    def load(name: str) -> dict[str, Any] | None:
        f = root / name / f"{name}.json"
        return json.loads(f.read_text()) if f.exists() else None

    out = []
    sp = load("speed")
    if sp:
        out.append(f"Latent planner vs physics in the loop at equal candidates: {sp['ratio']:.0f}x faster per plan, success "
                   f"{pct(sp['latent_success'])} vs {pct(sp['physics_success'])} (speed).")
    pl = load("planning")
    if pl and pl.get("by_steps"):
        out.append("Planning success, fast executors: " + ", ".join(f"{r['domain']} {r['steps']}-step {pct(r['success'])}" for r in pl["by_steps"])
                   + " (planning).")
    if pl and pl.get("reachability"):
        arm = [r for r in pl["reachability"] if r.get("goals") == "arm"]
        if arm:
            out.append("Franka Panda closed loop, arm-achievable goals: " + ", ".join(
                f"{r['domain']} {r['steps']}-step {pct(r['success'])}" for r in arm) + " (planning).")
    f1 = load("f1")
    if f1:
        best = max(f1["rows"], key=lambda r: r["prediction_f1"])
        out.append(f"F1 bench recipe: best prediction F1 {best['prediction_f1']:.3f} ({best['row']}); "
                   + ", ".join(f"{r['row']} {r['prediction_f1']:.3f}" for r in f1["rows"]) + " (f1).")
    ge = load("generalisation")
    if ge:
        out.append("Generalisation, 1-step success: " + "; ".join(f"{r['variation']} {pct(r['planning_success'])}" for r in ge["rows"])
                   + " (generalisation).")
    return out


if __name__ == "__main__":
    print(f"wrote {collect(*sys.argv[1:3])}")
