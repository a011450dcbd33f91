"""fastslow from Python: safe predictive learning control ("Learn Fast, Forget Slow").

The Rust library's learners, tube MPC and simulated Grizzly, with numpy arrays in and out:

- :func:`fit` and :class:`Nig` — weighted Bayesian linear regression, the posterior (8)-(11),
  the recursive update, the re-weighting (14)-(15), the Student-t predictive;
- :class:`Learner` — the actuator learners ``static``, ``fast``, ``longterm``, ``fastslow``,
  ``gp`` (keyword arguments = the learner configuration keys);
- :class:`Simulator` — the simulated Grizzly on a built-in course;
- :class:`Controller` — the tube MPCC path-following controller (keyword arguments = the
  controller configuration keys);
- :func:`run_closed_loop` — one run of learner + controller + simulator, step by step in Python;
- :func:`evaluate` — multi-step predictive evaluation (M-RMSE, M-RMSZ) of a learner on a log;
- :func:`run_scenario` — a scenario file (or built-in name) in closed loop, as ``fastslow run``;
- :mod:`fastslow.gym` — a Gymnasium environment (``pip install ./python[gym]``).

Every error of the library is raised as :class:`FastslowError` (a ``ValueError``) with the
library's message. Long calls release the GIL. Tables are dicts of equal-length numpy columns
(``pandas.DataFrame(table)`` or ``pyarrow.table(table)`` read them as they are).
"""

from __future__ import annotations

import json
import math
from typing import Any, Dict, Iterable, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _fastslow
from ._fastslow import FastslowError

__all__ = [
    "DT",
    "LEARNER_NAMES",
    "COURSE_NAMES",
    "SCENARIO_NAMES",
    "FastslowError",
    "fit",
    "Nig",
    "Learner",
    "Simulator",
    "Controller",
    "run_closed_loop",
    "upcoming_vertices",
    "evaluate",
    "run_scenario",
    "run_seed",
    "default_config",
]

#: Control period of the robot and the controller (s).
DT: float = _fastslow.DT
#: Names accepted by :class:`Learner`.
LEARNER_NAMES: Tuple[str, ...] = tuple(_fastslow.LEARNER_NAMES)
#: Built-in courses of :class:`Simulator` and :class:`Controller`.
COURSE_NAMES: Tuple[str, ...] = tuple(_fastslow.COURSE_NAMES)
#: Built-in scenarios of :func:`run_scenario`.
SCENARIO_NAMES: Tuple[str, ...] = tuple(_fastslow.SCENARIO_NAMES)

ArrayLike = Any
Model = Dict[str, Dict[str, Any]]
Table = Dict[str, np.ndarray]


# --------------------------------------------------------------------------------------------
# conversions


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"cannot use a {type(o).__name__} as a configuration value")


def _config_json(config: Mapping[str, Any], what: str) -> str:
    try:
        return json.dumps(dict(config), default=_json_default, allow_nan=False)
    except (TypeError, ValueError) as e:
        raise FastslowError(f"{what}: {e}") from None


