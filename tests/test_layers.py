"""The package's imports flow one way: maths at the bottom, hardware, viewer and CLI on top.

An AST walk over every module (top-level and function-level imports alike): a module may
import from its own layer or a lower one, never from a higher one.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "pcc_pin"

#: Lowest first. A module's layer is that of its first package component (or its own name).
LAYERS = (
    ("errors", "validation"),
    ("model",),
    ("sim",),
    ("control",),
    ("identification",),
    ("hardware",),
    ("studies", "plots", "viewer"),
    ("envs",),
    ("demo", "simulate", "recordings", "arm_options", "cli", "__init__", "__main__"),
)
RANK = {name: rank for rank, names in enumerate(LAYERS) for name in names}


def _module(path: Path) -> list[str]:
    parts = list(path.relative_to(PACKAGE).with_suffix("").parts)
    return parts[:-1] if parts[-1] == "__init__" and len(parts) > 1 else parts


def _imports(source: str, here: list[str], is_package: bool) -> list[tuple[int, list[str]]]:
    """``(line, target parts inside pcc_pin)`` of every import of the package in ``source``,
    the text of module ``here`` (a package's ``__init__`` if ``is_package``)."""
    package = here if is_package else here[:-1]
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = package[: len(package) - (node.level - 1)]
            target = base + (node.module.split(".") if node.module else [])
            names = [target + [a.name] if not node.module else target for a in node.names]
            out += [(node.lineno, t) for t in names]
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("pcc_pin"):
            out.append((node.lineno, node.module.split(".")[1:]))
        elif isinstance(node, ast.Import):
            out += [(node.lineno, a.name.split(".")[1:]) for a in node.names
                    if a.name.startswith("pcc_pin.")]
    return out


def _rank(parts: list[str]) -> int:
    return RANK[parts[0] if parts else "__init__"]


MODULES = sorted(PACKAGE.rglob("*.py"))


def test_every_module_has_a_layer() -> None:
    unknown = {_module(p)[0] for p in MODULES} - set(RANK)
    assert not unknown, f"modules without a layer: {sorted(unknown)}"


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_flow_down(path: Path) -> None:
    mine = _rank(_module(path))
    found = _imports(path.read_text(), _module(path), path.name == "__init__.py")
    upward = [f"line {line}: {'.'.join(t)}" for line, t in found if _rank(t) > mine]
    assert not upward, f"{path.relative_to(PACKAGE)} imports from higher layers: {upward}"


def test_the_walk_sees_relative_and_lazy_imports() -> None:
    """The check itself: a function-level relative import of the viewer from the model
    would be caught (so a passing walk means something)."""
    src = "def f():\n    from ..viewer import ArmViewer\n    from . import arm\n"
    targets = [t for _, t in _imports(src, ["model", "probe"], False)]
    assert targets == [["viewer"], ["model", "arm"]]
    assert _rank(targets[0]) > _rank(["model"]) == _rank(targets[1])


def test_modules_stay_small() -> None:
    """Modules hold one thing each: none over 450 lines."""
    long = {str(p.relative_to(PACKAGE)): n for p in MODULES
            if (n := len(p.read_text().splitlines())) > 450}
    assert not long, long


def _coordinate_comparisons(source: str) -> list[int]:
    """Lines comparing something with a coordinate set's name (``== "phi_theta"`` etc.)."""
    names = {"phi_theta", "theta_xy"}
    lines = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Compare):
            operands = [node.left, *node.comparators]
            if any(isinstance(o, ast.Constant) and o.value in names for o in operands):
                lines.append(node.lineno)
    return lines


def test_only_the_charts_branch_on_the_coordinates() -> None:
    """Everything coordinate-specific lives in ``model/charts``: no module elsewhere compares
    with a coordinate set's name (the walk itself is checked on a probe)."""
    assert _coordinate_comparisons('if arm.coordinates == "theta_xy":\n    pass\n') == [1]
    found = {str(p.relative_to(PACKAGE)): lines for p in MODULES
             if p.parent.name != "charts"
             and (lines := _coordinate_comparisons(p.read_text()))}
    assert not found, found


# -- the model owns its state; kernels report by status; no dispatch by exception -----------
#: What only ``model/`` may touch: the arm's engine (``SoftArm._engine``, held as ``_e`` by
#: ``ArmState``, ``ControlWorkspace`` and ``HybridArm``), its stamps (which say whether the
#: Pinocchio ``Data`` still holds a pass: ``stamp``, ``ArmState._stamp``), ``touch`` and the
#: engine class itself.
ENGINE_ATTRIBUTES = {"_engine", "_e", "stamp", "_stamp", "touch"}
#: The ``x.data`` read outside ``model/`` (``SoftArm.data`` is the engine's Pinocchio
#: ``Data``): only these, none a ``SoftArm`` (a study's table, a rigid robot's wrapper).
OTHER_DATA = {"study.data", "self.robot.data"}


def _engine_access(source: str) -> list[int]:
    """Lines reading an engine attribute (``x._engine``, ``e.stamp``, ``e.touch()``), a
    ``.data`` not in :data:`OTHER_DATA` (an arm's Pinocchio data), or importing the
    ``Engine`` class."""
    lines = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Attribute) and (node.attr in ENGINE_ATTRIBUTES or (
                node.attr == "data" and isinstance(node.ctx, ast.Load)
                and ast.unparse(node) not in OTHER_DATA)):
            lines.append(node.lineno)
        elif isinstance(node, ast.ImportFrom) and any(a.name == "Engine" for a in node.names):
            lines.append(node.lineno)
    return lines


