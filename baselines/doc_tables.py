"""Tables in the README and docs, rendered from the results files they report.

A Markdown file holds a rendered table between ``<!-- table: NAME -->`` and ``<!-- /table -->``;
:data:`TABLES` maps each NAME to the function that renders it from the results files now.
``python -m morph_gym_baselines.doc_tables`` rewrites every such block in ``README.md`` and
``docs/**/*.md``; ``--check`` changes nothing and exits 1 naming each block that differs from
what its results files give (the test suite runs it), so no table is edited by hand.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path
from typing import Callable

__all__ = ["TABLES", "ROOT", "render", "documents", "main"]

ROOT = Path(__file__).resolve().parent.parent        # the repository (an editable install)
_BLOCK = re.compile(r"(<!-- table: (?P<name>[\w.-]+) -->\n)(?P<body>.*?)(<!-- /table -->)", re.S)


def _json(rel: str) -> dict:
    path = ROOT / rel
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ValueError(f"{path}: cannot read the results file ({e})") from None


def _sensors_bench() -> str:
    from morph_gym.bench import sensor_markdown

    return sensor_markdown(_json("docs/results/sensors/bench.json"))


# table name -> the function rendering it (Markdown, ending in a newline) from results files
TABLES: dict[str, Callable[[], str]] = {
    "sensors-bench": _sensors_bench,
}


def render(text: str, where: str = "") -> str:
    """``text`` with every table block re-rendered; ``ValueError`` for an unknown name."""
    def one(m: re.Match) -> str:
        name = m.group("name")
        if name not in TABLES:
            raise ValueError(f"{where}: unknown table {name!r} (known: {sorted(TABLES)})")
        return m.group(1) + TABLES[name]() + m.group(4)

    return _BLOCK.sub(one, text)


def documents(root: Path = ROOT) -> list[Path]:
    """The Markdown files that may hold tables: README.md and docs/**/*.md."""
    return [p for p in [root / "README.md", *sorted((root / "docs").rglob("*.md"))] if p.is_file()]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m morph_gym_baselines.doc_tables",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true",
                    help="change nothing; exit 1 if a rendered table differs from its results")
    args = ap.parse_args(argv)
    stale = []
    for path in documents():
        old = path.read_text()
        new = render(old, str(path))
        if new != old:
            stale.append(path)
            if not args.check:
                path.write_text(new)
    for path in stale:
        print(f"{'stale' if args.check else 'rendered'}: {path.relative_to(ROOT)}",
              file=sys.stderr if args.check else sys.stdout)
    return 1 if (args.check and stale) else 0


if __name__ == "__main__":
    raise SystemExit(main())
