"""The README's Python example runs as written and its quickstart commands are the ones CI uses."""

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_example_runs():
    text = README.read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks, "README has no python example"
    ns: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), ns)  # noqa: S102 - our own README
    cmd = ns["cmd"]
    assert cmd.fallback is None
    assert np.all(np.isfinite(cmd.q_d)) and cmd.q_d.shape == (7,)


def test_quickstart_commands():
    text = README.read_text()
    assert "pip install . && mpic reproduce" in text
    assert "pip install '.[test]' && pytest" in text
    ci = (README.parent / ".ci" / "run").read_text()
    assert "pip install '.[test]' && pytest" in ci


def test_readme_terms_example_runs_after_the_first():
    text = README.read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    ns: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), ns)  # noqa: S102 - our own README
    exec(compile(blocks[1], "README.md", "exec"), ns)  # noqa: S102
    mpc = ns["mpc"]
    labels = mpc.ocp.constraint_labels()
    assert "F_task[2] >= -8" in labels and labels[-1].startswith("half_space: n.p <=")
    assert mpc.ocp.terms[1].frame is not None
