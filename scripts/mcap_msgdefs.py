#!/usr/bin/env python3
"""Regenerate mission/mcap/msgdefs/ (the ros2msg schema texts run.mcap carries) from ROS 2 shares.

    python scripts/mcap_msgdefs.py SHARE_DIR [SHARE_DIR ...]

A SHARE_DIR holds ``<package>/msg/<Type>.msg`` (and, from a built package, ``<Type>.json``
with the RIHS01 type hashes): the ``share/`` folder of the ROS 2 Jazzy message wheels
(``pip download --no-deps ros-std-msgs==5.3.6 ...`` and unzip: ``*.data/data/share``) or
``ros/test_interfaces`` for tf2_msgs. Writes, for every type that the recorded topics need
(mission.mcap.schemas.TOP_LEVEL_TYPES and everything they reference), the definition's
field and constant lines (comments and blank lines dropped: the wire format is the fields) to
``mission/mcap/msgdefs/<package>/<Type>.msg`` and the type hashes to ``types.json``. A type
without a ``.json`` (tf2_msgs/TFMessage from the test interfaces) gets its hash computed by
the RIHS01 rule from the descriptions of the types it references, which only works for
fields of nested types (single or unbounded sequences); anything else is an error.
"""
from __future__ import annotations

import copy
import hashlib
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from mission.mcap.schemas import MSGDEFS_DIR, TOP_LEVEL_TYPES, field_types  # noqa: E402

# rosidl type ids (type_description_interfaces/msg/FieldType.msg) of nested fields
NESTED, NESTED_UNBOUNDED_SEQUENCE = 1, 145


def strip_msg(text: str) -> str:
    """Field and constant lines of a .msg text, comments and blank lines removed."""
    out = []
    for line in text.splitlines():
        body = line.strip()
        if body.startswith("#") or not body:
            continue
        if not re.match(r"^w?string\S*\s+\S+\s*=", body):  # string constants may hold '#'
            body = body.split("#", 1)[0].rstrip()
            body = " ".join(body.split())
        out.append(body)
    return "\n".join(out) + "\n"


def rihs01(type_description_msg: dict) -> str:
    """The RIHS01 hash of a type description (rosidl's rule: default values left out,
    JSON with ', ' and ': ' separators in the description's own key order, SHA-256)."""
    d = copy.deepcopy(type_description_msg)
    for td in [d["type_description"]] + d["referenced_type_descriptions"]:
        for f in td["fields"]:
            f.pop("default_value", None)
    text = json.dumps(d, ensure_ascii=True, allow_nan=False, indent=None, separators=(", ", ": "),
                      sort_keys=False)
    return "RIHS01_" + hashlib.sha256(text.encode("utf-8")).hexdigest()


def find(shares: list[Path], name: str, ext: str) -> Path | None:
    pkg, typ = name.split("/msg/")
    for share in shares:
        p = share / pkg / "msg" / f"{typ}.{ext}"
        if p.is_file():
            return p
    return None


def composed_description(name: str, stripped: str, descriptions: dict) -> dict:
    """The type description of a message whose fields are all of nested types."""
    fields, refs = [], {}
    for line in stripped.splitlines():
        typ, field = line.split()[:2]
        seq = typ.endswith("[]")
        base = typ[:-2] if seq else typ
        if "/" not in base or "[" in base:
            raise SystemExit(f"{name}: cannot compose a hash for field {line!r} (only nested types)")
        nested = base.replace("/", "/msg/")
        fields.append({"name": field, "type": {"type_id": NESTED_UNBOUNDED_SEQUENCE if seq else NESTED,
                                                "capacity": 0, "string_capacity": 0,
                                                "nested_type_name": nested}, "default_value": ""})
        sub = descriptions[nested]
        for td in [sub["type_description"]] + sub["referenced_type_descriptions"]:
            refs[td["type_name"]] = td
    return {"type_description": {"type_name": name, "fields": fields},
            "referenced_type_descriptions": [refs[k] for k in sorted(refs)]}


def main(argv: list[str]) -> int:
    shares = [Path(a) for a in argv]
    if not shares:
        print(__doc__, file=sys.stderr)
        return 2
    todo, seen, texts = list(TOP_LEVEL_TYPES), set(), {}
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        src = find(shares, name, "msg")
        if src is None:
            raise SystemExit(f"{name}: no .msg in {', '.join(map(str, shares))}")
        texts[name] = strip_msg(src.read_text(encoding="utf-8"))
        pkg = name.split("/")[0]
        todo.extend(field_types(texts[name], pkg))
    descriptions = {}
    for name in texts:
        j = find(shares, name, "json")
        if j is not None:
            data = json.loads(j.read_text(encoding="utf-8"))
            descriptions[name] = data["type_description_msg"]
            given = data["type_hashes"][0]["hash_string"]
            if rihs01(descriptions[name]) != given:  # the rule that composed hashes rely on
                raise SystemExit(f"{name}: computed hash differs from {j} ({given})")
    hashes = {}
    for name in sorted(texts):
        desc = descriptions.get(name) or composed_description(name, texts[name], descriptions)
        hashes[name] = rihs01(desc)
        pkg, typ = name.split("/msg/")
        out = MSGDEFS_DIR / pkg / f"{typ}.msg"
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(texts[name], encoding="utf-8")
    (MSGDEFS_DIR / "types.json").write_text(json.dumps(hashes, indent=1, sort_keys=True) + "\n",
                                            encoding="utf-8")
    print(f"wrote {len(texts)} definitions to {MSGDEFS_DIR}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
