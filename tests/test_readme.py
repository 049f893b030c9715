"""The README as printed: its Python API snippet runs, and every command it prints uses the
project's environment (``.venv/bin/python``, its Ray CLI ``.venv/bin/ray``) or is one of the two
``make`` entry points."""
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def blocks(lang: str) -> list[str]:
    return re.findall(rf"^```{lang}\n(.*?)^```", README, flags=re.S | re.M)


def test_python_api_snippet_runs():
    (snippet,) = blocks("python")
    proc = subprocess.run([sys.executable, "-c", snippet], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "hand_tuned" in proc.stdout


def test_commands_use_the_venv():
    commands = [l for b in blocks("bash") for l in b.splitlines() if l.strip()]
    commands += [c for c in re.findall(r"`([^`\n]+)`", README) if re.search(r"\bpython\b|scripts/\S+\.py ", c)]
    assert commands
    for c in commands:
        assert c == ".venv/bin/python" or c.startswith((".venv/bin/python ", ".venv/bin/ray ", "make ")), c
    assert "source .venv/bin/activate" in README
