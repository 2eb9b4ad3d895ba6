"""Read a TensorFlow checkpoint (tensor bundle) with nothing but Python and numpy.

A checkpoint ``PREFIX`` is two files:

* ``PREFIX.index``: a LevelDB-style sorted table.  A 48-byte footer ends
  with the magic number ``0xdb4775248b80fb57`` and holds two varint block
  handles (the meta-index and the index block); the index block maps keys to
  the handles of data blocks.  Each block is a run of prefix-compressed
  entries (shared key length, new key length, value length as varints, then
  the new key bytes and the value) followed by an array of 32-bit restart
  offsets and their count, and is stored with a 5-byte trailer: a
  compression byte (0, none, is the only kind bundles use) and the masked
  CRC32C of the block and that byte.  The entry with the empty key is the
  ``BundleHeaderProto``; every other key is a tensor name whose value is a
  ``BundleEntryProto``: dtype, shape, shard, offset, size and the masked
  CRC32C of the tensor's bytes.
* ``PREFIX.data-00000-of-00001``: the raw little-endian tensors, back to back.

:func:`read_bundle` verifies every checksum and raises :class:`BundleError`
naming the block or tensor that does not match.
"""

from __future__ import annotations

import hashlib
import os
import struct
from pathlib import Path

import numpy as np

__all__ = ["BundleError", "crc32c", "read_bundle", "read_index"]

MAGIC = 0xDB4775248B80FB57
FOOTER_SIZE = 48
BLOCK_TRAILER_SIZE = 5

# tensorflow/core/framework/types.proto -> numpy, little-endian
DTYPES = {
    1: np.dtype("<f4"), 2: np.dtype("<f8"), 3: np.dtype("<i4"), 4: np.dtype("u1"),
    5: np.dtype("<i2"), 6: np.dtype("i1"), 9: np.dtype("<i8"), 10: np.dtype("?"),
    17: np.dtype("<u2"), 19: np.dtype("<f2"), 22: np.dtype("<u4"), 23: np.dtype("<u8"),
}


# Data files whose tensors all matched their checksums in this process, by SHA-256
# with the entries they were checked against: the pure-Python CRC32C takes about
# 0.25 s for the cadrl_ros checkpoint, which notebooks load many times.
_verified: set = set()


class BundleError(ValueError):
    """A checkpoint file is truncated, corrupt or of a kind this reader does not handle."""


# ------------------------------------------------------------------ CRC32C

def _crc_table() -> list[int]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = (crc >> 1) ^ (0x82F63B78 if crc & 1 else 0)
        table.append(crc)
    return table


_TABLE = _crc_table()


def crc32c(data: bytes) -> int:
    """CRC-32C (Castagnoli), as LevelDB and TensorFlow use it."""
    crc = 0xFFFFFFFF
    table = _TABLE
    for byte in data:
        crc = table[(crc ^ byte) & 0xFF] ^ (crc >> 8)
    return crc ^ 0xFFFFFFFF


def _masked(crc: int) -> int:
    """LevelDB's masking, which keeps a CRC of data holding CRCs well-behaved."""
    return (((crc >> 15) | (crc << 17)) + 0xA282EAD8) & 0xFFFFFFFF


# ------------------------------------------------------------------ wire format

def _varint(buf: bytes, pos: int, where: str) -> tuple[int, int]:
    result = shift = 0
    while True:
        if pos >= len(buf) or shift > 63:
            raise BundleError(f"{where}: truncated or malformed varint")
        byte = buf[pos]
        pos += 1
        result |= (byte & 0x7F) << shift
        if not byte & 0x80:
            return result, pos
        shift += 7


