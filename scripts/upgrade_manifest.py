"""Bring ``models/MANIFEST`` and the files it lists to the MANIFEST's current format.

Re-saves weights written in an older file format as tensors and JSON (the same
tensors; they load with ``torch.load(..., weights_only=True)``), records the
sha256 of every training log and the commits each model was trained under, and
checks every entry against its log.  Idempotent: run it after adding models
trained by older code; a second run prints that nothing changed.

``--add MANIFEST...`` first takes the entries of other MANIFESTs (say, another
branch's, after a merge that brought its weights and logs) that this one lacks
or that describe other weights.

    python scripts/upgrade_manifest.py [--models-dir DIR] [--add OTHER_MANIFEST...]
"""

import argparse
import sys

from crowdnav.training import manifest


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models-dir", help="default: the checkout's models/")
    parser.add_argument("--add", nargs="+", default=[], metavar="MANIFEST",
                        help="take the new or retrained entries of these MANIFESTs first")
    args = parser.parse_args(argv)
    try:
        changes = [line for other in args.add for line in manifest.merge(other, args.models_dir)]
        changes += manifest.upgrade(args.models_dir)
    except manifest.ModelFileError as err:
        print(f"upgrade_manifest: {err}", file=sys.stderr)
        return 2
    for line in changes:
        print(line)
    print("nothing to change" if not changes else f"{len(changes)} changes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
