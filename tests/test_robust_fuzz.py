"""Fuzz tests of every loader: random truncation, byte flips, insertions and
deletions, dtype and shape changes must give either a correct load or the
project's own error naming the file -- never another exception, never a
silently different result.

"Correct" means what the damaged file says, within the data contract: a
flipped digit in an annotation is another valid annotation (the pinned
digests, checked by ``fetch --check``, ``reproduce`` and ``evaluate``, catch
that), but a cache entry or a checkpoint must load exactly what was saved or
be refused.  Hypothesis keeps no example database (``database=None``): the
tests write only into temporary folders.
"""

import csv
import shutil
import tempfile
import types
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from crowdnav import authors, cache, grid
from crowdnav.data import DataError, load_grand_central
from crowdnav.data.annotations import parse_annotation
from crowdnav.sim import EpisodeSet
from crowdnav.tfbundle import BundleError, read_bundle

FUZZ = settings(max_examples=60, deadline=None, database=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])


@st.composite
def damaged(draw, original: bytes):
    """``original`` truncated, with bytes flipped, inserted or deleted (one to three edits)."""
    data = bytearray(original)
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["truncate", "flip", "insert", "delete"]))
        at = draw(st.integers(0, max(len(data) - 1, 0)))
        if kind == "truncate":
            del data[at:]
        elif kind == "flip" and data:
            data[at] ^= draw(st.integers(1, 255))
        elif kind == "insert":
            data[at:at] = draw(st.binary(min_size=1, max_size=8))
        elif data:
            del data[at:at + draw(st.integers(1, 16))]
    return bytes(data)


def names_file(err, path) -> bool:
    return str(path) in str(err) or Path(path).name in str(err)


# ---------------------------------------------------------------- annotations

ANNOTATION = b"".join(b"%d %d %d\n" % (100 + 7 * i, 900 - 5 * i, 20 * i) for i in range(12))


@FUZZ
@given(text=damaged(ANNOTATION))
def test_a_damaged_annotation_file_parses_as_written_or_is_refused(text):
    path = Path("/nowhere/000123.txt")
    try:
        points = parse_annotation(path, text)
    except DataError as err:
        assert names_file(err, path) and err.path == path
        return
    # What the file says, and within the contract.
    said = np.array([float(t) for t in text.split()]).reshape(-1, 3)
    assert np.array_equal(points, said)
    x, y, frame = points.T
    assert ((x >= 0) & (x <= grid.WIDTH_PX) & (y >= 0) & (y <= grid.HEIGHT_PX)).all()
    assert (frame % 20 == 0).all() and (np.diff(frame) > 0).all()


@pytest.fixture(scope="module")
def cached_home():
    """A small data home, its parsed annotations and the cache entry holding them."""
    folder = Path(tempfile.mkdtemp(prefix="crowdnav-fuzz-"))
    annotations = folder / "home" / "grand-central" / "Annotation"
    annotations.mkdir(parents=True)
    for i in range(4):
        (annotations / f"{i + 1:06d}.txt").write_bytes(
            b"".join(b"%d %d %d\n" % (50 + 40 * i + 3 * k, 60 + 20 * i + 2 * k, 20 * (k + i))
                     for k in range(6)))
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("CROWDNAV_CACHE", str(folder / "cache"))
        loaded = load_grand_central(folder / "home", min_length=1)
    (entry,) = (folder / "cache").glob("grand-central-*.npz")
    yield folder, loaded, entry.read_bytes(), entry.name
    shutil.rmtree(folder, ignore_errors=True)


def _same(a, b) -> bool:
    return all(np.array_equal(getattr(a, k), getattr(b, k))
               for k in ("ped_id", "offsets", "step", "xy", "interpolated")) \
        and a.n_steps == b.n_steps


