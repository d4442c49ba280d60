"""The architecture of DESIGN.md §3, read off every module's imports (ast), so it stays true.

Import order: config < layer0 < layer1 < layer2 < layer3 < cross-layer < camera core <
drivers and commands. A module never imports one above it; no layer imports the simulator, a
command or the daemon; the drivers do not import each other. Layers 1 (but its Zenoh glue),
2 and 3 and the camera core are sans-IO: no Zenoh, sockets, threads, asyncio, clocks or
subprocesses, no global randomness. Video is opened only by layer 0's one reader.
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "acn_mw"

RANKS = {
    "acn_mw.config": 0,
    "acn_mw.codec": 0,
    "acn_mw.logs": 0,
    "acn_mw.layer0_sensing": 1,
    "acn_mw.layer1_comm": 2,
    "acn_mw.layer2_positioning": 3,
    "acn_mw.layer3_coordination": 4,
    "acn_mw.cross_layer": 5,
    "acn_mw.capture_store": 5,
    "acn_mw.camera": 6,
    "acn_mw.vision": 6,
    "acn_mw.node": 7,
    "acn_mw.sim": 7,
    "acn_mw.perceiver": 7,
    "acn_mw.map": 7,
    "acn_mw.commands": 7,
    "acn_mw.progress": 7,
    "acn_mw.service": 7,
    "acn_mw.__main__": 7,
}
DRIVERS = ("acn_mw.node", "acn_mw.sim", "acn_mw.perceiver", "acn_mw.map")
"""Drivers of the cores: none imports another (the commands glue them together)."""

SANS_IO = ("acn_mw.layer1_comm", "acn_mw.layer2_positioning", "acn_mw.layer3_coordination", "acn_mw.camera")
SANS_IO_EXCEPT = ("acn_mw.layer1_comm.zenoh_io",)
FORBIDDEN_IN_CORES = {"zenoh", "socket", "threading", "asyncio", "time", "random", "subprocess", "selectors",
                      "multiprocessing", "concurrent"}


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_of(path: Path) -> list[tuple[int, str]]:
    """(line, module) of every import in the file, function-level ones included."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = module_name(path) if path.name == "__init__.py" else module_name(path).rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            out.append((node.lineno, target))
            out += [(node.lineno, f"{target}.{alias.name}") for alias in node.names]  # `from pkg import mod`
    return out


def rank_of(module: str) -> tuple[str, int] | None:
    for prefix, rank in RANKS.items():
        if module == prefix or module.startswith(prefix + "."):
            return prefix, rank
    return None


MODULES = sorted(PACKAGE.rglob("*.py"))


def test_every_module_has_a_place_in_the_order():
    homeless = [module_name(p) for p in MODULES if rank_of(module_name(p)) is None]
    assert homeless == [], f"modules outside DESIGN.md §3's layout: {homeless}"


@pytest.mark.parametrize("path", MODULES, ids=lambda p: module_name(p))
def test_imports_follow_the_layer_order(path):
    me = module_name(path)
    my_home, my_rank = rank_of(me)
    wrong = []
    for line, target in imports_of(path):
        found = rank_of(target)
        if found is None:
            continue  # not ours
        home, rank = found
        if rank > my_rank:
            wrong.append(f"line {line}: {me} (rank {my_rank}) imports {target} (rank {rank})")
        elif my_home in DRIVERS and home in DRIVERS and home != my_home:
            wrong.append(f"line {line}: driver {me} imports driver {target}")
        elif my_home in DRIVERS + ("acn_mw.camera",) and home == "acn_mw.commands":
            wrong.append(f"line {line}: {me} imports the command {target}")
    assert wrong == [], "\n".join(wrong)


@pytest.mark.parametrize("path", [p for p in MODULES if module_name(p).startswith(SANS_IO)
                                  and not module_name(p).startswith(SANS_IO_EXCEPT)], ids=lambda p: module_name(p))
def test_cores_are_sans_io(path):
    me = module_name(path)
    wrong = [f"line {line}: {me} imports {target}" for line, target in imports_of(path)
             if target.split(".")[0] in FORBIDDEN_IN_CORES]
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):  # np.random.<anything>(…): a global generator, or one made here
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) \
                and isinstance(node.func.value, ast.Attribute) and node.func.value.attr == "random":
            wrong.append(f"line {node.lineno}: {me} calls …random.{node.func.attr}()")
    assert wrong == [], "\n".join(wrong)


def test_video_is_opened_only_by_the_one_reader():
    readers = [module_name(p) for p in MODULES if "VideoCapture" in p.read_text(encoding="utf-8")]
    assert readers == ["acn_mw.layer0_sensing.video"]


def test_the_checker_sees_a_violation(tmp_path):
    """The rules above can fail: a layer-2 module importing the simulator and reading the clock."""
    bad = PACKAGE / "layer2_positioning" / "_probe_.py"
    bad.write_text("import time\nfrom acn_mw.sim.targets import TargetPopulation\n", encoding="utf-8")
    try:
        with pytest.raises(AssertionError, match="imports acn_mw.sim.targets"):
            test_imports_follow_the_layer_order(bad)
        with pytest.raises(AssertionError, match="imports time"):
            test_cores_are_sans_io(bad)
    finally:
        bad.unlink()
