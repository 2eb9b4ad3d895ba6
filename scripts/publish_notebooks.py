"""Publish a full run's executed notebooks into docs/notebooks/ (see
crowdnav.publish).  After ``crowdnav reproduce``:

    python scripts/publish_notebooks.py build/notebooks

``tests/test_published.py`` fails when the published copies and figures/
drift apart.
"""

import sys

from crowdnav.publish import publish


def main(argv) -> int:
    if len(argv) != 1:
        print("usage: python scripts/publish_notebooks.py EXECUTED_DIR", file=sys.stderr)
        return 2
    try:
        for path in publish(argv[0]):
            print(f"published {path}")
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
