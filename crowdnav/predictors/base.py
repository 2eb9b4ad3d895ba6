"""The shared predictor interface and the default occupancy forecast."""

from __future__ import annotations

import inspect
import sys

import numpy as np
from sklearn.exceptions import NotFittedError as _SklearnNotFitted

from crowdnav import grid, provenance
from crowdnav.features import N_FUTURE, N_PAST, check_past

__all__ = ["FAR_SHARE", "FIRST_STEP_PX", "PACKED_BYTES", "ExtensionError", "ForecastError",
           "Forecaster", "NotFittedError", "Predictor", "ask", "check_first_step",
           "check_forecast", "check_occupancy", "clone", "histories_of_steps", "is_extension",
           "occupancy_from_paths", "occupancy_from_paths_of_steps", "one_line", "pack"]

PACKED_BYTES = N_FUTURE * grid.N_ROWS * grid.N_COLS // 8
"""Bytes of one step's ``(5, 36, 64)`` forecast packed by :func:`pack` (1,440:
each layer is 288 whole bytes, so a packed forecast is its five layers'
packed bytes one after another)."""

TABLE_BLOCK = 512
"""Steps predicted in one call by :meth:`Predictor.occupancy_table` for a
row-wise predictor: some 40,000 pedestrians, a few MB of forecasts."""


class NotFittedError(_SklearnNotFitted):
    """``predict`` was called on a predictor that needs ``fit`` first."""


class ForecastError(ValueError):
    """A predictor returned a forecast that is not one (wrong shape, not
    finite, far from where the pedestrians are, or changed its input).  The
    message names the predictor and the step."""


class ExtensionError(RuntimeError):
    """A predictor's or policy's own code raised (or called ``sys.exit``) while
    crowdnav asked it.  The message is one line: the extension, the episode
    and step, and the exception; the whole stack is its ``__cause__``
    (``crowdnav --traceback`` shows it)."""


FIRST_STEP_PX = 150.0
"""How far (px, Euclidean) a forecast's first step may lie from the pedestrian's
last position before it counts as far off.

Pedestrians move about one 30-px cell a step (docs/design.md: Chebyshev cell
moves per step 0: 20.0%, 1: 63.7%, 2: 15.6%, 3+: 0.7%); 150 px is five cells.
Over the 620,567 steps of the annotations, 0.019% of the moves are longer
(the longest, 1,478 px, are annotation glitches): ConstantVelocity, whose
first step repeats the last move, and Perfect, the recorded next position,
are far off for at most 3.7% of the pedestrians at any of the 6,001 steps.  A
forecast in metres (tens, not hundreds) or 1e12 px off the frame is far off
for nearly all."""

FAR_SHARE = 0.5
"""A forecast is refused when more than this share of the pedestrians asked
get a first step more than :data:`FIRST_STEP_PX` away (see there)."""


def _who(predictor) -> str:
    return getattr(predictor, "name", None) or type(predictor).__name__


def is_extension(obj) -> bool:
    """Whether ``obj``'s class is someone else's code, not crowdnav's."""
    return obj is not None and not type(obj).__module__.startswith("crowdnav.")


def one_line(err: BaseException) -> str:
    """``Type: message``, first line only: a one-line error for the command line."""
    text = str(err).strip().splitlines()
    return f"{type(err).__name__}: {text[0][:200]}" if text else type(err).__name__


def _read_only(array):
    """A view of ``array`` that cannot be written (the caller's array stays writeable)."""
    if not isinstance(array, np.ndarray):
        return array
    view = array.view()
    view.flags.writeable = False
    return view


def ask(predictor, method: str, past, ped_id=None, step=None):
    """``predictor.<method>(past, ped_id=..., step=...)``, the way crowdnav asks
    every predictor: with read-only arrays, so that one changing them in place
    (which would change what later steps see) raises; ``sys.exit`` and, from
    someone else's predictor, any exception become one line naming it and
    the step.

    Raises
    ------
    ForecastError
        When it tried to change its input in place.
    ExtensionError
        When it called ``sys.exit``, or an extension's code raised.
    """
    at = f"predictor {_who(predictor)!r} at step {_steps(step)}"
    try:
        return getattr(predictor, method)(_read_only(past), ped_id=_read_only(ped_id),
                                          step=_read_only(step))
    except (ForecastError, NotFittedError, ExtensionError):
        raise
    except ValueError as err:
        if "read-only" in str(err):
            raise ForecastError(f"{at}: {method}() tried to change its input in place; the "
                                "arrays it is handed are read-only (copy them first)") from err
        if is_extension(predictor):
            raise ExtensionError(f"{at}: {method}() raised {one_line(err)}") from err
        raise
    except KeyboardInterrupt:
        print(f"crowdnav: interrupted in {at}, {method}()", file=sys.stderr)
        raise
    except SystemExit as err:
        raise ExtensionError(f"{at}: {method}() called sys.exit({err.code!r})") from err
    except Exception as err:
        if is_extension(predictor):
            raise ExtensionError(f"{at}: {method}() raised {one_line(err)}") from err
        raise


