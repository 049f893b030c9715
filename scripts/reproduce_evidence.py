"""Re-run the evaluations behind evidence files and compare them, episode by episode, bit for bit.

    python scripts/reproduce_evidence.py table1_walk.json gait_hand_tuned_seed0.json
    python scripts/reproduce_evidence.py --readme      # the files the README's results table cites

Each file's command is the one its row of ``docs/evidence/README.md`` records (a
``scripts/evaluate.py`` command); it runs again with ``output=`` a temporary file, and every
per-episode row of the result (and of its baseline) must equal the stored one exactly. Prints one
line per file and exits 1 if any file differs.
"""
from __future__ import annotations

import argparse
import json
import re
import shlex
import subprocess
import sys
import tempfile
from pathlib import Path

from tqdm import tqdm

ROOT = Path(__file__).resolve().parents[1]
EVIDENCE = ROOT / "docs" / "evidence"
#: The per-episode evaluations that the README's results table cites for Table I, the gait table
#: and the learned CFV on rough ground.
README_FILES = ("table1_walk.json", "gait_hand_tuned_seed0.json", "rough9cm_train9cm_seed0_53000.json",
                "rough9cm_off_53000.json")


def recorded_command(name: str) -> list[str]:
    """The ``scripts/evaluate.py`` arguments recorded for ``name`` in the evidence index."""
    for line in (EVIDENCE / "README.md").read_text().splitlines():
        if line.startswith(f"| `{name}` |"):
            m = re.search(r"`\.venv/bin/python (scripts/evaluate\.py [^`]*)`", line)
            if m:
                return shlex.split(m.group(1))
    raise SystemExit(f"error: docs/evidence/README.md records no scripts/evaluate.py command for {name}")


def episodes(result: dict) -> dict[str, list]:
    out = {"episodes": result["episodes"]}
    if "baseline" in result:
        out["baseline"] = result["baseline"]["episodes"]
    return out


def differing(stored: dict, fresh: dict) -> dict[str, tuple[int, list[int]]]:
    """Per part (``episodes``, ``baseline``): its number of rows and the seeds whose rows differ."""
    new = episodes(fresh)
    out = {}
    for part, rows in episodes(stored).items():
        again = new.get(part, [])
        seeds = [a["seed"] for a, b in zip(rows, again) if a != b] + [r["seed"] for r in rows[len(again):]]
        out[part] = (len(rows), seeds)
    return out


def reproduce(name: str, tmp: Path) -> tuple[bool, str]:
    """Run ``name``'s recorded command again; ``(identical, one line saying how far)``."""
    args = [a for a in recorded_command(name) if not a.startswith("output=")]
    out = tmp / name
    proc = subprocess.run([sys.executable, *args, f"output={out}", f"hydra.run.dir={tmp / 'hydra'}"],
                          cwd=ROOT, capture_output=True, text=True)
    if proc.returncode != 0:
        return False, f"{name}: the command failed: {proc.stderr.strip().splitlines()[-1:]}"
    diff = differing(json.loads((EVIDENCE / name).read_text()), json.loads(out.read_text()))
    text = ", ".join(f"{part} {n - len(seeds)}/{n} identical" + (f" (seeds {seeds[:5]}...)" if seeds else "")
                     for part, (n, seeds) in diff.items())
    return not any(seeds for _, seeds in diff.values()), f"{name}: {text}"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("files", nargs="*", help="evidence file names in docs/evidence/")
    p.add_argument("--readme", action="store_true", help="also the files the README's results table cites")
    p.add_argument("--keep", help="write the fresh results into this folder (default: a temporary one)")
    a = p.parse_args()
    files = list(a.files) + (list(README_FILES) if a.readme else [])
    if not files:
        p.error("name evidence files or pass --readme")
    ok = True
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(a.keep or tmp)
        out.mkdir(parents=True, exist_ok=True)
        for name in tqdm(files, desc="evidence", unit="file"):
            same, line = reproduce(name, out)
            tqdm.write(("identical  " if same else "DIFFERENT  ") + line)
            ok &= same
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
