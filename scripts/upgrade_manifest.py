"""Bring ``models/MANIFEST`` and the files it lists to the MANIFEST's current format.

Re-saves weights written in an older file format as tensors and JSON (the same
tensors; they load with ``torch.load(..., weights_only=True)``), records the
sha256 of every training log and the commits each model was trained under, and
checks every entry against its log.  Idempotent: run it after adding models
trained by older code; a second run prints that nothing changed.

    python scripts/upgrade_manifest.py [MODELS_DIR]
"""

import sys

from crowdnav.training import manifest


def main(argv) -> int:
    folder = argv[1] if len(argv) > 1 else None
    try:
        changes = manifest.upgrade(folder)
    except manifest.ModelFileError as err:
        print(f"upgrade_manifest: {err}", file=sys.stderr)
        return 2
    for line in changes:
        print(line)
    print("nothing to change" if not changes else f"{len(changes)} changes")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