def check_first_step(predictor, step, future, current) -> None:
    """Refuse a forecast whose first step is far from where the pedestrians
    are for most of them (:data:`FIRST_STEP_PX`, :data:`FAR_SHARE`): wrong
    units, or answers off the frame.

    Raises
    ------
    ForecastError
        Naming the predictor, the step and the share of pedestrians far off.
    """
    current = np.asarray(current, dtype=np.float64).reshape(-1, 2)
    first = future[:, 0]
    seen = np.isfinite(first).all(axis=1)
    if not seen.any():
        return
    distance = np.hypot(*(first[seen] - current[seen]).T)
    far = float(np.mean(distance > FIRST_STEP_PX))
    if far > FAR_SHARE:
        raise ForecastError(
            f"predictor {_who(predictor)!r} at step {_steps(step)}: the first forecast step is "
            f"more than {FIRST_STEP_PX:g} px from the pedestrian's last position for {far:.1%} "
            f"of {int(seen.sum())} pedestrians (median {np.median(distance):.4g} px; pedestrians "
            "move about one 30-px cell a step): positions must be px of the frame")


def check_forecast(predictor, step, future, n: int, current=None) -> np.ndarray:
    """``predict``'s answer for ``n`` pedestrians at ``step``, checked where it
    enters the evaluation.

    A forecast must be ``(n, 5, 2)`` px positions, finite.  Positions off the
    frame are allowed for a few pedestrians: extrapolating a glitch in the
    annotations takes :class:`~crowdnav.predictors.ConstantVelocity` to
    ``y = -1230`` px at step 4870, and such a position marks the border cell,
    as it always has; for most of them at once (:func:`check_first_step`) they
    are refused.  NaN
    is accepted only from a predictor that declares ``may_vanish = True``
    (:class:`~crowdnav.predictors.Perfect`: a pedestrian who leaves the
    scene, or is not seen at some step), for both coordinates of a position
    at once.  Anything else would be read silently: NaN marks no cell (the
    run looks like ``--predictor none``), a transposed array reshapes into
    other positions.

    With ``current``, the ``(n, 2)`` positions the pedestrians are at, the
    first step is checked for sense too (:func:`check_first_step`).

    Returns
    -------
    ndarray of float64, shape (n, 5, 2)

    Raises
    ------
    ForecastError
        Naming the predictor, the step and what is wrong.
    """
    at = f"predictor {_who(predictor)!r} at step {_steps(step)}"
    try:
        future = np.asarray(future, dtype=np.float64)
    except (TypeError, ValueError):
        raise ForecastError(f"{at}: predict() returned {type(future).__name__}, not an array "
                            f"of positions ({n}, {N_FUTURE}, 2)") from None
    if future.shape != (n, N_FUTURE, 2):
        raise ForecastError(f"{at}: predict() returned shape {future.shape}, expected "
                            f"({n}, {N_FUTURE}, 2) (pedestrians, steps t+1..t+5, x y px)")
    if np.isinf(future).any():
        raise ForecastError(f"{at}: predict() returned infinite positions")
    gone = np.isnan(future)
    if gone.any():
        if not predictor.may_vanish:
            raise ForecastError(f"{at}: predict() returned NaN positions; a forecast must be "
                                "finite (set may_vanish = True only for a predictor that "
                                "knows when a pedestrian leaves)")
        if (gone.any(axis=2) != gone.all(axis=2)).any():
            raise ForecastError(f"{at}: predict() returned NaN for one coordinate of a "
                                "position; NaN means the pedestrian is nowhere (both x and y)")
    if current is not None and n:
        check_first_step(predictor, step, future, current)
    return future


