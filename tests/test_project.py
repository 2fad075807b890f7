"""The project's promises about itself: one CLI, README and CI in step, layers pointing down."""

import ast
import pathlib
import re
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_cli_help_lists_the_subcommands():
    out = subprocess.run([sys.executable, "-m", "app.cli", "--help"], cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout
    from app.cli import SUBCOMMANDS

    assert "bench" in SUBCOMMANDS
    for name in SUBCOMMANDS:
        assert re.search(rf"^\s+{name}\s", out, re.M), name


def test_readme_has_exactly_two_setup_commands_and_ci_runs_the_test_one():
    readme = (ROOT / "README.md").read_text()
    setup = readme.split("## Set up", 1)[1].split("\n## ", 1)[0]
    commands = re.findall(r"```bash\n(.*?)\n```", setup, re.DOTALL)
    assert len(commands) == 2 and all("\n" not in c for c in commands)
    install_and_start, install_and_test = commands
    assert install_and_start.startswith("pip install") and "knotfield serve" in install_and_start
    assert install_and_test.startswith("pip install") and "pytest" in install_and_test
    extracted = subprocess.run(
        ["awk", "/<!-- test command -->/ {getline; getline; print; exit}", "README.md"],
        cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()
    assert extracted == install_and_test
    assert "README.md" in (ROOT / ".ci" / "run").read_text()


def _imports(package: str) -> set[str]:
    found = set()
    for path in (ROOT / package).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                found.update(alias.name.split(".")[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                found.add(node.module.split(".")[0])
    return found


def test_dependencies_point_downwards_only():
    assert not _imports("field") & {"viser", "robots", "app", "mujoco", "pinocchio", "matplotlib"}
    assert not _imports("robots") & {"viser", "app"}


def test_default_bind_address_is_loopback():
    dockerfile = (ROOT / "Dockerfile").read_text()
    assert "0.0.0.0" in dockerfile  # the container is where all interfaces are intended
    for path in (ROOT / "app").rglob("*.py"):
        source = path.read_text()
        assert not re.search(r"default\s*=\s*['\"]0\.0\.0\.0['\"]", source), path


def test_readme_python_examples_run():
    readme = (ROOT / "README.md").read_text()
    snippets = re.findall(r"```python\n(.*?)\n```", readme, re.DOTALL)
    assert len(snippets) >= 2
    for snippet in snippets:
        exec(compile(snippet, "README.md", "exec"), {})
