"""The README's examples are run as written (the fmpy habit): every `smsi design`, `smsi scenarios` and
`smsi validate` line in a ```sh block must exit 0, run in a scratch folder (what they write stays out of
the checkout) that sees the checkout's ssp/ as the README's paths assume."""
from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parent.parent / "README.md"


def example_lines():
    blocks = re.findall(r"```sh\n(.*?)```", README.read_text(), flags=re.S)
    return [line.strip() for block in blocks for line in block.splitlines()
            if re.match(r"smsi (design|scenarios|validate)\b", line.strip())]


def test_readme_has_examples():
    assert len(example_lines()) >= 5


@pytest.mark.parametrize("line", example_lines())
def test_readme_example_runs(line, fmu_dir, tmp_path):
    env = dict(os.environ, SMSI_FMU_DIR=str(fmu_dir))
    (tmp_path / "ssp").symlink_to(README.parent / "ssp", target_is_directory=True)
    args = shlex.split(line)[1:]
    out = subprocess.run([sys.executable, "-m", "smsi.orchestrate.cli", *args], capture_output=True, text=True,
                         cwd=tmp_path, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip()