def check_occupancy(predictor, step, occupied) -> np.ndarray:
    """``occupancy``'s answer at ``step``, checked: ``(5, 36, 64)`` booleans
    (or 0/1 numbers).  Probabilities would be read as "occupied" wherever
    they are not zero.

    Raises
    ------
    ForecastError
        Naming the predictor and the step.
    """
    shape = (N_FUTURE, *grid.SHAPE)
    if type(occupied) is np.ndarray and occupied.dtype == bool and occupied.shape == shape:
        return occupied  # the common answer, checked in one line: the planner asks every step
    at = f"predictor {_who(predictor)!r} at step {_steps(step)}"
    if not isinstance(occupied, np.ndarray):
        try:
            occupied = np.asarray(occupied)
        except (TypeError, ValueError):
            occupied = np.asarray(None)
    if occupied.shape != shape:
        raise ForecastError(f"{at}: occupancy() returned {type(occupied).__name__} of shape "
                            f"{occupied.shape}, expected {shape} booleans (t+1..t+5, rows, "
                            "columns)")
    if occupied.dtype != bool:
        if occupied.dtype.kind not in "biuf" or not np.isin(occupied, (0, 1)).all():
            raise ForecastError(f"{at}: occupancy() returned {occupied.dtype} values other "
                                "than 0 and 1; it must be booleans (threshold probabilities "
                                "yourself)")
        occupied = occupied.astype(bool)
    return occupied


def _steps(step) -> str:
    if np.ndim(step) == 0:
        return str(step)
    step = np.asarray(step)
    return f"{step.min()}..{step.max()}" if step.size else "?"


def occupancy_from_paths(current, future) -> np.ndarray:
    """Rasterise predicted paths into a ``(5, 36, 64)`` occupancy forecast.

    Step ``k`` marks the cells of the segment from the position at ``k - 1``
    (the current one for ``k = 1``) to the position at ``k``, without its
    start cell unless the pedestrian stays in it: a jump of two cells marks
    the cell in between and the one it lands in, not the one it left.
    Positions that are NaN (a pedestrian gone from the scene) mark nothing.

    Parameters
    ----------
    current : array_like, shape (n, 2)
        px positions now.
    future : array_like, shape (n, 5, 2)
        px positions at ``t+1 .. t+5``.
    """
    current = np.asarray(current, dtype=np.float64).reshape(-1, 2)
    return occupancy_from_paths_of_steps(current, future, np.zeros(len(current), np.int64), 1)[0]


def occupancy_from_paths_of_steps(current, future, step_index, n_steps: int) -> np.ndarray:
    """:func:`occupancy_from_paths` of many steps in one vectorised pass.

    Parameters
    ----------
    current : array_like, shape (n, 2)
    future : array_like, shape (n, 5, 2)
        As for :func:`occupancy_from_paths`, for the pedestrians of all steps.
    step_index : array_like of int, shape (n,)
        Which forecast, ``0 .. n_steps - 1``, each pedestrian belongs to.
    n_steps : int

    Returns
    -------
    ndarray of bool, shape (n_steps, 5, 36, 64)
        Forecast ``i`` is :func:`occupancy_from_paths` of the pedestrians
        with ``step_index == i``, bit for bit (a test checks it).
    """
    current = np.asarray(current, dtype=np.float64).reshape(-1, 2)
    future = np.asarray(future, dtype=np.float64).reshape(-1, N_FUTURE, 2)
    step_index = np.asarray(step_index, dtype=np.int64).reshape(-1)
    if not len(current) == len(future) == len(step_index):
        raise ValueError(f"{len(current)} current positions, {len(future)} futures and "
                         f"{len(step_index)} step indices: one of each per pedestrian")
    cells_per_layer = grid.N_ROWS * grid.N_COLS
    occupied = np.zeros(int(n_steps) * N_FUTURE * cells_per_layer, dtype=bool)
    points = np.concatenate([current[:, None], future], axis=1)  # (n, 6, 2)
    valid = np.isfinite(points).all(axis=2)
    cells = grid.px_to_cell(np.where(valid[..., None], points, 0.0))
    flat = cells[..., 0] * grid.N_COLS + cells[..., 1]  # (n, 6)
    # Where layer k (0-based) of each pedestrian's forecast starts in ``occupied``.
    base = (step_index[:, None] * N_FUTURE + np.arange(N_FUTURE)) * cells_per_layer  # (n, 5)
    who, k = np.nonzero(valid[:, 1:] & valid[:, :-1])
    seg, path = grid.rasterise_segments(cells[who, k], cells[who, k + 1])
    if len(seg):
        first = np.r_[True, seg[1:] != seg[:-1]]
        single = np.bincount(seg, minlength=len(who)) == 1
        keep = ~first | single[seg]
        occupied[base[who, k][seg[keep]] + path[keep, 0] * grid.N_COLS + path[keep, 1]] = True
    # A pedestrian who (re)appears at k without a position at k-1 still occupies its cell.
    who, k = np.nonzero(valid[:, 1:] & ~valid[:, :-1])
    occupied[base[who, k] + flat[who, k + 1]] = True
    return occupied.reshape(int(n_steps), N_FUTURE, *grid.SHAPE)


