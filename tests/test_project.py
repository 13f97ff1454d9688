"""Project-level contracts: the README's commands, the CI script, the import rules."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    quick = text.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```sh\n(.+?)\n```", quick)


def test_readme_has_two_quick_start_commands():
    cmds = _readme_commands()
    assert len(cmds) == 2, cmds
    assert cmds[0].endswith("armik demo")
    assert "pytest" in cmds[1]


def test_ci_runs_exactly_the_readme_test_command():
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    marker = next(i for i, line in enumerate(ci) if "README-TEST-COMMAND" in line)
    assert ci[marker + 1].strip() == _readme_commands()[1]


def test_pure_packages_import_no_io_libraries():
    code = (
        "import sys, armik, armik.core, armik.anim, armik.model, armik.skin\n"
        "import pkgutil, importlib\n"
        "for pkg in (armik.core, armik.anim, armik.model, armik.skin):\n"
        "    for m in pkgutil.iter_modules(pkg.__path__):\n"
        "        importlib.import_module(pkg.__name__ + '.' + m.name)\n"
        "bad = [m for m in ('pygame', 'OpenGL', 'serial', 'dynamixel_sdk', 'imgui_bundle')"
        " if m in sys.modules]\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT
    )
    assert out.stdout.strip() == "", f"pure packages pulled in {out.stdout.strip()}"


def test_sim_imports_nothing_from_armik():
    offenders = []
    for path in (ROOT / "sim").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            if any(n == "armik" or n.startswith("armik.") for n in names):
                offenders.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert offenders == []


def test_readme_library_example_runs_and_converges():
    text = (ROOT / "README.md").read_text()
    code = re.search(r"```python\n(.+?)\n```", text, flags=re.S).group(1)
    scope: dict[str, object] = {}
    exec(compile(code, "README.md", "exec"), scope)
    res = scope["res"]
    assert res.converged and res.error < 1e-6
    assert scope["J"].shape == (3, 3)


def _pyproject() -> dict:
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover
        import tomli as tomllib
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_video_export_is_in_the_default_install():
    project = _pyproject()["project"]
    names = {re.split(r"[<>=!~; \[]", d, maxsplit=1)[0].lower() for d in project["dependencies"]}
    assert {"imageio", "imageio-ffmpeg"} <= names
    # the old extra stays, so `pip install -e ".[test,video]"` keeps working
    assert project["optional-dependencies"]["video"] == []


def test_ci_runs_mypy_strict_on_the_pure_packages():
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert "python3 -m mypy armik sim" in ci
    cfg = _pyproject()
    assert any(d.startswith("mypy") for d in cfg["project"]["optional-dependencies"]["test"])
    strict = [o for o in cfg["tool"]["mypy"]["overrides"] if o.get("disallow_untyped_defs")]
    assert len(strict) == 1 and {"armik.core.*", "armik.anim.*", "armik.model.*"} <= set(
        strict[0]["module"])
    assert "strict" not in strict[0]  # per-module `strict` would make every module strict


def test_the_suite_takes_two_workers_a_core_only_when_the_host_has_one_to_spare():
    import importlib.util

    # by path: the module name "conftest" is whichever conftest.py a worker imported first
    spec = importlib.util.spec_from_file_location("suite_conftest", ROOT / "tests" / "conftest.py")
    assert spec is not None and spec.loader is not None
    suite = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(suite)
    auto_workers = suite.auto_workers

    assert auto_workers(2, 0.0) == 4 and auto_workers(2, 1.4) == 4  # idle 2-core machine
    assert auto_workers(2, 1.5) == 2 and auto_workers(2, 7.0) == 2  # hogs or another suite
    assert auto_workers(1, 0.2) == 2 and auto_workers(1, 0.6) == 1
    assert auto_workers(16, 0.0) == 4 and auto_workers(16, 20.0) == 2
