"""The public Python API: what `import flexmotion` offers, and the rules that keep the library
usable on its own (issue 11): every public name resolves and is documented, every module says
what it exports, the configuration is translated only by the loaders, no module reaches into
another's private names, and the command line holds no computation."""

import ast
import importlib
import inspect
import pkgutil
import re
from pathlib import Path

import pytest

import flexmotion

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "flexmotion"
EXAMPLES = ROOT / "examples"
PACKAGES = ("flexmotion", "flexmotion.gantry", "flexmotion.arm", "flexmotion.studies", "flexmotion.beam",
            "flexmotion.io", "flexmotion.errors", "flexmotion.blas")


def modules():
    """Every module of the package but the command line's and __main__."""
    names = ["flexmotion"]
    for info in pkgutil.walk_packages(flexmotion.__path__, "flexmotion."):
        if not (info.name.endswith("__main__") or info.name.startswith("flexmotion.cli")):
            names.append(info.name)
    return names


def source_files():
    return sorted(SRC.rglob("*.py"))


def test_subpackages_are_attributes_of_the_package():
    import flexmotion as fm
    for name in ("gantry", "arm", "studies", "beam", "io", "plots", "errors", "blas"):
        assert inspect.ismodule(getattr(fm, name)), name
    with pytest.raises(AttributeError):
        fm.no_such_thing  # noqa: B018


@pytest.mark.parametrize("module", modules())
def test_every_module_declares_what_it_exports(module):
    mod = importlib.import_module(module)
    assert isinstance(getattr(mod, "__all__", None), list), f"{module} has no __all__"
    assert len(set(mod.__all__)) == len(mod.__all__), f"{module}.__all__ repeats a name"
    for name in mod.__all__:
        assert hasattr(mod, name), f"{module}.__all__ names {name!r}, which it does not define"
    assert (mod.__doc__ or "").strip(), f"{module} has no docstring"


@pytest.mark.parametrize("package", PACKAGES)
def test_public_names_are_documented(package):
    mod = importlib.import_module(package)
    for name in mod.__all__:
        obj = getattr(mod, name)
        if inspect.isclass(obj) or inspect.isfunction(obj) or inspect.ismodule(obj):
            assert (obj.__doc__ or "").strip(), f"{package}.{name} has no docstring"


@pytest.mark.parametrize("package", ("flexmotion.gantry", "flexmotion.arm"))
def test_public_functions_document_their_parameters(package):
    """numpydoc: each public function with parameters has a Parameters section naming them all
    (their units are stated there; read by a person, not by this test)."""
    mod = importlib.import_module(package)
    for name in mod.__all__:
        obj = getattr(mod, name)
        if not inspect.isfunction(obj):
            continue
        params = [p for p in inspect.signature(obj).parameters if p not in ("self", "cls")]
        doc = obj.__doc__ or ""
        if params:
            assert "Parameters\n" in doc, f"{package}.{name} has no Parameters section"
            section = doc.split("Parameters", 1)[1]
            # a parameter line names it, alone or among others: "start, end : array_like"
            missing = [p for p in params if not re.search(rf"^\s*(\*{{0,2}}\w+,\s*)*\*{{0,2}}{p}\b", section, re.M)]
            assert not missing, f"{package}.{name}: parameters not documented: {missing}"


def _imports(path: Path):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            yield node.module or "", node.level, [a.name for a in node.names]
        elif isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, 0, []


def test_no_private_name_is_imported_across_modules():
    found = []
    for path in source_files():
        for module, _level, names in _imports(path):
            if module == "__future__":
                continue
            private = [n for n in names if n.startswith("_") and n != "__version__"]
            found += [f"{path.relative_to(SRC)}: {module}.{n}" for n in private]
    assert not found, "private names imported from another module:\n" + "\n".join(found)


def test_the_configuration_is_translated_only_in_io_and_the_command_line():
    """No computation module imports a config schema: the loaders (io) hand domain objects on."""
    found = []
    for path in source_files():
        rel = path.relative_to(SRC)
        if rel.parts[0] in ("io", "cli") or rel.name == "__init__.py" and len(rel.parts) == 1:
            continue
        for module, _level, _names in _imports(path):
            if re.search(r"(^|\.)(gantry_config|arm_config|schema)$", module):
                found.append(f"{rel}: {module}")
    assert not found, "computation modules importing a configuration schema:\n" + "\n".join(found)


def test_the_command_line_holds_no_computation():
    """The commands parse options, call the library and print: no numerics imported there."""
    found = []
    for path in sorted((SRC / "cli").glob("*.py")):
        for module, _level, _names in _imports(path):
            if module.split(".")[0] in ("numpy", "scipy", "casadi"):
                found.append(f"cli/{path.name}: {module}")
    assert not found, "\n".join(found)


@pytest.mark.parametrize("example, kind", [("gantry_chip_mounter.toml", "GantryCase"),
                                           ("gantry_chip_mounter_linear.toml", "GantryCase"),
                                           ("arm_paper.toml", "ArmCase"), ("arm_three_link.toml", "ArmCase")])
def test_load_returns_the_machine_of_the_file(example, kind):
    case = flexmotion.load(EXAMPLES / example)
    assert type(case).__name__ == kind
    package = flexmotion.gantry if kind == "GantryCase" else flexmotion.arm
    assert isinstance(case, getattr(package, kind))


def test_load_refuses_a_file_of_no_machine(tmp_path):
    f = tmp_path / "x.toml"
    f.write_text('title = "x"\n')
    with pytest.raises(flexmotion.InputError, match=r"x\.toml: neither \[beam\] .* nor \[\[links\]\]"):
        flexmotion.load(f)
    f.write_text("[beam]\n[[links]]\n")
    with pytest.raises(flexmotion.InputError, match=r"both \[beam\] and \[\[links\]\]"):
        flexmotion.load(f)


def _public_only(code: str, where: str) -> list[str]:
    """Imports in user code that reach past the public API: a module path below flexmotion.gantry
    or flexmotion.arm, or a name not in the __all__ of what it is imported from."""
    bad = []
    for node in ast.walk(ast.parse(code)):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("flexmotion"):
            mod = importlib.import_module(node.module)
            if node.module.count(".") > 1:
                bad.append(f"{where}: from {node.module} import ...")
            bad += [f"{where}: {node.module}.{a.name}" for a in node.names if a.name not in mod.__all__]
        elif isinstance(node, ast.Import):
            bad += [f"{where}: import {a.name}" for a in node.names
                    if a.name.startswith("flexmotion") and a.name.count(".") > 1]
    return bad


def test_examples_and_guide_use_only_the_public_api():
    from test_guide import GUIDE, python_blocks
    bad = []
    for path in sorted(EXAMPLES.glob("*.py")):
        bad += _public_only(path.read_text(encoding="utf-8"), path.name)
    for page in sorted(GUIDE.glob("*.md")):
        bad += _public_only(python_blocks(page), page.name)
    bad += _public_only(python_blocks(ROOT / "README.md"), "README.md")
    assert not bad, "\n".join(bad)