def _floats(a: ArrayLike, name: str, ndim: int, cols: Optional[int] = None) -> np.ndarray:
    try:
        arr = np.asarray(a, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise FastslowError(f"{name}: not an array of numbers ({e})") from None
    if arr.ndim != ndim:
        raise FastslowError(f"{name}: expected a {ndim}-d array, got shape {arr.shape}")
    if cols is not None and arr.shape[-1] != cols:
        raise FastslowError(f"{name}: expected {cols} columns, got shape {arr.shape}")
    return arr


def _regressors(x: ArrayLike, name: str = "x") -> np.ndarray:
    arr = _floats(x, name, np.ndim(x) if np.ndim(x) in (1, 2) else 2)
    return arr.reshape(-1, 1) if arr.ndim == 1 else arr


def _matrix(flat: Sequence[float], d: int) -> np.ndarray:
    return np.asarray(flat, dtype=np.float64).reshape(d, d)


def _model_tuple(model: Model) -> Tuple[Any, Any]:
    def one(axis: str) -> Tuple[list, list, float]:
        try:
            m = model[axis]
            w = _floats(m["w"], f"model[{axis!r}]['w']", 1, None)
            c = _floats(m["w_cov"], f"model[{axis!r}]['w_cov']", 2, None)
            nv = float(m["noise_var"])
        except (KeyError, TypeError) as e:
            raise FastslowError(
                f"model: expected {{'v': {{'w', 'w_cov', 'noise_var'}}, 'omega': {{...}}}} "
                f"({type(e).__name__}: {e})"
            ) from None
        if w.shape != (2,) or c.shape != (2, 2):
            raise FastslowError(
                f"model[{axis!r}]: w must have shape (2,) and w_cov (2, 2), got {w.shape} "
                f"and {c.shape}"
            )
        return (w.tolist(), c.tolist(), nv)

    return (one("v"), one("omega"))


def _model_dict(t: Tuple[Any, Any]) -> Model:
    def one(a: Any) -> Dict[str, Any]:
        w, c, nv = a
        return {
            "w": np.asarray(w, dtype=np.float64),
            "w_cov": np.asarray(c, dtype=np.float64),
            "noise_var": float(nv),
        }

    return {"v": one(t[0]), "omega": one(t[1])}


def _table(columns: Mapping[str, list]) -> Table:
    out: Table = {}
    for k, v in columns.items():
        if v and isinstance(v[0], str):
            out[k] = np.asarray(v, dtype=object)
        else:
            out[k] = np.asarray(v)
    return out


def default_config(kind: str) -> Dict[str, Any]:
    """The library's default configuration (the paper's values) of ``kind``: ``learner``
    (:class:`Learner`'s keys), ``controller`` (:class:`Controller`'s) or ``simulator``
    (:class:`Simulator`'s ``config``). Every key shown can be given; nested tables may be given
    in part (e.g. ``weights={'contouring': 300}``): the rest keeps its default."""
    return json.loads(_fastslow.default_config(str(kind)))


# --------------------------------------------------------------------------------------------
# Bayesian linear regression


class Nig:
    """A Normal-Inverse-Gamma distribution NIG(w, σ² | w_N, V_N, a_N, b_N) (prior or posterior).

    ``w | σ² ~ N(w_N, σ² V_N)``, ``σ² ~ IG(a_N, b_N)``, for ``y = wᵀx + η``, ``η ~ N(0, σ²)``,
    with regressors of dimension 1 to 6.

    Build it from ``Nig(w0, V0, a0, b0)``, :meth:`from_precision`, :meth:`from_strength` (the
    prior that counts as ``n0`` points, as fastslow's learners use) or :func:`fit`.

    Raises:
        FastslowError: non-finite values, ``V0`` not symmetric positive definite, ``a0 <= 0`` or
            ``b0 <= 0``.
    """

    __slots__ = ("_inner",)

    def __init__(self, w0: ArrayLike, V0: ArrayLike, a0: float, b0: float) -> None:
        w = _floats(w0, "w0", 1)
        v = _floats(V0, "V0", 2)
        self._inner = _fastslow.Nig(w.tolist(), v.ravel().tolist(), float(a0), float(b0))

    @classmethod
    def _wrap(cls, inner: Any) -> "Nig":
        obj = cls.__new__(cls)
        obj._inner = inner
        return obj

    @classmethod
    def from_precision(cls, w: ArrayLike, precision: ArrayLike, a: float, b: float) -> "Nig":
        """A NIG from its mean ``w``, precision ``Λ = V⁻¹``, shape ``a`` and scale ``b``."""
        wa = _floats(w, "w", 1)
        p = _floats(precision, "precision", 2)
        return cls._wrap(
            _fastslow.Nig.from_precision(wa.tolist(), p.ravel().tolist(), float(a), float(b))
        )

    @classmethod
    def from_strength(
        cls, w0: ArrayLike, noise_var: float, n0: float, second_moment: ArrayLike
    ) -> "Nig":
        """The prior worth ``n0`` data points: ``V0⁻¹ = n0·E[xxᵀ]``, ``a0 = n0/2``,
        ``b0 = a0·noise_var``.

        Args:
            w0: nominal weights.
            noise_var: prior noise variance σ₀².
            n0: prior strength N₀ (points).
            second_moment: ``E[xxᵀ]`` of typical regressors (symmetric positive definite).
        """
        w = _floats(w0, "w0", 1)
        m = _floats(second_moment, "second_moment", 2)
        return cls._wrap(
            _fastslow.Nig.from_strength(w.tolist(), float(noise_var), float(n0), m.ravel().tolist())
        )

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Nig":
        """From a dict with ``w`` (or ``w0``), ``precision`` or ``V`` (or ``V0``), ``a``, ``b``
        (or ``a0``, ``b0``) — e.g. the output of :func:`fit`."""
        w = d["w"] if "w" in d else d["w0"]
        a = d["a"] if "a" in d else d["a0"]
        b = d["b"] if "b" in d else d["b0"]
        if "precision" in d:
            return cls.from_precision(w, d["precision"], a, b)
        return cls(w, d["V"] if "V" in d else d["V0"], a, b)

    @property
    def dim(self) -> int:
        """Regressor dimension d."""
        return self._inner.dim

    @property
    def mean(self) -> np.ndarray:
        """Mean weights ``w_N``, shape (d,)."""
        return np.asarray(self._inner.mean)

    @property
    def V(self) -> np.ndarray:
        """Covariance factor ``V_N`` (the weights' covariance given σ² is σ²V_N), (d, d)."""
        return _matrix(self._inner.cov_factor, self.dim)

    @property
    def precision(self) -> np.ndarray:
        """Precision ``Λ_N = V_N⁻¹``, (d, d)."""
        return _matrix(self._inner.precision, self.dim)

    @property
    def a(self) -> float:
        """Shape ``a_N``."""
        return self._inner.a

    @property
    def b(self) -> float:
        """Scale ``b_N``."""
        return self._inner.b

    @property
    def noise_var(self) -> float:
        """``b_N / a_N``: the noise variance fastslow hands to the controller."""
        return self._inner.noise_var

    @property
    def weight_cov(self) -> np.ndarray:
        """``(b_N/a_N)·V_N``: the scale matrix of the weights' Student-t marginal (13)."""
        return _matrix(self._inner.weight_cov, self.dim)

    @property
    def dof(self) -> float:
        """Degrees of freedom ``2a_N`` of the marginals and the predictive."""
        return self._inner.dof

    def to_dict(self) -> Dict[str, Any]:
        """``{'w', 'V', 'precision', 'a', 'b', 'noise_var', 'weight_cov', 'dof'}``."""
        return {
            "w": self.mean,
            "V": self.V,
            "precision": self.precision,
            "a": self.a,
            "b": self.b,
            "noise_var": self.noise_var,
            "weight_cov": self.weight_cov,
            "dof": self.dof,
        }

    def posterior(
        self, x: ArrayLike, y: ArrayLike, weights: Optional[ArrayLike] = None
    ) -> "Nig":
        """The posterior (8)-(11) of weighted data with this NIG as the prior (a new NIG).

        Args:
            x: regressors, shape (n, d) (or (n,) for d = 1).
            y: targets, shape (n,).
            weights: data weights ``l_i`` in [0, 1], shape (n,); all 1 when omitted.
        """
        xa, ya, wa = _data(x, y, weights)
        return Nig._wrap(self._inner.posterior(xa, ya, wa))

    def update(self, x: ArrayLike, y: float, weight: float = 1.0) -> None:
        """Recursive one-point update with weight ``weight`` (in place); the same result as
        :meth:`posterior` of that one point. The model is unchanged on error."""
        self._inner.update(_floats(x, "x", 1).tolist(), float(y), float(weight))

    def reweight(self, n0: float) -> None:
        """Re-weighting (14)-(15) that keeps the strength at ``n0`` points (in place):
        ``V ← (n0+1)/n0·V``, ``a, b ← n0/(n0+1)·(a, b)``."""
        self._inner.reweight(float(n0))

    def adapt(self, x: ArrayLike, y: float, n0: float) -> None:
        """Fast adaptation (Sec. IV-B.1): :meth:`update` with weight 1, then :meth:`reweight`."""
        self._inner.adapt(_floats(x, "x", 1).tolist(), float(y), float(n0))

    def predict(self, x: ArrayLike) -> Dict[str, Any]:
        """Posterior predictive Student-t of ``y`` at each row of ``x`` (shape (n, d), or (d,)
        for one point).

        Returns:
            ``{'mean': (n,), 'scale2': (n,), 'dof': float, 'var': (n,)}`` with
            ``scale2 = (b/a)(1 + xᵀVx)`` and ``var = scale2·dof/(dof-2)`` (NaN for dof ≤ 2).
        """
        xa = _floats(x, "x", np.ndim(x) if np.ndim(x) in (1, 2) else 2)
        if xa.ndim == 1:
            xa = xa.reshape(1, -1)
        if xa.shape[1] != self.dim:
            raise FastslowError(f"x: expected {self.dim} columns, got shape {xa.shape}")
        loc, scale2, dof = self._inner.predict(xa.ravel().tolist())
        s2 = np.asarray(scale2)
        var = s2 * dof / (dof - 2.0) if dof > 2.0 else np.full_like(s2, math.nan)
        return {"mean": np.asarray(loc), "scale2": s2, "dof": dof, "var": var}

    def log_marginal_likelihood(
        self, x: ArrayLike, y: ArrayLike, weights: Optional[ArrayLike] = None
    ) -> float:
        """``ln p(D)``: the evidence of weighted data under this NIG as the prior."""
        xa, ya, wa = _data(x, y, weights)
        return self._inner.log_marginal_likelihood(xa, ya, wa)

    def copy(self) -> "Nig":
        """An independent copy."""
        return Nig._wrap(self._inner.copy())

    def __repr__(self) -> str:
        return repr(self._inner)


def _data(
    x: ArrayLike, y: ArrayLike, weights: Optional[ArrayLike]
) -> Tuple[list, list, Optional[list]]:
    xa = _regressors(x)
    ya = _floats(y, "y", 1)
    if xa.shape[0] != ya.shape[0]:
        raise FastslowError(f"x has {xa.shape[0]} rows, y has {ya.shape[0]} entries")
    wa = None
    if weights is not None:
        w = _floats(weights, "weights", 1)
        if w.shape[0] != ya.shape[0]:
            raise FastslowError(f"weights has {w.shape[0]} entries, y has {ya.shape[0]}")
        wa = w.tolist()
    return xa.ravel().tolist(), ya.tolist(), wa


def fit(
    x: ArrayLike,
    y: ArrayLike,
    weights: Optional[ArrayLike] = None,
    prior: Union[None, Nig, Mapping[str, Any]] = None,
) -> Dict[str, Any]:
    """The weighted BLR posterior, eqs. (8)-(11) of the paper.

    ``Λ_N = Λ_0 + XᵀLX``, ``w_N = Λ_N⁻¹(Λ_0 w_0 + XᵀLy)``, ``a_N = a_0 + tr(L)/2``,
    ``b_N = b_0 + ½(w_0ᵀΛ_0 w_0 + yᵀLy − w_NᵀΛ_N w_N)``, with ``L = diag(weights)``.

    Args:
        x: regressors, shape (n, d) with 1 ≤ d ≤ 6 (or (n,) for d = 1).
        y: targets, shape (n,).
        weights: data weights in [0, 1], shape (n,); all 1 when omitted.
        prior: a :class:`Nig`, a dict accepted by :meth:`Nig.from_dict`, or ``None`` for the
            non-informative prior (``Λ_0 = 0``, ``a_0 = b_0 = 0``; needs ``XᵀLX`` positive
            definite).

    Returns:
        ``{'w': (d,), 'V': (d, d), 'precision': (d, d), 'a', 'b', 'noise_var',
        'weight_cov': (d, d), 'dof'}`` (see :meth:`Nig.to_dict`).

    Raises:
        FastslowError: shapes that do not match, non-finite data, weights outside [0, 1], an
            improper posterior.
    """
    xa, ya, wa = _data(x, y, weights)
    d = _regressors(x).shape[1]
    if prior is None:
        return Nig._wrap(_fastslow.Nig.noninformative(d, xa, ya, wa)).to_dict()
    p = prior if isinstance(prior, Nig) else Nig.from_dict(prior)
    if p.dim != d:
        raise FastslowError(f"prior has dimension {p.dim}, x has {d} columns")
    return Nig._wrap(p._inner.posterior(xa, ya, wa)).to_dict()


# --------------------------------------------------------------------------------------------
# learners


class Learner:
    """An actuator learner of fastslow (paper Sec. IV-B).

    Args:
        name: ``static`` (the nominal prior), ``fast`` (fast adaptation), ``longterm`` (run
            selection on the static prior), ``fastslow`` (the paper's method), ``gp`` (the GP
            baseline).
        **config: learner configuration keys, exactly those of the scenario files and of
            ``fastslow_learn::LearnerConfig`` (e.g. ``n0=100``, ``alpha=0.05``,
            ``prior_omega={'w0': [...], 'noise_var': 0.04, 'second_moment': [[...], [...]]}``);
            the paper's defaults for keys not given. Unknown keys raise.

    Protocol per run: :meth:`start_run`; at every control step first :meth:`observe` the newest
    complete sample (the command applied at k−1 and the measured rates at k−1 and k), then
    :meth:`model` for the horizon from step k; finally :meth:`finish_run`.

    Raises:
        FastslowError: unknown name, unknown key or a value out of its range.
    """

    def __init__(self, name: str, **config: Any) -> None:
        self._inner = _fastslow.Learner(str(name), _config_json(config, "learner config"))

    @property
    def name(self) -> str:
        """The learner's name."""
        return self._inner.name

    def start_run(self) -> None:
        """A new run starts (live data cleared; ``fast`` restarts from the static prior)."""
        self._inner.start_run()

    def finish_run(self) -> None:
        """The run is over: its data become past experience of the long-term learners."""
        self._inner.finish_run()

    def observe(
        self,
        v_cmd: float,
        v: float,
        v_next: float,
        omega_cmd: float,
        omega: float,
        omega_next: float,
        vertex: Optional[int] = None,
        dt: float = DT,
    ) -> None:
        """Feed the newest complete sample from measurements.

        The regressors are ``x^v = [v_cmd, v]``, ``x^ω = [omega_cmd, omega]`` (command applied
        at step k−1 and the measured rate at k−1) and the targets the measured rate changes
        ``(v_next − v)/dt``, ``(omega_next − omega)/dt``. A NaN makes that actuator's sample
        missing. ``vertex`` is the path vertex at step k−1 (needed by the long-term learners to
        find the upcoming section in past runs).

        Raises:
            FastslowError: an infinite value or a bad ``dt``; the learner is unchanged then.
        """
        self._inner.observe(
            float(v_cmd),
            float(v),
            float(v_next),
            float(omega_cmd),
            float(omega),
            float(omega_next),
            None if vertex is None else int(vertex),
            float(dt),
        )

    def observe_sample(
        self,
        x_v: Optional[ArrayLike],
        y_v: Optional[float],
        x_omega: Optional[ArrayLike],
        y_omega: Optional[float],
        vertex: Optional[int] = None,
    ) -> None:
        """Feed a sample given directly as regressors ``[u_cmd, state]`` and rates (``None``:
        that actuator's sample is missing)."""

        def vec(x: Optional[ArrayLike], n: str) -> Optional[list]:
            if x is None:
                return None
            a = _floats(x, n, 1)
            if a.shape != (2,):
                raise FastslowError(f"{n}: expected shape (2,), got {a.shape}")
            return a.tolist()

        self._inner.observe_sample(
            vec(x_v, "x_v"),
            None if y_v is None else float(y_v),
            vec(x_omega, "x_omega"),
            None if y_omega is None else float(y_omega),
            None if vertex is None else int(vertex),
        )

    def model(self, vertex: Optional[int] = None, upcoming: int = 0) -> Model:
        """The model of both actuators for the horizon ahead.

        Args:
            vertex: the current path vertex (``None``: no path; whole past runs are used).
            upcoming: how many vertices ahead the horizon reaches (see
                :func:`upcoming_vertices`).

        Returns:
            ``{'v': {'w': (2,), 'w_cov': (2, 2), 'noise_var': float}, 'omega': {...}}``: mean
            weights, weight covariance ``(b/a)V`` and noise variance ``b/a`` per actuator — what
            :meth:`Controller.step` takes.
        """
        return _model_dict(
            self._inner.model(None if vertex is None else int(vertex), int(upcoming))
        )

    def selection(self) -> Optional[Dict[str, Dict[str, float]]]:
        """Run selection behind the latest :meth:`model` (long-term learners; ``None``
        otherwise): per axis the number of accepted past runs and their total weight."""
        s = self._inner.selection()
        if s is None:
            return None
        return {
            "v": {"accepted": s[0][0], "total_weight": s[0][1]},
            "omega": {"accepted": s[1][0], "total_weight": s[1][1]},
        }

    def __repr__(self) -> str:
        return f"Learner({self.name!r})"


# --------------------------------------------------------------------------------------------
# simulator


class Simulator:
    """The simulated Clearpath Grizzly on a built-in course (``crates/sim``).

    Args:
        course: ``fig4``, ``circle`` or ``offroad``.
        config: an operating configuration name (``nominal``, ``loaded``, ``understeer``,
            ``oversteer``, ``loaded-understeer``, ``loaded-oversteer``), or a dict of plant
            configuration keys (those of ``fastslow_sim::PlantConfig``: ``configuration``,
            ``disturbance={'from_vertex': 100, 'omega_factor': 0.5}``,
            ``process_noise_scale``, ``measurement_noise_scale``, ``latency``, ``limits``, ...).
        seed: seed of every random draw (overrides ``config['seed']``); same seed, same run.

    Raises:
        FastslowError: unknown course, configuration or key, or a bad value.
    """

    def __init__(
        self,
        course: str = "circle",
        config: Union[None, str, Mapping[str, Any]] = None,
        seed: Optional[int] = None,
    ) -> None:
        if config is None:
            cfg: Dict[str, Any] = {}
        elif isinstance(config, str):
            cfg = {"configuration": config}
        else:
            cfg = dict(config)
        if seed is not None:
            cfg["seed"] = int(seed)
        self._inner = _fastslow.Simulator(str(course), _config_json(cfg, "simulator config"))

    def reset(self, seed: Optional[int] = None) -> np.ndarray:
        """Back to the start at rest; the random stream is re-seeded (with ``seed`` if given).
        Returns the first measurement."""
        if seed is None:
            self._inner.reset()
        else:
            self._inner.reseed(int(seed))
        return self.measurement

    def step(self, v_cmd: float, omega_cmd: float) -> Dict[str, Any]:
        """Apply the command ``(v_cmd, omega_cmd)`` for one period :data:`DT`.

        The plant applies its latency (if set), rate and magnitude limits, the configuration's
        steer factor and the disturbance, then integrates. Returns ``{'commanded', 'applied',
        'omega_factor', 'terrain', 'vertex', 't'}``.

        Raises:
            FastslowError: a non-finite command (the plant is unchanged).
        """
        info = self._inner.step(float(v_cmd), float(omega_cmd))
        info["commanded"] = np.asarray(info["commanded"])
        info["applied"] = np.asarray(info["applied"])
        return info

    @property
    def measurement(self) -> np.ndarray:
        """The measurement ``[x, y, θ, v, ω]`` (localisation and odometry noise): what a
        controller may use."""
        return np.asarray(self._inner.measure())

    @property
    def true_state(self) -> np.ndarray:
        """The true state ``[x, y, θ, v, ω]`` (for metrics only)."""
        return np.asarray(self._inner.true_state())

    @property
    def lateral_error(self) -> float:
        """True lateral (contouring) error (m, positive left of the path)."""
        return self._inner.lateral_error

    @property
    def vertex(self) -> int:
        """The path vertex the robot is at."""
        return self._inner.vertex

    @property
    def finished(self) -> bool:
        """Whether the robot reached the end of the course."""
        return self._inner.finished

    @property
    def time(self) -> float:
        """Time since the reset (s)."""
        return self._inner.time

    @property
    def progress(self) -> float:
        """True arc-length progress along the path (m)."""
        return self._inner.progress

    @property
    def terrain(self) -> str:
        """Terrain under the robot."""
        return self._inner.terrain

    @property
    def seed(self) -> int:
        """Seed of the random stream."""
        return self._inner.seed

    @property
    def course(self) -> str:
        """Course name."""
        return self._inner.course

    @property
    def path_length(self) -> float:
        """Length of the course's path (m)."""
        return self._inner.path_length

    @property
    def vertex_spacing(self) -> float:
        """Mean spacing of the path's vertices (m)."""
        return self._inner.vertex_spacing

    @property
    def path(self) -> np.ndarray:
        """The path's vertices, shape (n, 2)."""
        return np.asarray(self._inner.path_vertices()).reshape(-1, 2)

    @property
    def limits(self) -> Dict[str, float]:
        """The command interface's limits: ``v_max`` (m/s), ``omega_max`` (rad/s),
        ``v_rate_max`` (m/s²), ``omega_rate_max`` (rad/s²)."""
        v, w, vr, wr = self._inner.limits()
        return {"v_max": v, "omega_max": w, "v_rate_max": vr, "omega_rate_max": wr}

    def path_errors(self, measured: bool = False) -> Dict[str, float]:
        """Lateral error ``e_c`` (m), heading error ``e_heading`` (rad, wrapped) and progress
        ``d`` (m) of the true pose (or of the measured one, ``measured=True``)."""
        e_c, e_h, d = self._inner.measured_errors() if measured else self._inner.true_errors()
        return {"e_c": e_c, "e_heading": e_h, "d": d}

    def path_point(self, d: float) -> Dict[str, float]:
        """Heading (rad), curvature (1/m) and speed annotation of the path at arc length ``d``."""
        h, k, s = self._inner.path_point(float(d))
        return {"heading": h, "curvature": k, "speed": s}

    def __repr__(self) -> str:
        return f"Simulator(course={self.course!r}, seed={self.seed})"


# --------------------------------------------------------------------------------------------
# controller


class Controller:
    """The tube MPCC path-following controller with chance constraints (``crates/mpc``).

    Args:
        course: follow the path of a built-in course (``fig4``, ``circle``, ``offroad``), or
        path: your own path as a polyline of (x, y) points, shape (n, 2), resampled every
            ``spacing`` metres.
        spacing: vertex spacing of ``path`` (m).
        **config: controller configuration keys, exactly those of the scenario files and of
            ``fastslow_mpc::MpcConfig`` (``horizon``, ``desired_speed``, ``e_c_max``,
            ``backend``, ``propagator``, ``weights={...}``, ``limits={...}``, ``tube={...}``,
            ...); the paper's defaults for keys not given. Unknown keys raise.

    Raises:
        FastslowError: bad path, unknown key or a value out of its range.
    """

    def __init__(
        self,
        course: Optional[str] = None,
        *,
        path: Optional[ArrayLike] = None,
        spacing: float = 0.4,
        **config: Any,
    ) -> None:
        pts = None if path is None else _floats(path, "path", 2, 2).tolist()
        self._inner = _fastslow.Controller(
            _config_json(config, "controller config"),
            None if course is None else str(course),
            pts,
            float(spacing),
        )

    @property
    def horizon(self) -> int:
        """Prediction horizon N (steps)."""
        return self._inner.horizon

    def reset(self) -> None:
        """Forget the previous plan, the progress and the last command (a new run)."""
        self._inner.reset()

    @property
    def rti(self) -> bool:
        """Whether the controller runs as a real-time iteration (config key ``rti``): then call
        :meth:`prepare` before each measurement arrives."""
        return self._inner.rti

    def warm_up(self, start: ArrayLike, model: Model) -> None:
        """Set the solver up and make an initial plan from the robot at rest at ``start``
        (its measured state) before the first step of a run, as ``fastslow run`` does after each
        :meth:`reset`: the first steps then start from a plan instead of a cold guess."""
        m = _floats(start, "start", 1)
        if m.shape != (5,):
            raise FastslowError(f"start: expected shape (5,), got {m.shape}")
        self._inner.warm_up(m.tolist(), _model_tuple(model))

    def prepare(self, model: Model) -> None:
        """The preparation phase of the next step (with ``rti``), before the measurement
        arrives; :meth:`step` then runs the feedback phase."""
        self._inner.prepare(_model_tuple(model))

    def set_last_command(self, v_cmd: float, omega_cmd: float) -> None:
        """The command applied last (the first input-rate constraint is taken against it)."""
        self._inner.set_last_command(float(v_cmd), float(omega_cmd))

    def stats(self) -> Dict[str, int]:
        """Counters since construction or :meth:`reset`."""
        keys = ("steps", "fallbacks", "failed_solves", "qp_errors", "slack_steps",
                "propagation_failures")
        return dict(zip(keys, self._inner.stats()))

    def step(self, measurement: ArrayLike, model: Model) -> Dict[str, Any]:
        """One control step.

        Args:
            measurement: the measured state ``[x, y, θ, v, ω]``.
            model: the actuator model, e.g. :meth:`Learner.model`'s output.

        Returns:
            ``command`` (2,) — always finite and within the limits; ``status`` (last QP status:
            ``solved``, ``almost_solved``, ``max_iterations``, ...), ``statuses`` and
            ``iterations`` per SQP iteration; ``slack`` (largest contouring slack, m);
            ``sigma_ec`` (predicted σ of the contouring error one step ahead, m) and
            ``sigma_ec_max`` (over the horizon); ``e_c``, ``e_lag``, ``e_heading`` of the
            measurement; ``progress`` (m); ``finished``; ``fallback`` (no usable QP: the shifted
            previous plan was used); ``plan`` (N, 5), ``plan_inputs`` (N, 2), ``plan_progress``
            (N,); ``step_time`` (s).

        Raises:
            FastslowError: a non-finite measurement or an invalid model.
        """
        m = _floats(measurement, "measurement", 1)
        if m.shape != (5,):
            raise FastslowError(f"measurement: expected shape (5,), got {m.shape}")
        out = self._inner.step(m.tolist(), _model_tuple(model))
        out["command"] = np.asarray(out["command"])
        out["plan"] = np.asarray(out["plan"]).reshape(-1, 5)
        out["plan_inputs"] = np.asarray(out["plan_inputs"]).reshape(-1, 2)
        out["plan_progress"] = np.asarray(out["plan_progress"])
        out["iterations"] = np.asarray(out["iterations"])
        return out


# --------------------------------------------------------------------------------------------
# closed loop


def upcoming_vertices(desired_speed: float, horizon: int, vertex_spacing: float) -> int:
    """Vertices the horizon covers at the desired speed: ``ceil(v·N·dt / spacing)`` — the
    upcoming section the long-term learners look up (as ``fastslow run`` does)."""
    return int(math.ceil(desired_speed * horizon * DT / vertex_spacing))


def run_closed_loop(
    learner: Learner,
    controller: Controller,
    simulator: Simulator,
    desired_speed: float = 2.0,
    max_steps: int = 4000,
) -> Table:
    """One run of ``learner`` inside ``controller`` on ``simulator``, step by step — the loop of
    ``fastslow run`` (``crates/experiments/src/drive.rs``), written with this package's API.

    After the controller's reset it is warmed up from the robot at rest with the static prior's
    model. Each step: (with ``rti``, prepare with the last model;) measure; give the learner the
    previous transition; ask it for the model of the upcoming section; solve the MPC; apply the
    command. The caller resets the simulator and the
    learner's runs are bracketed here (``start_run`` / ``finish_run``); the controller is reset.
    A learner error makes that step use the static prior's model (counted in ``learner_fallback``).

    Returns:
        a table (dict of numpy columns) with one row per step: ``k``, ``t``, ``vertex`` (after
        the step), ``lateral_error`` (true, after the step), ``x_true``, ``y_true``,
        ``speed_true``, ``v_cmd``, ``omega_cmd``, measured ``x``, ``y``, ``theta``, ``v``,
        ``omega``, ``sigma_ec``, ``slack``, ``qp_status``, ``fallback``, ``learner_fallback``.
    """
    static = Learner("static").model()
    upcoming = upcoming_vertices(desired_speed, controller.horizon, simulator.vertex_spacing)
    controller.reset()
    start = simulator.measurement
    if np.all(np.isfinite(start)):
        controller.warm_up(start, static)
    learner.start_run()
    last_model = static
    cols: Dict[str, list] = {k: [] for k in (
        "k", "t", "vertex", "lateral_error", "x_true", "y_true", "speed_true", "v_cmd",
        "omega_cmd", "x", "y", "theta", "v", "omega", "sigma_ec", "slack", "qp_status",
        "fallback", "learner_fallback")}
    previous = None
    for k in range(max_steps):
        if simulator.finished:
            break
        if controller.rti:
            controller.prepare(last_model)
        m = simulator.measurement
        vertex = simulator.vertex
        fell_back = False
        if previous is not None:
            pm, pu, pv = previous
            try:
                learner.observe(pu[0], pm[3], m[3], pu[1], pm[4], m[4], vertex=pv)
            except FastslowError:
                fell_back = True
        try:
            model = learner.model(vertex=vertex, upcoming=upcoming)
        except FastslowError:
            model, fell_back = static, True
        last_model = model
        out = controller.step(m, model)
        t = simulator.time
        simulator.step(out["command"][0], out["command"][1])
        previous = (m, out["command"], vertex)
        s = simulator.true_state
        for key, val in (
            ("k", k), ("t", t), ("vertex", simulator.vertex),
            ("lateral_error", simulator.lateral_error), ("x_true", s[0]), ("y_true", s[1]),
            ("speed_true", s[3]), ("v_cmd", out["command"][0]), ("omega_cmd", out["command"][1]),
            ("x", m[0]), ("y", m[1]), ("theta", m[2]), ("v", m[3]), ("omega", m[4]),
            ("sigma_ec", out["sigma_ec"]), ("slack", out["slack"]),
            ("qp_status", out["status"]), ("fallback", out["fallback"]),
            ("learner_fallback", fell_back),
        ):
            cols[key].append(val)
    learner.finish_run()
    return _table(cols)


# --------------------------------------------------------------------------------------------
# evaluation and scenarios


def evaluate(
    log: Mapping[str, ArrayLike],
    learner: str,
    axis: str = "omega",
    horizon: float = 1.5,
    dt: float = DT,
    **config: Any,
) -> Table:
    """Multi-step predictive evaluation of a learner on a log (paper VI-B, Fig. 4).

    At every step the learner's model (built from everything up to the step before) predicts
    the actuator output over the next ``horizon`` seconds from the measured output and the
    commands actually applied; the errors give RMSE and RMSZ per window, summarised per run by
    their quartiles (M-RMSE, M-RMSZ).

    Args:
        log: columns (dict of arrays, or a pandas DataFrame) ``run``, ``v_cmd``, ``omega_cmd``,
            ``v``, ``omega`` and optionally ``segment`` and ``vertex``; one row per sample at
            period ``dt``, runs in order; a new (run, segment) pair starts a new block; NaN marks a
            missing value.
        learner: learner name (see :class:`Learner`).
        axis: ``v`` or ``omega``.
        horizon: prediction horizon (s), rounded to whole steps.
        dt: sample period (s).
        **config: learner configuration keys.

    Returns:
        a table with one row per run: ``run``, ``learner``, ``n_windows``, ``mrmse_q25``,
        ``mrmse_median``, ``mrmse_q75``, ``mrmsz_q25``, ``mrmsz_median``, ``mrmsz_q75``,
        ``mean_accepted``, ``mean_total_weight``.
    """
    def col(name: str, required: bool = True) -> Optional[np.ndarray]:
        try:
            c = log[name]
        except (KeyError, IndexError):
            if required:
                raise FastslowError(f"log: missing column `{name}`") from None
            return None
        return np.asarray(c)

    run = col("run").astype(np.int64)  # type: ignore[union-attr]
    n = run.shape[0]
    seg_c = col("segment", False)
    seg = np.zeros(n, dtype=np.int64) if seg_c is None else seg_c.astype(np.int64)
    vert_c = col("vertex", False)
    data = {k: _floats(col(k), k, 1) for k in ("v_cmd", "omega_cmd", "v", "omega")}
    for k, v in data.items():
        if v.shape[0] != n:
            raise FastslowError(f"log: column `{k}` has {v.shape[0]} rows, `run` has {n}")
    if vert_c is not None:
        if np.any(vert_c < 0):
            raise FastslowError("log: column `vertex` has negative values")
        vert = vert_c.astype(np.int64)
    steps = int(round(horizon / dt))
    starts = [0] + [i for i in range(1, n) if run[i] != run[i - 1] or seg[i] != seg[i - 1]]
    ends = starts[1:] + [n]
    blocks = [
        (
            int(run[a]),
            int(seg[a]),
            None if vert_c is None else vert[a:b].tolist(),
            data["v_cmd"][a:b].tolist(),
            data["omega_cmd"][a:b].tolist(),
            data["v"][a:b].tolist(),
            data["omega"][a:b].tolist(),
        )
        for a, b in zip(starts, ends)
        if b > a
    ]
    rows = _fastslow.evaluate(
        blocks, str(learner), str(axis), steps, _config_json(config, "learner config"), float(dt)
    )
    cols: Dict[str, list] = {k: [] for k in (
        "run", "learner", "n_windows", "mrmse_q25", "mrmse_median", "mrmse_q75", "mrmsz_q25",
        "mrmsz_median", "mrmsz_q75", "mean_accepted", "mean_total_weight")}
    for r, name, nw, e, z, acc, tw in rows:
        for key, val in (("run", r), ("learner", name), ("n_windows", nw),
                         ("mrmse_q25", e[0]), ("mrmse_median", e[1]), ("mrmse_q75", e[2]),
                         ("mrmsz_q25", z[0]), ("mrmsz_median", z[1]), ("mrmsz_q75", z[2]),
                         ("mean_accepted", acc), ("mean_total_weight", tw)):
            cols[key].append(val)
    return _table(cols)


def run_scenario(
    scenario: str,
    learners: Optional[Iterable[str]] = None,
    quick: bool = False,
    seed: Optional[int] = None,
) -> Tuple[Table, Table]:
    """Run a closed-loop (or timing) scenario as ``fastslow run`` does.

    Args:
        scenario: a scenario TOML file (schema: ``crates/experiments/scenarios/``) or a
            built-in name (``fig5``, ``fig6``, ``fig7``, ``timing``).
        learners: learners instead of the scenario's.
        quick: apply the scenario's ``[quick]`` reductions.
        seed: base seed instead of the scenario's.

    Returns:
        ``(runs, steps)``: two tables (dicts of numpy columns). ``runs`` has one row per unit
        and run: ``unit``, ``learner``, ``propagator``, ``backend``, ``replicate``, ``run``,
        ``config``, ``plant_seed``, ``unit_seed`` (as text: exact 64-bit seeds), ``steps``,
        ``finished``, ``rms_lateral``, ``max_lateral``, ``mean_speed``, ``slack_steps``,
        ``fallbacks``, ``learner_fallbacks``. ``steps`` has one row per control step: ``unit``,
        ``learner``, ``replicate``, ``run``, ``k``, ``t``, ``vertex``, ``lateral_error`` (true, after the
        step), ``x_true``, ``y_true``, ``speed_true``, ``v_cmd``, ``omega_cmd``, measured
        ``x``, ``y``, ``theta``, ``v``, ``omega``, ``sigma_ec``, ``slack``, ``qp_status``,
        ``fallback``, ``step_time`` (s).

    Raises:
        FastslowError: a file that cannot be read or is invalid, a predictive scenario, a
            failing unit.
    """
    if not hasattr(_fastslow, "run_scenario"):
        raise FastslowError(
            "run_scenario is not in this build (built without the `scenarios` feature)"
        )
    r, s = _fastslow.run_scenario(
        str(scenario),
        None if learners is None else [str(x) for x in learners],
        bool(quick),
        None if seed is None else int(seed),
    )
    return _table(r), _table(s)


def run_seed(base: int, run: int) -> int:
    """The plant seed of run ``run`` (1-based) of a scenario with base seed ``base``
    (replicate 0), as ``fastslow run`` derives it."""
    return _fastslow.run_seed(int(base), int(run))
