"""Copy generated tables into README.md and docs/results.md.

Every block between ``<!-- begin figures/NAME.md -->`` and ``<!-- end -->``
is replaced by the current contents of ``figures/NAME.md`` (written by the
notebooks), so the README never carries a typed number.  Run after
``crowdnav reproduce``:

    python scripts/update_readme.py

``tests/test_readme.py`` fails when a block is out of date.
"""

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BLOCK = re.compile(r"(<!-- begin (figures/[\w.-]+\.md) -->\n)(.*?)(<!-- end -->)", re.S)


def render(text: str) -> str:
    def fill(match):
        table = (ROOT / match.group(2)).read_text()
        return f"{match.group(1)}{table}{match.group(4)}"

    return BLOCK.sub(fill, text)


DOCUMENTS = ("README.md", "docs/results.md")
"""The documents whose tables are copied from figures/."""


def main() -> int:
    for name in DOCUMENTS:
        path = ROOT / name
        text = path.read_text()
        new = render(text)
        if new != text:
            # Atomic: a temporary file beside the document, then a rename.
            tmp = path.with_name(f".{path.name}.tmp")
            tmp.write_text(new)
            tmp.replace(path)
            print(f"{name} updated")
        else:
            print(f"{name} already up to date")
    return 0


if __name__ == "__main__":
    sys.exit(main())
