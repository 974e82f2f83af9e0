"""Writing a benchmark's output into the README between markers (its numbers are never typed in)."""
from __future__ import annotations


def replace_section(text: str, name: str, body: str) -> str:
    """``text`` with the lines between ``<!-- name:begin -->`` and ``<!-- name:end -->``
    replaced by ``body``; ValueError naming the marker when either is missing."""
    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    if begin not in text or end not in text or text.index(begin) > text.index(end):
        raise ValueError(f"README has no '{begin}' ... '{end}' section")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    return f"{head}{begin}\n{body.rstrip()}\n{end}{tail}"


def section_body(machine: str, table: str, checks: list[tuple[str, bool]]) -> str:
    """A fenced block: the machine line, the table and whether each target is met."""
    met = "; ".join(f"{what}: {'met' if ok else 'NOT met'}" for what, ok in checks)
    return f"```\nmachine: {machine}\n{table}\ntargets: {met}\n```"