@settings(FUZZ, max_examples=40)
@given(data=st.data())
def test_a_damaged_annotation_cache_loads_what_was_saved_or_is_rebuilt(cached_home, data,
                                                                       monkeypatch):
    folder, loaded, original, name = cached_home
    bad = data.draw(damaged(original))
    entry = folder / "cache" / name
    entry.write_bytes(bad)
    monkeypatch.setenv("CROWDNAV_CACHE", str(folder / "cache"))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        again = load_grand_central(folder / "home", min_length=1)
    ours = [w for w in caught if w.category is cache.CacheWarning]
    assert len(ours) <= 1 and all(name in str(w.message) for w in ours)
    assert _same(again, loaded)
    entry.write_bytes(original)


# ---------------------------------------------------------------- episode files

def _episode_file() -> bytes:
    rows = np.array([(10, 5, 5, 5, 20, 15), (200, 1, 1, 30, 60, 59), (4000, 20, 30, 21, 31, 1),
                     (5, 0, 0, 0, 0, 0), (77, 35, 63, 0, 0, 63)], dtype=np.int64)
    episodes = EpisodeSet(rows[:, 0], rows[:, 1:3], rows[:, 3:5], rows[:, 5], 3, (0, 6000))
    with tempfile.TemporaryDirectory() as folder:
        return episodes.save(Path(folder) / "e.csv").read_bytes()


EPISODES = _episode_file()
OPEN = types.SimpleNamespace(n_steps=6001, walkable=np.ones(grid.SHAPE, bool))


@FUZZ
@given(text=damaged(EPISODES))
def test_a_damaged_episode_file_loads_as_written_or_is_refused(text, tmp_path):
    path = tmp_path / "episodes.csv"
    path.write_bytes(text)
    try:
        episodes = EpisodeSet.load(path, OPEN)
    except DataError as err:
        assert names_file(err, path)
        return
    lines = text.decode("utf-8").splitlines()
    said = [[int(v) for v in row] for row in csv.reader(lines[2:]) if row]
    rows = np.column_stack([episodes.start_step, episodes.start, episodes.goal,
                            episodes.optimal_steps])
    assert rows.tolist() == said and len(said) > 0
    chebyshev = grid.chebyshev(rows[:, 1:3], rows[:, 3:5])
    assert ((rows[:, 1:5] >= 0).all() and (rows[:, [1, 3]] < 36).all()
            and (rows[:, [2, 4]] < 64).all())
    assert (rows[:, 5] >= chebyshev).all()
    assert (rows[:, 0] >= 0).all() and (rows[:, 0] <= OPEN.n_steps - 2).all()


# ---------------------------------------------------------------- the authors' arrays

GEN_PATHS = np.array([(10, 5, 5, 5, 20, 15), (200, 1, 1, 30, 60, 59), (4000, 20, 30, 21, 31, 1),
                      (5, 3, 3, 3, 3, 0)], dtype=np.int64)


def _npy(array) -> bytes:
    with tempfile.TemporaryDirectory() as folder:
        np.save(Path(folder) / "a.npy", array)
        return (Path(folder) / "a.npy").read_bytes()


