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


def commit_line(root, ignore: tuple = ()) -> str:
    """``commit: <short hash>`` of the checkout at ``root`` (``, working tree modified`` when
    tracked files other than ``ignore`` (paths relative to ``root``: the README being
    written) differ from it), or ``commit: unknown`` without git."""
    import subprocess
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True,
                              timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", "."]
                               + [f":(exclude){p}" for p in ignore], cwd=root,
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "commit: unknown"
    return f"commit: {head}{', working tree modified' if dirty else ''}"


class _Tee:
    """A text stream that writes to ``stream`` and keeps a copy."""

    def __init__(self, stream):
        self.stream, self.parts = stream, []

    def write(self, s: str) -> int:
        self.parts.append(s)
        return self.stream.write(s)

    def flush(self) -> None:
        self.stream.flush()

    def __getattr__(self, name):  # encoding, isatty, fileno ...: the stream's
        return getattr(self.stream, name)


def run_with_readme(main, section: str, argv=None) -> int:
    """Run a benchmark's ``main(argv)``; with ``--readme README.md`` in ``argv`` (default:
    sys.argv[1:]) its printed output, with the commit it measured, also replaces the README's
    ``section`` (between ``<!-- section:begin -->`` and ``<!-- section:end -->``). A missing
    section is one error line and exit 2, checked before the benchmark runs."""
    import contextlib
    import sys
    from pathlib import Path
    args = list(sys.argv[1:] if argv is None else argv)
    readme = None
    if "--readme" in args:
        i = args.index("--readme")
        if i + 1 >= len(args):
            print("error: --readme needs a file (README.md)", file=sys.stderr)
            return 2
        readme = Path(args[i + 1])
        del args[i:i + 2]
        try:
            replace_section(readme.read_text(), section, "")
        except (OSError, ValueError) as err:
            print(f"error: {readme}: {err}", file=sys.stderr)
            return 2
    tee = _Tee(sys.stdout)
    with contextlib.redirect_stdout(tee):
        rc = main(args)
    if readme is not None and not rc:
        body = commit_line(readme.resolve().parent, (readme.name,)) + "\n" + "".join(tee.parts).strip("\n")
        readme.write_text(replace_section(readme.read_text(), section, f"```\n{body}\n```"))
        print(f"wrote the {section} section of {readme}")
    return rc
