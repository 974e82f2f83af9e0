"""Every behaviour's ``Blackboard:`` docstring section, its READS/WRITES declarations and its
code agree; every schema key's writer declares it."""
from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
import re
import textwrap

import pytest

import behaviours
from behaviours import blackboard
from behaviours.base import MissionBehaviour

for _module in pkgutil.iter_modules(behaviours.__path__):
    importlib.import_module(f"behaviours.{_module.name}")


def _subclasses(cls: type) -> list[type]:
    out = []
    for sub in cls.__subclasses__():
        out += [sub] + _subclasses(sub)
    return out


BEHAVIOURS = sorted({c for c in _subclasses(MissionBehaviour)
                     if c.__module__.startswith("behaviours.") and not c.__name__.startswith("_")},
                    key=lambda c: c.__name__)


def blackboard_section(doc: str | None) -> dict[str, list[str]] | None:
    """The ``reads:``/``writes:`` lists of a docstring's ``Blackboard:`` section (None: no section)."""
    lines = inspect.cleandoc(doc or "").splitlines()
    try:
        start = next(i for i, line in enumerate(lines) if line.strip() == "Blackboard:")
    except StopIteration:
        return None
    entries: dict[str, str] = {}
    field = None
    for line in lines[start + 1:]:
        if not line.strip() or not line.startswith(" "):
            break
        match = re.match(r"\s+(reads|writes):\s*(.*)$", line)
        if match:
            field = match.group(1)
            entries[field] = match.group(2)
        elif field is not None:
            entries[field] += " " + line.strip()
    section = {}
    for field in ("reads", "writes"):
        text = entries.get(field, "").strip()
        section[field] = [] if text == "none" else [k.strip().strip("`") for k in text.split(",") if k.strip()]
    section["missing"] = [f for f in ("reads", "writes") if f not in entries]
    return section


def bb_accesses(cls: type) -> tuple[set[str], set[str]]:
    """Keys the class's own code (and its private bases') reads and writes as ``self.bb.<key>``."""
    loads: set[str] = set()
    stores: set[str] = set()
    for klass in cls.__mro__:
        if klass is MissionBehaviour or not issubclass(klass, MissionBehaviour):
            break
        if klass is not cls and not klass.__name__.startswith("_"):
            continue
        tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Attribute)
                    and node.value.attr == "bb" and isinstance(node.value.value, ast.Name)
                    and node.value.value.id == "self"):
                (stores if isinstance(node.ctx, ast.Store) else loads).add(node.attr)
    return loads, stores


def disagreements(cls: type) -> list[str]:
    """What is wrong with a behaviour's docstring, declarations and code; [] when they agree."""
    name = cls.__name__
    problems = []
    if not cls.__dict__.get("NAME"):
        problems.append(f"{name}: no class-level NAME")
    section = blackboard_section(cls.__doc__)
    if section is None:
        return problems + [f"{name}: the docstring has no 'Blackboard:' section"]
    problems += [f"{name}: the 'Blackboard:' section has no '{f}:' line" for f in section["missing"]]
    for field, declared in (("reads", cls.READS), ("writes", cls.WRITES)):
        documented = section[field]
        if len(set(documented)) != len(documented):
            problems.append(f"{name}: {field} lists a key twice: {documented}")
        if set(documented) != set(declared):
            problems.append(f"{name}: docstring {field} {sorted(documented)} != {field.upper()} {sorted(declared)}")
    loads, stores = bb_accesses(cls)
    declared_all = set(cls.READS) | set(cls.WRITES)
    if loads - declared_all:
        problems.append(f"{name}: reads undeclared keys {sorted(loads - declared_all)}")
    if stores - set(cls.WRITES):
        problems.append(f"{name}: writes undeclared keys {sorted(stores - set(cls.WRITES))}")
    if declared_all - loads - stores:
        problems.append(f"{name}: declares keys its code never touches {sorted(declared_all - loads - stores)}")
    return problems


def test_every_behaviour_module_class_is_found():
    names = {c.__name__ for c in BEHAVIOURS}
    assert {"IsKidnapped", "GatherObservations", "TrackGates", "SelectWaypoint", "NavigateToWaypoint",
            "Relocalize", "ViewAround", "ClearLocalCostmap", "HandleKidnap", "GatherCameraCoverage",
            "PeekForPartner"} <= names
    assert len(BEHAVIOURS) == 30


@pytest.mark.parametrize("cls", BEHAVIOURS, ids=lambda c: c.__name__)
def test_docstring_declarations_and_code_agree(cls):
    assert disagreements(cls) == []


def test_every_schema_key_is_declared_by_its_writer():
    by_name = {c.__name__: c for c in BEHAVIOURS}
    for key, spec in blackboard.KEYS.items():
        if spec.writer == "MissionRunner":
            continue
        assert spec.writer in by_name, f"{key}: writer {spec.writer} is no behaviour"
        assert key in by_name[spec.writer].WRITES, f"{key}: {spec.writer} does not declare it in WRITES"


def test_a_docstring_that_disagrees_is_reported():
    class Drifted(MissionBehaviour):
        """Drifted.

        Blackboard:
            reads: ``lost``, ``pose``
        """

        READS = ("lost",)
        WRITES = ("kidnapped",)

        def update(self):
            self.bb.kidnapped = self.bb.clearance_m is None

    problems = "\n".join(disagreements(Drifted))
    assert "no class-level NAME" in problems
    assert "no 'writes:' line" in problems
    assert "docstring reads ['lost', 'pose'] != READS ['lost']" in problems
    assert "docstring writes [] != WRITES ['kidnapped']" in problems
    assert "reads undeclared keys ['clearance_m']" in problems
    assert "declares keys its code never touches ['lost']" in problems


def test_a_docstring_without_a_section_is_reported():
    class Silent(MissionBehaviour):
        """Reads ``lost``."""

        NAME = "silent"
        READS = ("lost",)

    assert disagreements(Silent) == ["Silent: the docstring has no 'Blackboard:' section"]


def test_continuation_lines_belong_to_their_field():
    section = blackboard_section('''x

    Blackboard:
        reads: ``a``, ``b``,
            ``c``
        writes: none
    ''')
    assert section == {"reads": ["a", "b", "c"], "writes": [], "missing": []}