def test_only_the_model_touches_its_engine() -> None:
    """Outside ``model/`` nothing reads the arm's engine, its Pinocchio data, its stamps or
    calls ``touch``: the control layer asks the model (``ArmState``, ``ControlWorkspace``)
    for what it needs."""
    probe = ("J = arm._engine.J1\ne.stamp += 1\nws.e.touch()\nfrom .engine import Engine\n"
             "s._e.data\npin.rnea(arm.model, arm.data, q, v, a)\nstate._stamp\n"
             "self.data = pin.Data(m)\nd = study.data\n")
    assert sorted(set(_engine_access(probe))) == [1, 2, 3, 4, 5, 6, 7]
    found = {str(p.relative_to(PACKAGE)): lines for p in MODULES
             if _module(p)[0] != "model" and (lines := _engine_access(p.read_text()))}
    assert not found, found


def _kernel_call(node: ast.AST) -> bool:
    """Whether ``node`` calls a compiled entry point (``k_*``, ``e_*`` by the package's
    naming)."""
    if not isinstance(node, ast.Call):
        return False
    f = node.func
    name = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ""
    return name.startswith(("k_", "e_"))


def _catches(handler: ast.ExceptHandler, names: set[str]) -> bool:
    t = handler.type
    caught = t.elts if isinstance(t, ast.Tuple) else [t] if t is not None else []
    return any(isinstance(c, ast.Name) and c.id in names for c in caught)


def _retries(source: str) -> list[int]:
    """Lines of ``try`` blocks that dispatch by exception: a handler of ``TypeError`` that
    calls again what the ``try`` body called or goes on to a loop's next try, or a
    ``TypeError``/``ValueError`` handler around a compiled entry point (kernels report by
    status)."""
    lines = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.Try):
            continue
        body = [n for b in node.body for n in ast.walk(b)]
        called = {ast.unparse(n.func) for n in body if isinstance(n, ast.Call)}
        kernel = any(_kernel_call(n) for n in body)
        for h in node.handlers:
            again = {ast.unparse(n.func) for b in h.body for n in ast.walk(b)
                     if isinstance(n, ast.Call)} & called
            retry = again or any(isinstance(n, ast.Continue) for b in h.body
                                 for n in ast.walk(b))  # or the loop's next try
            if (_catches(h, {"TypeError"}) and retry) or (
                    kernel and _catches(h, {"TypeError", "ValueError"})):
                lines.append(node.lineno)
    return lines


def test_no_dispatch_by_exception() -> None:
    """No ``except TypeError`` retry anywhere in the package, no exception caught around a
    kernel, and no kernel raises (they return a status the front end names)."""
    probe = ("try:\n    K.k_inputs(q)\nexcept TypeError:\n    K.k_inputs(conv(q))\n"
             "try:\n    e_forward(q)\nexcept ValueError as exc:\n    decode(exc)\n"
             "try:\n    x = np.asarray(v)\nexcept (TypeError, ValueError):\n    raise Bad\n"
             "for f in (g, h):\n    try:\n        y = f(x)\n    except TypeError:\n"
             "        continue\n")
    assert sorted(_retries(probe)) == [1, 5, 14]
    found = {str(p.relative_to(PACKAGE)): lines for p in MODULES
             if (lines := _retries(p.read_text()))}
    assert not found, found
    raising = {str(p.relative_to(PACKAGE)) for p in MODULES if p.parent.name == "kernels"
               and any(isinstance(n, ast.Raise) for n in ast.walk(ast.parse(p.read_text())))}
    assert not raising, raising


#: The one control loop (issue 19): every loop over pipeline ticks is this function.
THE_LOOP = ("control/loop.py", "run_ticks")
LOOPS = (ast.For, ast.While, ast.ListComp, ast.SetComp, ast.DictComp, ast.GeneratorExp)


def _tick_loops(source: str) -> list[tuple[int, str]]:
    """``(line, enclosing function)`` of every loop (``for``, ``while``, a comprehension) in
    ``source`` whose body calls a ``.tick(...)`` method (a control pipeline's tick)."""
    found = []

    def visit(node: ast.AST, func: str) -> None:
        for child in ast.iter_child_nodes(node):
            name = child.name if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)) \
                else func
            if isinstance(child, LOOPS) and any(
                    isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute)
                    and n.func.attr == "tick" for n in ast.walk(child)):
                found.append((child.lineno, name))
            visit(child, name)

    visit(ast.parse(source), "")
    return found


def test_one_control_loop() -> None:
    """The simulated closed loop, the hybrid loop and the hardware loop all run on
    control.loop.run_ticks: no other loop in the package calls a pipeline's tick."""
    loops = {(str(p.relative_to(PACKAGE)), func) for p in MODULES
             for _, func in _tick_loops(p.read_text())}
    assert loops == {THE_LOOP}, f"tick loops besides {THE_LOOP}: {sorted(loops - {THE_LOOP})}"


def test_the_loop_check_sees_a_second_loop() -> None:
    src = ("def run(p, plant):\n    k = 0\n    while k < 3:\n        if k:\n"
           "            tau = p.tick(k, plant.frames()).tau_a\n        k += 1\n")
    assert _tick_loops(src) == [(3, "run")]
    assert _tick_loops("def f(p):\n    return [p.tock(k) for k in range(3)]\n") == []
    assert _tick_loops("def f(p):\n    return [p.tick(k) for k in range(3)]\n") == [(2, "f")]
