"""The README's kernel example runs as printed, and its command lines name real commands and targets."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")


def test_the_kernel_example_runs() -> None:
    blocks = re.findall(r"```python\n(.*?)```", README, flags=re.DOTALL)
    assert blocks, "the README has no Python example"
    for block in blocks:
        exec(compile(block, "README.md", "exec"), {})  # noqa: S102 - the README's own example


def test_the_commands_it_shows_exist() -> None:
    makefile = (ROOT / "Makefile").read_text(encoding="utf-8")
    for target in set(re.findall(r"`make (\w+)`", README)):
        assert re.search(rf"^{target}:", makefile, flags=re.MULTILINE), f"make {target} is in the README only"
    commands = set(re.findall(r"^knotwork (\w+)", README, flags=re.MULTILINE))
    assert {"convert", "info", "verify", "serve", "worker"} <= commands
    for command in commands:
        result = subprocess.run([sys.executable, "-m", "service.cli", command, "--help"], capture_output=True,
                                text=True, timeout=120, cwd=ROOT)
        assert result.returncode == 0, f"knotwork {command} --help failed: {result.stderr}"
