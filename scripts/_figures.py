"""What the figure scripts share: the runs they read and how they write the figure."""

from __future__ import annotations

from pathlib import Path


def labelled_runs(specs: list[str]) -> list[tuple[str, object]]:
    """``label=<run dir or .ckpt>`` items -> ``(label, trained module)`` (a run dir: its last.ckpt)."""
    from depth360.inference import load_model

    runs = []
    for spec in specs:
        label, sep, path = spec.partition("=")
        if not sep:
            raise SystemExit(f"--run: expected label=<run dir or checkpoint>, got {spec!r}")
        p = Path(path)
        runs.append((label, load_model(p if p.suffix == ".ckpt" else p / "checkpoints" / "last.ckpt")))
    return runs


def save(fig, out: str | Path) -> None:
    """Lay the figure out and write it (parent folders made)."""
    fig.tight_layout()
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")