def _fields(message: bytes, where: str):
    """Yield ``(field number, wire type, value)`` of a protobuf message."""
    pos = 0
    while pos < len(message):
        key, pos = _varint(message, pos, where)
        number, wire = key >> 3, key & 7
        if wire == 0:
            value, pos = _varint(message, pos, where)
        elif wire == 1:
            value, pos = struct.unpack_from("<Q", message, pos)[0], pos + 8
        elif wire == 2:
            length, pos = _varint(message, pos, where)
            value, pos = message[pos : pos + length], pos + length
        elif wire == 5:
            value, pos = struct.unpack_from("<I", message, pos)[0], pos + 4
        else:
            raise BundleError(f"{where}: unsupported protobuf wire type {wire}")
        if pos > len(message):
            raise BundleError(f"{where}: truncated protobuf message")
        yield number, wire, value


def _shape(message: bytes, where: str) -> tuple[int, ...]:
    dims = []
    for number, _, value in _fields(message, where):
        if number == 2:  # dim
            size = next((v for n, _, v in _fields(value, where) if n == 1), 0)
            dims.append(size - (1 << 64) if size >= 1 << 63 else size)
        elif number == 3 and value:
            raise BundleError(f"{where}: tensor of unknown rank")
    return tuple(dims)


def _entry(name: str, message: bytes) -> dict:
    where = f"entry for tensor {name!r}"
    entry = {"dtype": 0, "shape": (), "shard_id": 0, "offset": 0, "size": 0, "crc32c": None}
    for number, _, value in _fields(message, where):
        if number == 1:
            entry["dtype"] = value
        elif number == 2:
            entry["shape"] = _shape(value, where)
        elif number == 3:
            entry["shard_id"] = value
        elif number == 4:
            entry["offset"] = value
        elif number == 5:
            entry["size"] = value
        elif number == 6:
            entry["crc32c"] = value
        elif number == 7:
            raise BundleError(f"{where}: sliced (partitioned) tensors are not supported")
    return entry


# ------------------------------------------------------------------ sorted table

def _block(index: bytes, offset: int, size: int, path: Path, what: str) -> bytes:
    where = f"{path.name}: {what} at offset {offset}"
    end = offset + size + BLOCK_TRAILER_SIZE
    if offset < 0 or end > len(index):
        raise BundleError(f"{where}: the block runs past the end of the file (truncated?)")
    contents = index[offset : offset + size]
    kind, stored = index[offset + size], struct.unpack_from("<I", index, offset + size + 1)[0]
    if _masked(crc32c(contents + bytes([kind]))) != stored:
        raise BundleError(f"{where}: block checksum mismatch (the file is corrupt)")
    if kind != 0:
        raise BundleError(f"{where}: compressed block (type {kind}) is not supported")
    return contents


def _entries(block: bytes, where: str):
    """Yield ``(key, value)`` of a table block, checking its restart points."""
    if len(block) < 4:
        raise BundleError(f"{where}: block too short")
    n_restarts = struct.unpack_from("<I", block, len(block) - 4)[0]
    limit = len(block) - 4 - 4 * n_restarts
    if limit < 0:
        raise BundleError(f"{where}: bad restart count {n_restarts}")
    restarts = set(struct.unpack_from(f"<{n_restarts}I", block, limit))
    pos, key = 0, b""
    while pos < limit:
        start = pos
        shared, pos = _varint(block, pos, where)
        fresh, pos = _varint(block, pos, where)
        length, pos = _varint(block, pos, where)
        if start in restarts and shared:
            raise BundleError(f"{where}: restart point at {start} shares a key prefix")
        if shared > len(key) or pos + fresh + length > limit:
            raise BundleError(f"{where}: entry at {start} runs past the block")
        key = key[:shared] + block[pos : pos + fresh]
        pos += fresh
        yield key, block[pos : pos + length]
        pos += length


