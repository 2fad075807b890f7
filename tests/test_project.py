"""The project's promises about itself: one CLI, README and CI in step, layers pointing down."""

import ast
import pathlib
import re
import subprocess
import sys
import tomllib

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


# Distribution -> the top-level modules it installs, where they differ from its (normalised) name.
MODULES_OF = {"pin": {"pinocchio"}, "pin-pink": {"pink"}, "py-trees": {"py_trees"},
              "matplotlib": {"matplotlib", "mpl_toolkits"}}
# Extra -> where in the tree its modules may be imported (the one command or backend that needs it).
EXTRA_SCOPES = {"bench": ("app/bench/",), "browser": ("app/screenshot.py", "app/share/video.py"),
                "nao": ("robots/backends/naoqi.py",)}
OUR_PACKAGES = ("field", "robots", "app")


def _third_party_imports() -> dict[str, set[str]]:
    """Top-level third-party module -> the files (relative to the root) of field/, robots/, app/ importing it."""
    found: dict[str, set[str]] = {}
    for package in OUR_PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.Import):
                    names = [alias.name for alias in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names = [node.module]
                else:
                    continue
                for name in names:
                    top = name.split(".")[0]
                    if top not in sys.stdlib_module_names and top not in OUR_PACKAGES:
                        found.setdefault(top, set()).add(path.relative_to(ROOT).as_posix())
    return found


def _modules(requirements: list[str]) -> dict[str, str]:
    """Module -> distribution for requirement strings such as ``dask[distributed]>=2024.1``."""
    modules = {}
    for requirement in requirements:
        dist = re.match(r"[A-Za-z0-9._-]+", requirement).group(0).lower()
        if dist == "knotfield":
            continue
        for module in MODULES_OF.get(dist, {dist.replace("-", "_")}):
            modules[module] = dist
    return modules


def test_every_third_party_import_is_declared_and_every_runtime_dependency_imported():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    runtime = _modules(project["dependencies"])
    extras = {name: _modules(requirements) for name, requirements in project["optional-dependencies"].items()}
    imported = _third_party_imports()
    assert {"numpy", "pinocchio", "mujoco"} <= set(imported)  # the scan sees the tree

    undeclared, misplaced = [], []
    for module, files in sorted(imported.items()):
        if module in runtime:
            continue
        homes = [name for name, modules in extras.items() if module in modules and name in EXTRA_SCOPES]
        if not homes:
            undeclared.append(f"{module} (imported by {', '.join(sorted(files))})")
            continue
        scopes = [prefix for name in homes for prefix in EXTRA_SCOPES[name]]
        outside = sorted(f for f in files if not f.startswith(tuple(scopes)))
        if outside:
            misplaced.append(f"{module} (extra {'/'.join(homes)}) imported by {', '.join(outside)}")
    assert not undeclared, f"imported but not declared in pyproject.toml: {undeclared}"
    assert not misplaced, f"a module of an optional extra imported where that extra is not required: {misplaced}"

    unused = sorted(f"{dist} (module {module})" for module, dist in runtime.items() if module not in imported)
    assert not unused, f"runtime dependencies that nothing in field/, robots/, app/ imports: {unused}"
    # The test extra installs every other extra: the suite needs them all.
    assert set(EXTRA_SCOPES) <= set(re.search(r"knotfield\[(.*?)\]", " ".join(
        project["optional-dependencies"]["test"])).group(1).split(","))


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
