"""The packages' public names: each resolves to the object of its module, and importing a package is cheap."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest

PACKAGES = ("lambda_exu", "control", "studies")


@pytest.mark.parametrize("package", PACKAGES)
def test_every_public_name_is_its_modules_object(package):
    pkg = importlib.import_module(package)
    assert 5 <= len(pkg.__all__) <= 12
    for name in pkg.__all__:
        obj = getattr(pkg, name)
        module = importlib.import_module(pkg._EXPORTS[name])
        assert obj is getattr(module, name), name
        assert name in dir(pkg)
    with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
        pkg.nonexistent  # noqa: B018


def test_importing_the_packages_does_not_import_exudyn_or_sympy():
    code = ("import sys, lambda_exu, control, studies; "
            "print(','.join(m for m in ('exudyn', 'sympy', 'scipy') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == ""


@pytest.mark.slow
def test_the_readme_python_example_runs_and_tracks():
    import re
    from pathlib import Path

    import numpy as np

    text = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    section = text.split("### From Python", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    env: dict = {}
    exec(compile(code, "README.md", "exec"), env)  # noqa: S102 - the README's own example
    res, traj = env["res"], env["traj"]
    x_d = np.array([traj.sample(t)[0] for t in res.t])
    # the flexible controller on line-fast: within the paper's 1 % NRMSE of the 0.20 m path
    assert np.sqrt(np.mean(np.sum((res["E"] - x_d) ** 2, axis=1))) / 0.2 < 0.01