def read_index(prefix: os.PathLike | str) -> dict[str, dict]:
    """The tensor entries of ``PREFIX.index``: name -> dtype, shape, offset, size, crc32c.

    Raises
    ------
    BundleError
        Naming the file and the block or entry at fault.
    """
    path = Path(f"{prefix}.index")
    try:
        index = path.read_bytes()
    except FileNotFoundError:
        raise BundleError(f"{path}: no such checkpoint index") from None
    if len(index) < FOOTER_SIZE:
        raise BundleError(f"{path}: {len(index)} bytes, too short for a table footer (truncated)")
    footer = index[-FOOTER_SIZE:]
    if struct.unpack_from("<Q", footer, 40)[0] != MAGIC:
        raise BundleError(f"{path}: bad magic number in the footer (not a checkpoint index, "
                          "or truncated)")
    where = f"{path.name}: footer"
    _, pos = _varint(footer, 0, where)  # meta-index offset
    _, pos = _varint(footer, pos, where)  # meta-index size
    index_offset, pos = _varint(footer, pos, where)
    index_size, _ = _varint(footer, pos, where)
    index_block = _block(index, index_offset, index_size, path, "index block")

    entries = {}
    header_seen = False
    for _, handle in _entries(index_block, f"{path.name}: index block"):
        offset, p = _varint(handle, 0, f"{path.name}: index block handle")
        size, _ = _varint(handle, p, f"{path.name}: index block handle")
        data_block = _block(index, offset, size, path, "data block")
        for key, value in _entries(data_block, f"{path.name}: data block at offset {offset}"):
            if key == b"":
                header_seen = True
                _check_header(value, path)
                continue
            name = key.decode("utf-8", errors="replace")
            entries[name] = _entry(name, value)
    if not header_seen:
        raise BundleError(f"{path}: no bundle header entry")
    return entries


def _check_header(message: bytes, path: Path) -> None:
    for number, _, value in _fields(message, f"{path.name}: bundle header"):
        if number == 1 and value != 1:
            raise BundleError(f"{path}: {value} shards; only single-shard bundles are supported")
        if number == 2 and value != 0:
            raise BundleError(f"{path}: big-endian bundle is not supported")


def read_bundle(prefix: os.PathLike | str) -> dict[str, np.ndarray]:
    """Every tensor of a TensorFlow checkpoint, by name, checksums verified.

    Parameters
    ----------
    prefix : path-like
        The checkpoint prefix, e.g. ``.../cadrl_ros/network_01900000``.

    Returns
    -------
    dict of str to numpy.ndarray

    Raises
    ------
    BundleError
        When a file is missing, truncated or altered, naming the block or
        tensor whose checksum or extent is wrong.
    """
    entries = read_index(prefix)
    path = Path(f"{prefix}.data-00000-of-00001")
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise BundleError(f"{path}: no such checkpoint data file") from None
    known = (hashlib.sha256(data).digest(),
             tuple((name, e["offset"], e["size"], e["crc32c"]) for name, e in entries.items()))
    tensors = {}
    for name, e in entries.items():
        if e["dtype"] not in DTYPES:
            raise BundleError(f"tensor {name!r}: dtype {e['dtype']} is not supported")
        raw = data[e["offset"] : e["offset"] + e["size"]]
        if len(raw) != e["size"]:
            raise BundleError(f"tensor {name!r}: {path.name} ends before its {e['size']} bytes "
                              "(truncated)")
        if (known not in _verified and e["crc32c"] is not None
                and _masked(crc32c(raw)) != e["crc32c"]):
            raise BundleError(f"tensor {name!r}: checksum mismatch in {path.name} (altered)")
        dtype = DTYPES[e["dtype"]]
        count = int(np.prod(e["shape"], dtype=np.int64))
        if count * dtype.itemsize != e["size"]:
            raise BundleError(f"tensor {name!r}: {e['size']} bytes do not hold shape "
                              f"{e['shape']} of {dtype}")
        tensors[name] = np.frombuffer(raw, dtype=dtype).reshape(e["shape"]).astype(
            dtype.newbyteorder("="), copy=True)
    _verified.add(known)
    return tensors
