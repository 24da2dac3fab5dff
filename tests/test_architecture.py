"""The architecture's rules, checked from the code's imports (see docs/architecture.md).

Every module of the four packages is parsed (not imported); an import inside a function
counts like one at the top, one under ``if TYPE_CHECKING:`` does not (it never runs).
``from a import b`` is an import of the module ``a.b`` where that exists, else of ``a``.
A module belongs to the longest layer name that prefixes it.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("hpcommon", "hprnnpb", "nao_observe_env", "benchmarks")

_HP = ("hprnnpb.nn", "hprnnpb.data", "hprnnpb.inference", "hprnnpb.evaluation")
_NAO = (
    "nao_observe_env.geometry",
    "nao_observe_env.sim",
    "nao_observe_env.vision",
    "nao_observe_env.envs",
    "nao_observe_env.wrappers",
    "nao_observe_env.policies",
    "nao_observe_env.training",
    "nao_observe_env.cli",
)
_ALL_HP = (
    "hprnnpb",
    "hprnnpb.paper",
    *_HP,
    "hprnnpb.training",
    "hprnnpb.io",
    "hprnnpb.baselines",
    "hprnnpb.cli",
)

#: The layers of the project and what each may import of the project (besides itself).
#: The subpackages' ``__init__`` docstrings say the same in words.
ALLOWED: dict[str, tuple[str, ...]] = {
    "hpcommon": (),
    "hprnnpb.paper": (),
    "hprnnpb.nn": ("hprnnpb.paper", "hpcommon"),
    "hprnnpb.data": ("hpcommon",),
    "hprnnpb.inference": ("hprnnpb.nn", "hprnnpb.data", "hprnnpb.paper", "hpcommon"),
    "hprnnpb.evaluation": (*_HP[:3], "hprnnpb.paper", "hpcommon"),
    "hprnnpb.training": (*_HP, "hprnnpb.paper", "hpcommon"),
    "hprnnpb.io": ("hprnnpb.nn", "hprnnpb.data", "hprnnpb.training", "hprnnpb.paper", "hpcommon"),
    "hprnnpb.baselines": (*_HP, "hprnnpb.training", "hprnnpb.io", "hprnnpb.paper", "hpcommon"),
    "hprnnpb.cli": (*_ALL_HP, "hpcommon"),
    "hprnnpb": (*_ALL_HP, "hpcommon"),  # the package's own exports and re-export modules
    "nao_observe_env.geometry": ("hpcommon",),
    "nao_observe_env.sim": ("nao_observe_env.geometry", "hpcommon"),
    "nao_observe_env.vision": ("nao_observe_env.geometry", "hpcommon"),
    "nao_observe_env.envs": (*_NAO[:3], "hpcommon"),
    "nao_observe_env.wrappers": (*_NAO[:4], *_ALL_HP, "hpcommon"),
    "nao_observe_env.policies": (*_NAO[:5], "hpcommon"),
    "nao_observe_env.training": ("nao_observe_env", *_NAO, *_ALL_HP, "hpcommon"),
    "nao_observe_env.cli": ("nao_observe_env", *_NAO, *_ALL_HP, "hpcommon"),
    "nao_observe_env": (*_NAO[:4], "nao_observe_env.policies", "hpcommon"),
    "benchmarks.common": ("nao_observe_env", *_NAO, *_ALL_HP, "hpcommon"),
    "benchmarks.paper": ("benchmarks.common", "nao_observe_env", *_NAO, *_ALL_HP, "hpcommon"),
    "benchmarks.sweep": (
        "benchmarks.common",
        "benchmarks.paper",
        "nao_observe_env",
        *_NAO,
        *_ALL_HP,
        "hpcommon",
    ),
    # the benchmark scripts (benchmarks/NAME.py): the libraries above, never each other
    "benchmarks": (
        "benchmarks.common",
        "benchmarks.paper",
        "benchmarks.sweep",
        "nao_observe_env",
        *_NAO,
        *_ALL_HP,
        "hpcommon",
    ),
}

#: Third-party packages a layer must not import.
FORBIDDEN: dict[str, tuple[str, ...]] = {
    "hpcommon": ("torch", "gymnasium", "pybullet", "cv2", "stable_baselines3"),
    "hprnnpb": ("gymnasium", "gym", "pybullet", "cv2", "stable_baselines3", "sb3_contrib"),
    "nao_observe_env.geometry": ("torch", "gymnasium", "pybullet", "cv2"),
    "nao_observe_env.sim": ("torch", "gymnasium", "cv2"),
    "nao_observe_env.vision": ("torch", "gymnasium", "pybullet"),
    "nao_observe_env.envs": ("torch",),
    "benchmarks.common": ("argparse",),
}


def _is_module(name: str) -> bool:
    path = ROOT / name.replace(".", "/")
    return path.with_suffix(".py").exists() or (path / "__init__.py").exists()


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _type_checking(node: ast.AST) -> bool:
    test = getattr(node, "test", None)
    return isinstance(node, ast.If) and (
        (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING")
        or (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")
    )


def _imports(tree: ast.AST, module: str, is_package: bool) -> set[str]:
    out: set[str] = set()

    def visit(node: ast.AST) -> None:
        if _type_checking(node):
            for child in getattr(node, "orelse", []):
                visit(child)
            return
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = module.split(".")
                keep = len(parts) - node.level + (1 if is_package else 0)
                base = ".".join([*parts[:keep], *([base] if base else [])])
            for alias in node.names:
                full = f"{base}.{alias.name}"
                out.add(full if _is_module(full) else base)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return out


@cache
def graph() -> dict[str, set[str]]:
    """Every module of the project -> the modules and packages it imports."""
    result = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            name = _module_name(path)
            tree = ast.parse(path.read_text(), filename=str(path))
            result[name] = _imports(tree, name, path.name == "__init__.py")
    return result


def layer_of(module: str) -> str:
    """The longest layer name that is ``module`` or a package above it."""
    best = ""
    for layer in ALLOWED:
        if (module == layer or module.startswith(layer + ".")) and len(layer) > len(best):
            best = layer
    return best


def _project(name: str) -> bool:
    return name.split(".")[0] in PACKAGES


def test_every_module_has_a_layer() -> None:
    missing = sorted(m for m in graph() if not layer_of(m))
    assert not missing, f"modules outside every layer of ALLOWED: {missing}"


def test_layers_import_only_what_they_may() -> None:
    bad = []
    for module, imports in graph().items():
        own = layer_of(module)
        allowed = {own, *ALLOWED[own]}
        for imported in sorted(i for i in imports if _project(i)):
            target = layer_of(imported)
            if target not in allowed:
                bad.append(f"{module} imports {imported} (layer {target or '?'})")
    assert not bad, "imports across the layers' rules:\n" + "\n".join(bad)


def test_layers_import_no_forbidden_third_party_package() -> None:
    bad = []
    for module, imports in graph().items():
        for layer, forbidden in FORBIDDEN.items():
            if module == layer or module.startswith(layer + "."):
                bad += [f"{module} imports {i}" for i in imports if i.split(".")[0] in forbidden]
    assert not bad, "\n".join(sorted(bad))


def test_only_the_bridge_imports_hprnnpb_from_the_env_package() -> None:
    bridge = ("nao_observe_env.wrappers", "nao_observe_env.training", "nao_observe_env.cli")
    bad = sorted(
        f"{m} imports {i}"
        for m, imports in graph().items()
        if m.startswith("nao_observe_env") and not m.startswith(bridge)
        for i in imports
        if i.split(".")[0] == "hprnnpb"
    )
    assert not bad, "\n".join(bad)


def test_no_benchmark_script_imports_another() -> None:
    scripts = {m for m in graph() if layer_of(m) == "benchmarks" and m != "benchmarks"}
    bad = sorted(f"{m} imports {i}" for m in scripts for i in graph()[m] if i in scripts)
    assert not bad, "\n".join(bad)


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found


def test_no_import_cycles_between_modules() -> None:
    g = graph()
    edges = {m: {i for i in imports if i in g and i != m} for m, imports in g.items()}
    assert not _cycles(edges), f"import cycles: {_cycles(edges)}"


def test_the_cycle_finder_finds_a_cycle() -> None:
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


@pytest.mark.parametrize(
    ("module", "names"),
    [
        ("hprnnpb.online", ("OnlineRecognizer", "Prediction")),
        ("hprnnpb.timing", ("dwell_timing_of", "DwellTiming", "fit_dwell_timing")),
        ("hprnnpb.baselines", ("StreamingPredictor", "load_predictor")),
        ("nao_observe_env.wrappers", ("ForwardModelObservation",)),
        ("nao_observe_env.primitives", ("PRIMITIVES", "register_primitive")),
        ("nao_observe_env.gaze", ("to_reference", "from_reference", "ReferenceFrame")),
        ("nao_observe_env.tracking", ("load_policy", "make_tracking_env")),
    ],
)
def test_the_public_paths_still_import(module: str, names: tuple[str, ...]) -> None:
    mod = __import__(module, fromlist=list(names))
    assert all(hasattr(mod, n) for n in names)


def test_hprnnpb_imports_no_simulator_or_rl_stack() -> None:
    forbidden = ("gymnasium", "gym", "pybullet", "stable_baselines3", "nao_observe_env", "cv2")
    code = (
        "import sys, importlib, pkgutil, hprnnpb\n"
        "for m in pkgutil.walk_packages(hprnnpb.__path__, 'hprnnpb.'):\n"
        "    importlib.import_module(m.name)\n"
        f"bad = sorted(m for m in {forbidden!r} if m in sys.modules)\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.strip()
    assert out == "", f"hprnnpb pulled in {out}"
