"""Derive the paper authors' static obstacle grid and write it into the package.

The authors' notebook reads its obstacles from ``src/Images/obstacles.png`` of
avgaydashenko/cuddly-robot-part-2, a file absent from that repository.  Their
``draw_grid.ipynb`` painted exactly the blocked cells grey on the station
frame and saved the result as ``src/Images/frame.jpg`` (commit
7feede486bb31e380a1a8568c16fcc0e94c4b938); the unpainted frame is the same path at
commit eab9f361434e6f251a1f12a52b60ee634ed7a2af (identical to the Grand Central
``reference.jpg``).  This script compares the two cell by cell
(:func:`crowdnav.authors.derive_obstacle_grid`) and writes
``crowdnav/authors_obstacles.txt``.

    python scripts/derive_authors_grid.py PAINTED.jpg ORIGINAL.jpg [--check]

By default both files are taken from ``$CROWDNAV_DATA/paper-episodes/authors-grid/``
(``frame_painted.jpg``, ``frame_original.jpg``).  ``--check`` compares with the
shipped grid instead of writing it.
"""

import argparse
import sys
from pathlib import Path

import numpy as np
from PIL import Image

from crowdnav import authors
from crowdnav.data import get_data_home

HEADER = """\
; The authors' static obstacle grid, 36 rows x 64 columns, row 0 at the top; # blocked, . free.
; Derived by scripts/derive_authors_grid.py from avgaydashenko/cuddly-robot-part-2:
; draw_grid.ipynb and src/Images/frame.jpg at commit 7feede486bb31e380a1a8568c16fcc0e94c4b938
; (the blocked cells painted grey) against src/Images/frame.jpg of commit
; eab9f361434e6f251a1f12a52b60ee634ed7a2af (unpainted).
"""


def main(argv=None) -> int:
    folder = get_data_home() / "paper-episodes" / "authors-grid"
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("painted", nargs="?", default=folder / "frame_painted.jpg", type=Path)
    parser.add_argument("original", nargs="?", default=folder / "frame_original.jpg", type=Path)
    parser.add_argument("--check", action="store_true")
    args = parser.parse_args(argv)
    grid = authors.derive_obstacle_grid(np.asarray(Image.open(args.painted).convert("RGB")),
                                        np.asarray(Image.open(args.original).convert("RGB")))
    text = "\n".join("".join("#" if b else "." for b in row) for row in grid) + "\n"
    if args.check:
        same = np.array_equal(grid, authors.obstacle_grid())
        print(f"{int(grid.sum())} blocked cells; "
              f"{'equal to' if same else 'DIFFERENT from'} the shipped grid")
        return 0 if same else 1
    target = Path(authors.__file__).parent.with_name("authors_obstacles.txt")
    target.write_text(HEADER + text)
    print(f"wrote {target}: {int(grid.sum())} blocked cells")
    return 0


if __name__ == "__main__":
    sys.exit(main())