def pack(occupied) -> np.ndarray:
    """``(m, 5, 36, 64)`` boolean forecasts as ``(m, 1440)`` bytes (``np.packbits``)."""
    occupied = np.asarray(occupied, dtype=bool)
    return np.packbits(occupied.reshape(len(occupied), -1), axis=1)


def present_at_steps(trajectories, steps) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Who is present at each of many steps, as one flat list.

    Parameters
    ----------
    trajectories : crowdnav.data.Trajectories
    steps : ndarray of int
        Sorted, distinct.

    Returns
    -------
    step_index : ndarray of int
        For each entry, its step's position in ``steps``.
    trajectory : ndarray of int
        The trajectory present.
    row : ndarray of int
        Its row at that step, as :func:`crowdnav.features.scene_history`
        finds it; within a step, in the order that function lists them.
    """
    steps = np.asarray(steps, dtype=np.int64)
    wanted = np.zeros(trajectories.n_steps + 1, dtype=bool)
    wanted[steps[(steps >= 0) & (steps < trajectories.n_steps)]] = True
    # In row order, which is scene_history's order within a step (a stable
    # sort of the rows by step).
    rows = np.flatnonzero(wanted[trajectories.step])
    rows = rows[np.argsort(trajectories.step[rows], kind="stable")]
    trajectory = trajectories.row_trajectory[rows]
    step = trajectories.step[rows]
    row = trajectories.offsets[trajectory] + (step - trajectories.first_step[trajectory])
    return np.searchsorted(steps, step), trajectory, row


def histories_of_steps(trajectories, steps) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`crowdnav.features.scene_history` of many steps at once.

    Returns
    -------
    step_index : ndarray of int, shape (n,)
        Each pedestrian's step, as a position in ``steps``.
    ped_id : ndarray of int, shape (n,)
    past : ndarray, shape (n, 5, 2)
        The very positions ``scene_history`` gives at each step.
    """
    index, trajectory, row = present_at_steps(trajectories, steps)
    since = row - trajectories.offsets[trajectory]
    back = np.minimum(np.arange(N_PAST - 1, -1, -1)[None, :], since[:, None])
    return index, trajectories.ped_id[trajectory], trajectories.xy[row[:, None] - back]


def _declares(predictor, flag: str) -> bool:
    """Whether the class that defines ``predict`` also sets ``flag`` (a
    subclass that redefines ``predict`` does not inherit the promise)."""
    for cls in type(predictor).__mro__:
        if "predict" in vars(cls):
            return bool(vars(cls).get(flag, False))
    return False


def _init_params(cls) -> list[str]:
    """The names of ``cls.__init__``'s parameters, in the signature's order.

    As scikit-learn's ``BaseEstimator._get_param_names``, except that the
    order is the signature's (not sorted), so that metadata built from
    :meth:`Forecaster.get_params` keeps the order it has always had.
    """
    if cls.__init__ is object.__init__:
        return []
    names = []
    for param in list(inspect.signature(cls.__init__).parameters.values())[1:]:
        if param.kind in (param.VAR_POSITIONAL, param.VAR_KEYWORD):
            raise TypeError(f"{cls.__name__}.__init__ takes *{param.name}: a predictor names "
                            "each of its parameters, so that get_params can list them")
        names.append(param.name)
    return names