@st.composite
def changed_array(draw, array):
    """The array with its bytes damaged, or of another dtype or shape."""
    kind = draw(st.sampled_from(["bytes", "dtype", "shape"]))
    if kind == "bytes":
        return draw(damaged(_npy(array)))
    if kind == "dtype":
        dtype = draw(st.sampled_from([np.uint8, np.int8, np.int16, np.int32, np.uint64,
                                      np.float32, np.float64, np.bool_, np.complex64]))
        return _npy(array.astype(dtype))
    flat = array.reshape(-1)
    shape = draw(st.sampled_from([(flat.size,), (1, flat.size), (flat.size // 6, 6, 1),
                                  (6, flat.size // 6), (0, 6), ()]))
    return _npy(flat[:int(np.prod(shape))].reshape(shape) if shape else flat[0])


def _paper_home(tmp_path, name, content: bytes) -> Path:
    folder = tmp_path / "home" / "paper-episodes"
    folder.mkdir(parents=True, exist_ok=True)
    (folder / name).write_bytes(content)
    return tmp_path / "home"


def _np_said(content: bytes):
    """What the file holds, read the plain way (None when NumPy cannot read it)."""
    with tempfile.TemporaryDirectory() as folder:
        (Path(folder) / "a.npy").write_bytes(content)
        try:
            return np.load(Path(folder) / "a.npy", allow_pickle=False)
        except Exception:  # noqa: BLE001 -- anything NumPy refuses
            return None


@FUZZ
@given(content=changed_array(GEN_PATHS))
def test_a_changed_gen_paths_loads_as_written_or_is_refused(content, tmp_path):
    home = _paper_home(tmp_path, "gen_paths.npy", content)
    path = home / "paper-episodes" / "gen_paths.npy"
    for load in (lambda: EpisodeSet.from_authors(home, OPEN), lambda: authors.episodes(home)):
        try:
            got = load()
        except DataError as err:
            assert names_file(err, path)
            continue
        rows = (np.column_stack([got.start_step, got.start, got.goal, got.optimal_steps])
                if isinstance(got, EpisodeSet) else got.to_numpy())
        said = _np_said(content)
        assert said is not None and said.dtype == np.int64
        assert np.array_equal(rows, said)


RESULTS = (np.arange(14 * 975, dtype=np.int64).reshape(14, 975) % 97)


@settings(FUZZ, max_examples=40)
@given(content=changed_array(RESULTS))
def test_a_changed_results_loads_as_written_or_is_refused(content, tmp_path):
    home = _paper_home(tmp_path, "results.npy", content)
    try:
        table = authors.published(home)
    except DataError as err:
        assert "results.npy" in str(err)
        return
    said = _np_said(content)
    assert said is not None and said.dtype == np.int64 and (said >= 0).all()
    assert np.array_equal(table.to_numpy().T, said)


# ---------------------------------------------------------------- the checkpoint bundle

@pytest.fixture(scope="module")
def bundle(real_data_home):
    prefix = real_data_home / "cadrl_ros" / "network_01900000"
    files = {s: Path(f"{prefix}{s}").read_bytes() for s in (".index", ".data-00000-of-00001")}
    return files, read_bundle(prefix)


@settings(FUZZ, max_examples=30)
@given(data=st.data())
def test_a_damaged_checkpoint_loads_what_was_saved_or_is_refused(bundle, data, tmp_path):
    files, tensors = bundle
    which = data.draw(st.sampled_from(sorted(files)))
    if which == ".data-00000-of-00001":
        # Edits confined to the 2 MB file's first and last kilobytes keep the
        # example small; a flip anywhere in a tensor is caught by the same CRC.
        head = data.draw(st.booleans())
        original = files[which]
        part = original[:1024] if head else original[-1024:]
        bad = data.draw(damaged(part))
        content = bad + original[1024:] if head else original[:-1024] + bad
    else:
        content = data.draw(damaged(files[which]))
    prefix = tmp_path / "network"
    for suffix, original in files.items():
        Path(f"{prefix}{suffix}").write_bytes(content if suffix == which else original)
    try:
        got = read_bundle(prefix)
    except BundleError as err:
        assert "network" in str(err) or "tensor" in str(err)
        return
    assert sorted(got) == sorted(tensors)
    assert all(np.array_equal(got[k], tensors[k]) for k in tensors)


# ---------------------------------------------------------------- the authors' loop cache

SAVED_RUNS = {"key": {"format": 1, "seed": 0}, "loop": {(0, "bully"): list(range(50))},
              "unfiltered": {"bully": [1.5, 2.5]}}


@FUZZ
@given(data=st.data())
def test_a_damaged_pickle_cache_loads_what_was_saved_or_is_rebuilt(data, tmp_path):
    path = tmp_path / "runs.pkl"
    cache.save_pickle(SAVED_RUNS, path)
    path.write_bytes(data.draw(damaged(path.read_bytes())))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        got = cache.load_or_rebuild(path, cache.load_pickle, lambda: "rebuilt",
                                    expected=(FileNotFoundError, ValueError))
    assert got == SAVED_RUNS or got == "rebuilt"
    assert all(path.name in str(w.message) for w in caught if w.category is cache.CacheWarning)
