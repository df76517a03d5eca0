"""The layering of docs/architecture.md, checked in fresh interpreters.

Each layer is imported alone in a new Python process and the project modules (and heavy
libraries) it pulled in are compared with what the layers below it may use: the engine never
loads Panel, Bokeh, HoloViews or the dashboard; the model never loads numba; and no subpackage
imports one above it, so there is no cycle between subpackages.
"""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import hypoid

#: Each layer, bottom first, with the layers it may import.
LAYERS = {
    "model": set(),
    "numerics": {"model"},
    "solve": {"model", "numerics"},
    "analysis": {"model", "numerics", "solve"},
    "studies": {"model", "numerics", "solve", "analysis"},
    "reporting": {"model", "numerics", "solve", "analysis"},
    "cli": {"model", "numerics", "solve", "analysis", "studies", "reporting"},
    "components": {"model", "numerics", "solve", "analysis", "studies", "reporting", "cli"},
}
ENGINE = ("model", "numerics", "solve", "analysis")
UI_LIBRARIES = ("panel", "bokeh", "holoviews")
PACKAGE = Path(hypoid.__file__).parent


def project_modules() -> list[str]:
    """Every module of the installed package, the dashboard included."""
    names = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path.stem == "__main__":  # runs the command line when imported
            continue
        parts = list(path.relative_to(PACKAGE).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        names.append(".".join(["hypoid", *parts]))
    comp = Path(hypoid.components.__file__).parent
    for path in sorted(comp.glob("*.py")):
        names.append("hypoid.components" + ("" if path.stem == "__init__" else f".{path.stem}"))
    return names


def _import_code(modules: list[str]) -> str:
    return (
        "import importlib, json, sys\n"
        f"for m in {modules!r}: importlib.import_module(m)\n"
        "print(json.dumps(sorted(k for k in sys.modules if k == 'hypoid' or k.startswith('hypoid.')"
        " or k.split('.')[0] in ('panel', 'bokeh', 'holoviews', 'numba', 'components'))))\n"
    )


def loaded_by_each(groups: list[list[str]]) -> list[set]:
    """Import each group of ``modules`` in its own fresh interpreter, all interpreters at once (an
    import is single-threaded: they share the cores); per group, the project and UI modules then
    loaded."""
    procs = [subprocess.Popen([sys.executable, "-c", _import_code(modules)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for modules in groups]
    found = []
    for proc in procs:
        out, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
        found.append(set(json.loads(out.strip().splitlines()[-1])))
    return found


def loaded_by(modules: list[str]) -> set:
    """Import ``modules`` in a fresh interpreter; report the project and UI modules now loaded."""
    return loaded_by_each([modules])[0]


def layer_of(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in LAYERS else None


@pytest.fixture(scope="module")
def by_layer() -> dict:
    mods = project_modules()
    return dict(zip(LAYERS, loaded_by_each([[m for m in mods if layer_of(m) == layer] for layer in LAYERS])))


def test_every_module_belongs_to_a_layer():
    loose = [m for m in project_modules() if layer_of(m) is None
             and m not in ("hypoid", "hypoid._version", "hypoid._numba_cache")]
    assert loose == []


@pytest.mark.parametrize("layer", list(LAYERS))
def test_a_layer_imports_only_the_layers_below_it(by_layer, layer):
    reached = {layer_of(m) for m in by_layer[layer]} - {None, layer}
    assert reached <= LAYERS[layer], f"{layer} pulls in {sorted(reached - LAYERS[layer])}"


@pytest.mark.parametrize("layer", ENGINE)
def test_the_engine_loads_no_ui_library(by_layer, layer):
    ui = sorted(m for m in by_layer[layer] if m.split(".")[0] in UI_LIBRARIES or m.startswith("hypoid.components")
                or m.split(".")[0] == "components")
    assert ui == []


def test_the_model_loads_no_numba(by_layer):
    assert not any(m.split(".")[0] == "numba" for m in by_layer["model"])
    assert "hypoid.numerics" not in by_layer["model"]


def test_the_wheel_installs_only_the_hypoid_package(tmp_path):
    """The dashboard's folder ships as hypoid.components, never as a top-level ``components``."""
    import zipfile

    root = PACKAGE.parent
    if not (root / "pyproject.toml").is_file():
        pytest.skip("not a source checkout")
    # a copy: setuptools writes build/ and *.egg-info into the tree it builds
    src = tmp_path / "src"
    shutil.copytree(root, src, ignore=shutil.ignore_patterns(".git", ".venv", "build", "*.egg-info", "__pycache__",
                                                             ".pytest_cache", ".hypothesis", "benchmarks"))
    out = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "--disable-pip-version-check",
                          "-w", str(tmp_path), str(src)], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    (wheel,) = tmp_path.glob("hypoid-*.whl")
    tops = {name.split("/")[0] for name in zipfile.ZipFile(wheel).namelist()}
    assert {t for t in tops if not t.endswith(".dist-info")} == {"hypoid"}
    names = set(zipfile.ZipFile(wheel).namelist())
    assert {"hypoid/components/dashboard.py", "hypoid/components/serve.py", "hypoid/numerics/equation.py",
            "hypoid/data/table2.csv"} <= names


def test_import_hypoid_alone_loads_no_layer():
    assert loaded_by(["hypoid"]) == {"hypoid", "hypoid._version"}


def test_the_cli_parser_loads_no_ui_library():
    # ``hypoid --help`` builds every subcommand's parser, ``serve`` included
    mods = set().union(*loaded_by_each([["hypoid.cli.main"], ["hypoid.components.serve"]]))
    code = "from hypoid.cli.main import build_parser; build_parser()"
    out = subprocess.run([sys.executable, "-c", code + "; import sys; print(sorted(k for k in sys.modules if "
                          "k.split('.')[0] in ('panel', 'bokeh', 'holoviews')))"], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
    assert not any(m.split(".")[0] in UI_LIBRARIES for m in mods)