class Forecaster:
    """Base class of what a planner asks: the cells occupied at ``t+1 .. t+5``.

    A forecaster answers :meth:`occupancy`; :class:`Predictor`, its subclass,
    also forecasts positions (``predict``) and is what the paper's
    predictors are.  A forecaster that has no positions to give
    (:class:`~crowdnav.predictors.NoisyOracle`, which forgets cells, and
    :class:`~crowdnav.predictors.Precomputed`, a table of forecasts) is a
    forecaster and no more.

    Its parameters are the arguments of ``__init__``, each kept as the
    attribute of the same name (scikit-learn's convention): :meth:`get_params`
    reads them, :meth:`set_params` sets them, :func:`clone` copies them into
    a new, unfitted forecaster.

    The methods take the pedestrians present at one step ``t``:

    past : array_like, shape (n, 5, 2)
        px positions at ``t-4 .. t``, oldest first, padded at the front by
        repeating the earliest for pedestrians seen less than 5 steps
        (:func:`crowdnav.features.scene_history` builds it).
    ped_id : array_like of int, shape (n,), optional
        Who they are (only :class:`~crowdnav.predictors.Perfect` needs it).
    step : int, optional
        The current step ``t`` (likewise).
    """

    name = "predictor"
    needs_fit = False
    _fitted = False
    uses_history = True
    """Whether :meth:`occupancy` reads the pedestrians' histories (``past``,
    ``ped_id``).  A forecaster that answers from the step alone (a table of
    forecasts by step) sets it False, and the policies then pass None
    rather than build the histories."""
    precomputable = True
    """Whether its forecast for a step depends on that step alone (through
    the pedestrians' histories, ids and the step), so that one table by step
    can answer for every episode; :func:`crowdnav.evaluate.evaluate` then
    builds that table once.  Set it to False for a predictor that keeps
    state from one call to the next; one that draws anew in every episode
    (overrides :meth:`reset`) is never precomputed."""
    runtime_params: tuple[str, ...] = ()
    """Parameters that say how to run, not what is learned (the forest's ``n_jobs``):
    left out of :meth:`model_params`."""
    model_sha256: str | None = None
    """The sha256 of the model file it was loaded from (set by every subclass's
    ``load``, :func:`crowdnav.provenance.stamping`); saved records state it."""

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        provenance.wrap_load(cls)

    def fit(self, trajectories) -> Forecaster:
        """Learn from :class:`crowdnav.data.Trajectories`; returns ``self``.
        The default learns nothing."""
        self._fitted = True
        return self

    def _check_fitted(self) -> None:
        if self.needs_fit and not self._fitted:
            raise NotFittedError(
                f"{type(self).__name__} is not fitted yet; call fit(trajectories) first"
            )

    def reset(self, rng=None) -> None:
        """Start an episode: called by a policy at the start of every episode
        with that episode's :class:`numpy.random.Generator`, from which a
        stochastic forecaster draws.  The default does nothing: a
        deterministic forecaster has nothing to reset (and one that does
        override it is never precomputed, see :attr:`precomputable`)."""

    def occupancy(self, past, ped_id=None, step=None) -> np.ndarray:  # pragma: no cover
        """Cells forecast occupied at ``t+1 .. t+5``, booleans of shape ``(5, 36, 64)``."""
        raise NotImplementedError

    def occupancy_table(self, scene, steps) -> np.ndarray | None:
        """:meth:`occupancy` at every step of ``steps`` in one pass, packed;
        None (the default) when there is no such pass and
        :func:`~crowdnav.predictors.precompute` asks step by step.  See
        :meth:`Predictor.occupancy_table`."""
        return None

    def get_params(self) -> dict:
        """The parameters of ``__init__`` and their values, in the signature's order.

        Raises
        ------
        AttributeError
            Naming a parameter that ``__init__`` does not keep as the attribute
            of its name.
        """
        out = {}
        for name in _init_params(type(self)):
            try:
                out[name] = getattr(self, name)
            except AttributeError:
                raise AttributeError(
                    f"{type(self).__name__} keeps no attribute {name!r}: a predictor keeps each "
                    "parameter of __init__ as the attribute of its name (scikit-learn's "
                    "convention), so that get_params, set_params and clone find it") from None
        return out

    def model_params(self) -> dict:
        """:meth:`get_params` but :attr:`runtime_params`: what shapes the model, as a
        saved model's metadata records it and a cached model is compared by."""
        return {k: v for k, v in self.get_params().items() if k not in self.runtime_params}

    def set_params(self, **params) -> Forecaster:
        """Set parameters by name, checked as ``__init__`` checks them; returns ``self``.

        What was fitted is kept (as in scikit-learn): refit after changing a
        parameter that shapes the model.
        """
        names = _init_params(type(self))
        unknown = sorted(set(params) - set(names))
        if unknown:
            raise ValueError(f"{type(self).__name__} has no parameter {', '.join(unknown)}; "
                             f"its parameters: {', '.join(names) or 'none'}")
        checked = type(self)(**{**self.get_params(), **params})
        for name in params:
            setattr(self, name, getattr(checked, name))
        return self

    def __repr__(self) -> str:
        try:
            params = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        except AttributeError:  # a parameter not kept: say so in get_params, not here
            params = "..."
        return f"{type(self).__name__}({params})"


def clone(forecaster: Forecaster) -> Forecaster:
    """A new, unfitted forecaster with the same parameters (scikit-learn's ``clone``).

    The parameter values themselves are not copied: a
    :class:`~crowdnav.predictors.NoisyOracle`'s clone shares its fitted oracle.
    """
    return type(forecaster)(**forecaster.get_params())


class Predictor(Forecaster):
    """Base class: forecast the next 5 positions of the pedestrians in a scene.

    Subclasses implement :meth:`predict`; :meth:`fit` defaults to learning
    nothing and :meth:`occupancy` to rasterising the predicted paths.  The
    arguments are those of :class:`Forecaster`.
    """

    rowwise = False
    """Each pedestrian's forecast depends on its own history alone (not on
    the others present), so many steps can be predicted in one call."""
    by_step = False
    """``predict`` groups the pedestrians it is given by their ``step`` and
    forecasts each group as if asked alone, so it too can be asked about
    many steps in one call."""
    may_vanish = False
    """Whether :meth:`predict` may return NaN for a pedestrian who leaves the
    scene (see :func:`check_forecast`)."""

    def predict(self, past, ped_id=None, step=None) -> np.ndarray:  # pragma: no cover
        """px positions at ``t+1 .. t+5`` of each pedestrian, shape ``(n, 5, 2)``."""
        raise NotImplementedError

    def occupancy(self, past, ped_id=None, step=None) -> np.ndarray:
        """Cells predicted occupied at ``t+1 .. t+5``, shape ``(5, 36, 64)``."""
        past = check_past(past)
        future = check_forecast(self, step, ask(self, "predict", past, ped_id, step), len(past),
                                current=past[:, -1])
        return occupancy_from_paths(past[:, -1], future)

    def occupancy_table(self, scene, steps) -> np.ndarray | None:
        """:meth:`occupancy` at every step of ``steps``, in one vectorised pass.

        Parameters
        ----------
        scene : crowdnav.sim.Scene
            Whose pedestrians are asked about (``scene.history(t)``).
        steps : ndarray of int, shape (m,)
            Sorted, distinct steps of the recording.

        Returns
        -------
        ndarray of uint8, shape (m, 1440) or None
            :func:`pack` of each step's forecast, equal bit for bit to asking
            :meth:`occupancy` at that step; None when the predictor has no
            such pass, and :func:`~crowdnav.predictors.precompute` asks it
            step by step.

        Notes
        -----
        The default serves a predictor that is ``rowwise`` (each
        pedestrian's forecast depends on its own history alone) or
        ``by_step`` (declared by the class that defines ``predict``) and
        keeps the default
        :meth:`occupancy`: it predicts :data:`TABLE_BLOCK` steps' pedestrians
        per call and rasterises them with
        :func:`occupancy_from_paths_of_steps`.  Others return None unless
        they override this method (:class:`~crowdnav.predictors.Perfect`,
        :class:`~crowdnav.predictors.Baseline`).
        """
        many_steps = _declares(self, "rowwise") or _declares(self, "by_step")
        if not (many_steps and type(self).occupancy is Predictor.occupancy):
            return None
        return self._paths_table(scene, steps)

    def _paths_table(self, scene, steps) -> np.ndarray:
        """:meth:`occupancy_table` of the forecast paths rasterised (the default
        :meth:`occupancy`), :data:`TABLE_BLOCK` steps' pedestrians per call."""
        self._check_fitted()
        steps = np.asarray(steps, dtype=np.int64)
        out = np.zeros((len(steps), PACKED_BYTES), dtype=np.uint8)
        for lo in range(0, len(steps), TABLE_BLOCK):
            block = steps[lo:lo + TABLE_BLOCK]
            index, ids, past = histories_of_steps(scene.trajectories, block)
            # Row-wise or by step: predicting many steps' pedestrians together
            # gives each the numbers of predicting its step alone.
            future = check_forecast(self, block[index], ask(
                self, "predict", check_past(past), ids, block[index]), len(past),
                current=past[:, -1])
            out[lo:lo + len(block)] = pack(
                occupancy_from_paths_of_steps(past[:, -1], future, index, len(block)))
        return out
