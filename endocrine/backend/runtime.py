"""The compiled-controller interface shared by every target (reference interpreter, Numba).

A *kernel* updates every robot of a batch for one tick. All kernels have one signature, on
struct-of-arrays state (each row of a 2-D array is one hormone, memory, input or output,
contiguous over robots)::

    kernel(n, tick, P, F, I, X, O, EP, EN, off, fam, msg_off, msg_src, msg_dist, msg_bearing, err)

    n        int64             robots in the batch (replicates may be concatenated)
    tick     int64             the tick being computed (0, 1, ...)
    P        float64[np]       parameter values, then the parameter-only constants
    F        float64[nf, n]    hormones, float/bool memories, previous values of derived values
    I        int64[ni, n]      the state machine's state, family-index memories, robot seeds
    X        float64[nx, n]    inputs of this tick (bool as 0/1, family members as 0..K-1)
    O        float64[no, n]    outputs, written by the kernel
    EP, EN   float64[ne, n]    emitted fields: last tick's (read) and this tick's (written)
    off      int64[]           first row of every slot (families make rows depend on K)
    fam      int64[nfam]       size of every family
    msg_*    CSR list of the messages each robot receives this tick: robot r's are entries
             msg_off[r] .. msg_off[r+1]-1; msg_src is the sender's index in the batch
    err      int64[4]          checked mode: robot, tick, value id, kind (0 = no error)

F and I are updated in place. :class:`Controller` wraps a kernel for plain-Python hosts.
"""
from __future__ import annotations

import math
import operator
from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np

from endocrine.backend.layout import KE, KERR, Layout, Slot, check_family_size, layout_of
from endocrine.lang import ir
from endocrine.lang.analysis import const_value, param_values
from endocrine.lang.builtins import replicate_seed, robot_seeds  # noqa: F401  (public: the one seed derivation)
from endocrine.lang.diagnostics import did_you_mean


# ---- per-batch state ---------------------------------------------------------------------
@dataclass
class State:
    """Everything a batch of robots keeps between ticks. Arrays are (rows, n_robots)."""
    layout: Layout
    n: int
    families: dict[str, int]
    off: np.ndarray
    F: np.ndarray
    I: np.ndarray
    EP: np.ndarray
    EN: np.ndarray
    tick: int = 0

    def _slot(self, name: str, kinds: tuple[str, ...]) -> Slot:
        for s in self.layout.slot_order():
            if s.name == name and s.kind in kinds:
                return s
        names = [s.name for s in self.layout.slot_order() if s.kind in kinds]
        raise KeyError(f"no {'/'.join(kinds)} '{name}'" + (f"; {did_you_mean(name, names)}" if did_you_mean(name, names) else ""))

    def _rows(self, s: Slot) -> np.ndarray:
        arr = {"F": self.F, "I": self.I, "E": self.EP}[s.array]
        start = int(self.off[s.index])
        if s.family:
            return arr[start:start + self.families[s.family]].T
        return arr[start]

    def hormone(self, name: str) -> np.ndarray:
        """This hormone's values, shape (n,) or (n, K) for a family; a view."""
        return self._rows(self._slot(name, ("hormone",)))

    def memory(self, name: str) -> np.ndarray:
        return self._rows(self._slot(name, ("memory",)))

    @property
    def state(self) -> np.ndarray:
        """The state index of each robot (see ``layout.states``)."""
        return self.I[int(self.off[self.layout.I[0].index])]

    @property
    def state_names(self) -> list[str]:
        """The state name of each robot. (It was a method: ``state.state_names()`` still works.)"""
        return _CallableList(self.layout.states[i] for i in self.state)

    @property
    def robots(self) -> int:
        return self.n

    def __repr__(self) -> str:
        counts: dict[str, int] = {}
        for i in self.state:
            name = self.layout.states[i] if 0 <= i < len(self.layout.states) else str(i)
            counts[name] = counts.get(name, 0) + 1
        fam = f"; families {', '.join(f'{k}={v}' for k, v in self.families.items())}" if self.families else ""
        states = ", ".join(f"{k} {v}" for k, v in counts.items())
        return f"<State of {self.layout.model}: {self.n} robots, tick {self.tick}; in states: {states}{fam}>"

    def copy(self) -> "State":
        return State(self.layout, self.n, dict(self.families), self.off.copy(), self.F.copy(), self.I.copy(),
                     self.EP.copy(), self.EN.copy(), self.tick)


class _CallableList(list):
    """A list that can also be called (returning itself as a plain list), for names that were
    methods and became properties."""

    def __call__(self) -> list:
        return list(self)


@dataclass
class Messages:
    """The messages each robot receives this tick, as a CSR list.

    ``offsets`` has n+1 entries; robot r receives entries offsets[r]..offsets[r+1]-1, each from
    robot ``sender`` (an index in the batch) at ``distance`` (cm) and ``bearing`` (radians,
    positive to the left)."""
    offsets: np.ndarray
    sender: np.ndarray
    distance: np.ndarray
    bearing: np.ndarray

    @staticmethod
    def none(n: int) -> "Messages":
        return Messages(np.zeros(n + 1, np.int64), np.zeros(0, np.int64), np.zeros(0), np.zeros(0))

    @staticmethod
    def from_lists(per_robot: list[list[tuple[int, float, float]]]) -> "Messages":
        """From [[(sender, distance, bearing), ...] for each robot]."""
        counts = [len(x) for x in per_robot]
        offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        flat = [m for x in per_robot for m in x]
        return Messages(offsets, np.array([m[0] for m in flat], np.int64),
                        np.array([m[1] for m in flat], float), np.array([m[2] for m in flat], float))


class KernelError(RuntimeError):
    """A value became NaN or infinite (checked mode), with its .endo location."""


# ---- the controller -----------------------------------------------------------------------
class Controller:
    """A compiled model with a small, stable step interface for any host.

    >>> import endocrine, numpy as np
    >>> ctl = endocrine.compile_model("models/ch4/sleep.endo", target="reference")
    >>> state = ctl.init(n_robots=3, seed=1)
    >>> out = ctl.step(state, {"avoiding": [1, 0, 0], "delivered": [0, 0, 0], "item_visible": [0, 1, 0],
    ...                        "holding": [0, 0, 0], "at_nest": [0, 0, 0], "collision": [0, 0, 0]})
    >>> state.hormone("avoidance").tolist()
    [0.2, 0.0, 0.0]
    >>> [ctl.layout.states[s] for s in out["state"]]
    ['search', 'approach', 'search']
    """

    def __init__(self, model: ir.Model, kernel: Callable, target: str, params: Mapping[str, float] | None = None,
                 checked: bool = False, source: str | None = None, spans: list | None = None):
        self.model = model
        self.kernel = kernel
        self.target = target
        self.checked = checked
        self.source = source           # generated source (numba target)
        self.spans = spans or []       # value id -> (what, name, span) for error reports
        self.layout = layout_of(model)
        self._defaults = param_values(model)
        self.params = dict(self._defaults)
        X = self.layout.X
        self._x_names = tuple(s.name for s in X)
        self._x_kind = np.array([1 if s.dtype == "bool" else 2 if s.dtype.startswith("index:") else 3 if s.whole else 0
                                 for s in X], dtype=np.int64)
        self._x_lo = np.array([s.lo if s.lo is not None and s.hi is not None else -np.inf for s in X], dtype=np.float64)
        self._x_hi = np.array([s.hi if s.lo is not None and s.hi is not None else np.inf for s in X], dtype=np.float64)
        self._x_family = [s.dtype[6:] if s.dtype.startswith("index:") else None for s in X]
        # the fast input path: every input fetched in one C call, then checked and copied into X by
        # one compiled call (padded to 4, 8 or 16 arguments; more inputs take the slow path)
        self._x_get = operator.itemgetter(*self._x_names) if self._x_names else None
        width = next((w for w in _WIDTHS if len(X) <= w), None)
        self._x_pad = (_PAD,) * (width - len(X)) if width else None
        self._x_width = width
        self._x_k = len(X)
        self._no_messages: dict[int, Messages] = {}
        self._o_names = tuple(s.name for s in self.layout.O)
        self._o_k = len(self._o_names)
        self._state_slot = self.layout.I[0].index
        if params:
            self.set_params(params)

    # -- plain data --
    @property
    def name(self) -> str:
        return self.model.name

    @property
    def state_names(self) -> list[str]:
        return list(self.layout.states)

    @property
    def initial_state(self) -> str | None:
        return self.layout.states[self.layout.initial] if self.layout.states else None

    @property
    def hormone_names(self) -> list[str]:
        return [s.name for s in self.layout.hormones]

    @property
    def input_names(self) -> list[str]:
        return [s.name for s in self.layout.X]

    @property
    def output_names(self) -> list[str]:
        return [s.name for s in self.layout.O]

    @property
    def param_names(self) -> list[str]:
        return list(self.layout.params)

    def draw(self, params: bool = False):
        """The model's graph (:class:`endocrine.ModelGraph`; drawn inline in a notebook)."""
        from endocrine.lang.frontend import draw_model
        return draw_model(self.model, params)

    def __repr__(self) -> str:
        def names(xs, most=6):
            return ", ".join(xs[:most]) + (f", ... ({len(xs)} in all)" if len(xs) > most else "")
        mode = f"{self.target}, checked" if self.checked else self.target
        states = self.state_names
        parts = [f"hormones {names(self.hormone_names) or '-'}",
                 f"states {names(states) or '-'}" + (f" (initial {self.initial_state})" if states else ""),
                 f"inputs {names(self.input_names) or '-'}", f"outputs {names(self.output_names) or '-'}",
                 f"{len(self.param_names)} parameters"]
        return f"<Controller {self.model.name} ({mode}): " + "; ".join(parts) + ">"

    # -- parameters --
    def set_params(self, params: Mapping[str, float]) -> None:
        """Change parameter values; never recompiles."""
        unknown = [k for k in params if k not in self._defaults]
        if unknown:
            k = unknown[0]
            hint = did_you_mean(k, self._defaults)
            raise ValueError(f"model '{self.model.name}' has no parameter '{k}'" + (f"; {hint}" if hint else
                             f"; its parameters are {', '.join(self._defaults)}"))
        vals = dict(self.params)
        for k, v in params.items():
            if isinstance(v, (bool, np.bool_)):
                v = float(v)
            try:
                v = float(v)
            except (TypeError, ValueError):
                raise ValueError(f"parameter '{k}' must be a number, got {v!r}") from None
            if not np.isfinite(v):
                raise ValueError(f"parameter '{k}' must be finite, got {v}")
            vals[k] = v
        p = {q.name: q for q in self.model.params}
        # recompute defaults that depend on changed parameters (unless given explicitly)
        fixed = {k: v for k, v in vals.items() if k in params or self.params.get(k) != self._defaults.get(k)}
        resolved = param_values(self.model, fixed)
        for k in params:
            q = p[k]
            lo = const_value(q.lo, resolved) if q.lo is not None else None
            hi = const_value(q.hi, resolved) if q.hi is not None else None
            if (lo is not None and resolved[k] < lo) or (hi is not None and resolved[k] > hi):
                raise ValueError(f"parameter '{k}' = {resolved[k]:g} is outside its range {lo:g}..{hi:g}")
        for h in self.model.hormones:
            lam = const_value(h.decay, resolved)
            if lam is not None and not 0 < lam <= 1:
                raise ValueError(f"with these parameters the decay of hormone '{h.name}' is {lam:g}, "
                                 f"outside (0, 1] ({h.decay.span})")
        self.params = resolved

    def param_vector_for(self, overrides: Mapping[str, float]) -> np.ndarray:
        """The parameter vector with some parameters changed, leaving this controller as it is
        (for evaluating many parameter sets at once)."""
        saved = dict(self.params)
        try:
            self.set_params(overrides)
            return self.param_vector()
        finally:
            self.params = saved

    @property
    def params(self) -> dict[str, float]:
        return self._params

    @params.setter
    def params(self, values: Mapping[str, float]) -> None:
        self._params = dict(values)
        self._P = None

    def param_vector(self) -> np.ndarray:
        """Parameter values, then the parameter-only constants (a new array)."""
        return self._param_vector().copy()

    def _param_vector(self) -> np.ndarray:
        if self._P is None:
            vals = [self.params[n] for n in self.layout.params]
            for e in self.layout.consts:
                v = const_value(e, self.params)
                if v is None:
                    raise ZeroDivisionError(f"{_division_site(e, self.params)}: division by zero "
                                            "(in a constant computed from the parameters)")
                vals.append(v)
            self._P = np.asarray(vals, dtype=np.float64)
        return self._P

    # -- state --
    def family_sizes(self, families: Mapping[str, int] | None) -> dict[str, int]:
        sizes = {}
        families = dict(families or {})
        for f in self.model.families:
            if f.members is not None:
                sizes[f.name] = len(f.members)
                if f.name in families and families[f.name] != len(f.members):
                    raise ValueError(f"family '{f.name}' has {len(f.members)} members declared in the model")
            else:
                if f.name not in families:
                    raise ValueError(f"family '{f.name}' comes from the host: give its size, e.g. "
                                     f"init(..., families={{'{f.name}': 2}})")
                sizes[f.name] = check_family_size(self.model, f.name, families[f.name])
        extra = [k for k in families if k not in sizes]
        if extra:
            raise ValueError(f"model '{self.model.name}' has no family '{extra[0]}'")
        return sizes

    def params_of_vector(self, P) -> dict[str, float]:
        """The parameter values a parameter vector (:meth:`param_vector_for`) holds."""
        return {name: float(P[i]) for i, name in enumerate(self.layout.params)}

    def init(self, n_robots: int, seed: int = 0, families: Mapping[str, int] | None = None,
             replicates: int = 1, params: Mapping[str, float] | None = None) -> State:
        """Fresh state for ``replicates`` x ``n_robots`` robots (replicates concatenated).
        ``params``: parameter values to use instead of the controller's for initial values that
        depend on parameters (``init H_init``), as a run with a parameter vector needs."""
        if not isinstance(n_robots, (int, np.integer)) or n_robots < 1:
            raise ValueError(f"n_robots must be a whole number >= 1, got {n_robots!r}")
        if not isinstance(replicates, (int, np.integer)) or replicates < 1:
            raise ValueError(f"replicates must be a whole number >= 1, got {replicates!r}")
        if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed must be a whole number >= 0, got {seed!r}")
        sizes = self.family_sizes(families)
        n = int(n_robots) * int(replicates)
        off, nf, ni, ne = self.layout.rows(sizes)
        F = np.zeros((nf, n))
        I = np.zeros((ni, n), dtype=np.int64)
        hormones = {h.name: h for h in self.model.hormones}
        mems = {m.name: m for m in self.model.memories}
        pv = {**self.params, **dict(params or {})}
        for s in self.layout.F:
            rows = slice(off[s.index], off[s.index] + (sizes[s.family] if s.family else 1))
            if s.kind == "hormone":
                h = hormones[s.name]
                v = const_value(h.init if h.init is not None else h.lo, pv)
                F[rows] = v
            elif s.kind == "memory":
                F[rows] = const_value(mems[s.name].init, pv)
        for s in self.layout.I:
            if s.kind == "state":
                I[off[s.index]] = self.layout.initial
            elif s.kind == "memory":
                I[off[s.index]] = int(const_value(mems[s.name].init, pv))
            elif s.kind == "seed":
                I[off[s.index]] = robot_seeds(int(seed), int(n_robots), int(replicates))
        EP = np.zeros((ne, n))
        return State(self.layout, n, sizes, off, F, I, EP, np.zeros_like(EP))

    # -- one tick --
    def inputs_array(self, state: State, inputs: Mapping[str, object]) -> np.ndarray:
        """Validate the inputs of a tick into the X array; ValueError naming what is wrong.

        The usual case (NumPy arrays of the right shape and a plain numeric dtype, all
        admissible) is fetched, checked and copied in one compiled call; anything else takes the
        slow path, which converts what it can and names what is wrong."""
        X = self._inputs_fast(state, inputs, None)
        return X if X is not None else self._inputs_array_slow(state, inputs)

    def _inputs_fast(self, state: State, inputs: Mapping[str, object], X) -> np.ndarray | None:
        """X (the given buffer, or a new one) from the fast path, or None for the slow path."""
        k = self._x_k
        if type(inputs) is not dict and not isinstance(inputs, Mapping):
            return None                       # the slow path says what is wrong
        if len(inputs) != k or self._x_width is None:
            return None if k or len(inputs) else np.empty((0, state.n))
        try:
            arrays = self._x_get(inputs)
        except (KeyError, TypeError):
            return None
        if k == 1:
            arrays = (arrays,)
        # a plain numeric dtype only: strings, objects and complex numbers take the slow path (so
        # do values without a dtype, lists among them); the compiled check takes the rest
        try:
            if not set(map(_DTYPE, arrays)) <= _FAST_DTYPES:
                return None
        except AttributeError:
            return None
        plan = state.__dict__.get("_x_plan")
        if plan is None:
            plan = state._x_plan = self._input_plan(state)
        if X is None:
            X = np.empty((k, state.n))
        try:
            bad = (_COMPILED.get(self._x_width) or _gather(self._x_width))(X, plan, k, *arrays, *self._x_pad)
        except Exception:                     # a type Numba does not take (a pandas Series, ...)
            return None
        return X if bad < 0 else None

    def _input_plan(self, state: State) -> np.ndarray:
        """Rows: kind (0 float, 1 bool, 2 family member), low, high, family size."""
        lim = [state.families[f] if f else 0 for f in self._x_family]
        return np.array([self._x_kind, self._x_lo, self._x_hi, lim], dtype=np.float64).reshape(4, -1).copy()

    def _inputs_array_slow(self, state: State, inputs: Mapping[str, object]) -> np.ndarray:
        n = state.n
        if not isinstance(inputs, Mapping):
            raise ValueError(f"inputs must be a mapping of input name -> array of shape ({n},), got "
                             f"{type(inputs).__name__}; this model's inputs are "
                             f"{', '.join(s.name for s in self.layout.X) or 'none'}")
        X = np.empty((len(self.layout.X), n))
        names = {s.name for s in self.layout.X}
        for k in inputs:
            if k not in names:
                hint = did_you_mean(k, names)
                raise ValueError(f"model '{self.model.name}' has no input '{k}'" +
                                 (f"; {hint}" if hint else f"; its inputs are {', '.join(sorted(names)) or 'none'}"))
        for s in self.layout.X:
            if s.name not in inputs:
                raise ValueError(f"missing input '{s.name}' ({_dtype_word(s)}, shape ({n},))")
            a = np.asarray(inputs[s.name])
            if a.shape != (n,):
                raise ValueError(f"input '{s.name}' has shape {a.shape}, expected ({n},)")
            if a.dtype.kind not in "biuf":
                raise ValueError(f"input '{s.name}' has dtype {a.dtype}, expected {_dtype_word(s)}")
            a = a.astype(np.float64)
            if not np.all(np.isfinite(a)):
                raise ValueError(f"input '{s.name}' contains NaN or infinity")
            if s.dtype == "bool" and not np.all((a == 0) | (a == 1)):
                raise ValueError(f"input '{s.name}' is bool: values must be 0/1 or False/True")
            if s.whole and not np.all(a == np.floor(a)):
                raise ValueError(f"input '{s.name}' is int: values must be whole numbers")
            if s.dtype.startswith("index:"):
                k = state.families[s.dtype[6:]]
                if not np.all((a == np.floor(a)) & (a >= 0) & (a < k)):
                    raise ValueError(f"input '{s.name}' is a member of '{s.dtype[6:]}': whole numbers 0..{k - 1}")
            if s.lo is not None and s.hi is not None and (np.any(a < s.lo) or np.any(a > s.hi)):
                raise ValueError(f"input '{s.name}' has values outside its range {s.lo:g}..{s.hi:g}")
            X[s.index] = a
        return X

    def messages_arrays(self, state: State, messages) -> Messages:
        n = state.n
        if messages is None:
            none = self._no_messages.get(n)
            if none is None:
                none = self._no_messages[n] = Messages.none(n)
            return none
        if isinstance(messages, Messages) and _csr_ok(messages, n):
            return messages
        if not isinstance(messages, Messages):
            try:
                messages = Messages(*messages) if not isinstance(messages, Mapping) else Messages(**messages)
            except TypeError:
                raise ValueError("messages must be endocrine.Messages(offsets, sender, distance, bearing)") from None
        off = np.asarray(messages.offsets)
        src = np.asarray(messages.sender)
        if off.shape != (n + 1,) or off.dtype.kind not in "iu":
            raise ValueError(f"messages.offsets must be integers of shape ({n + 1},), got {off.dtype} {off.shape}")
        if off[0] != 0 or np.any(np.diff(off) < 0):
            raise ValueError("messages.offsets must start at 0 and never decrease")
        nnz = int(off[-1])
        for name in ("sender", "distance", "bearing"):
            a = np.asarray(getattr(messages, name))
            if a.shape != (nnz,):
                raise ValueError(f"messages.{name} must have shape ({nnz},) (offsets[-1]), got {a.shape}")
            if name != "sender" and (a.dtype.kind not in "biuf" or not np.all(np.isfinite(a))):
                raise ValueError(f"messages.{name} must be finite numbers" +
                                 (" (cm)" if name == "distance" else " (radians)") + f", got {a.dtype} values"
                                 + (" with NaN or infinity" if a.dtype.kind in "biuf" else ""))
        if src.dtype.kind not in "iu" or (nnz and (src.min() < 0 or src.max() >= n)):
            raise ValueError(f"messages.sender must be robot indices 0..{n - 1}")
        # contiguous copies of the kernel's types (a strided float64 view is not one)
        return Messages(np.ascontiguousarray(off, np.int64), np.ascontiguousarray(src, np.int64),
                        np.ascontiguousarray(messages.distance, np.float64),
                        np.ascontiguousarray(messages.bearing, np.float64))

    def step(self, state: State, inputs: Mapping[str, object], messages=None) -> dict[str, np.ndarray]:
        """Advance every robot one tick. Returns the outputs by name, and "state"."""
        if not isinstance(state, State) or state.layout is not self.layout and state.layout.model != self.model.name:
            raise ValueError("state must come from this controller's init()")
        d = state.__dict__
        buf = d.get("_x_buf")                # the X of the last step: the kernel only reads it
        if buf is None:
            buf = state._x_buf = np.empty((self._x_k, state.n))
        X = self._inputs_fast(state, inputs, buf)
        if X is None:
            X = self._inputs_array_slow(state, inputs)
        return self._run(state, X, self.messages_arrays(state, messages))

    def step_unchecked(self, state: State, inputs: Mapping[str, object], messages=None) -> dict[str, np.ndarray]:
        """:meth:`step` without checking anything: for a host that knows its inputs are
        admissible (bool 0/1, finite, family members in range, every input of shape (n,)) and
        its messages well formed. Bad input here gives wrong numbers or a crash, not an error."""
        X = np.empty((len(self._x_names), state.n))
        for k, name in enumerate(self._x_names):
            X[k] = inputs[name]
        if messages is None:
            messages = self.messages_arrays(state, None)
        return self._run(state, X, messages)

    def _run(self, state: State, X: np.ndarray, msgs: "Messages") -> dict[str, np.ndarray]:
        O = np.empty((self._o_k, state.n))                 # the kernel writes every output of every robot
        self.raw_step(state, X, O, msgs)
        out = dict(zip(self._o_names, O))                  # rows of a fresh array: no copies needed
        out["state"] = state.I[state._state_row].copy()
        return out

    def raw_step(self, state: State, X: np.ndarray, O: np.ndarray, msgs: Messages) -> None:
        """One tick on already-validated arrays (what a fast host calls)."""
        fast = state.__dict__.get("_fast")
        if fast is None:
            fast = state._fast = (np.asarray([state.families[f] for f in self.layout.families], dtype=np.int64),
                                  np.zeros(4, dtype=np.int64))
            state._state_row = int(state.off[self._state_slot])
        fam, err = fast
        P = self._P if self._P is not None else self._param_vector()
        self.kernel(state.n, state.tick, P, state.F, state.I, X, O, state.EP, state.EN,
                    state.off, fam, msgs.offsets, msgs.sender, msgs.distance, msgs.bearing, err)
        if err[_KIND]:
            e = err.copy()
            err[:] = 0
            self.raise_kernel_error(e, state)
        state.EP, state.EN = state.EN, state.EP
        state.tick += 1

    def raise_kernel_error(self, err, state: State):
        """Raise the :class:`KernelError` a checked kernel's error row ``err`` (robot, tick, value,
        kind: 1 NaN, 2 infinite) describes, with the value's .endo location; for a host that runs
        the kernel itself (the simulator's loop) and finds ``err[KE["kind"]] != 0``."""
        robot, tick, vid, kind = (int(err[KE[f]]) for f in ("robot", "tick", "value", "kind"))
        what, name, span = self.spans[vid] if 0 <= vid < len(self.spans) else ("value", "?", None)
        loc = f"{span.file}:{span.line}:{span.col}" if span else self.model.name
        raise KernelError(f"{loc}: {what} '{name}' became {'NaN' if kind == KERR['nan'] else 'infinite'} "
                          f"at tick {tick} for robot {robot}")


def _division_site(e, params) -> str:
    """Where a constant divides by zero: the first division whose divisor folds to 0."""
    for n in ir.walk(e):
        if isinstance(n, ir.Binary) and n.op == "/" and const_value(n.right, params) == 0:
            s = n.right.span
            return f"{s.file}:{s.line}:{s.col}"
    return f"{e.span.file}:{e.span.line}:{e.span.col}"


_COMPILED: dict = {}


def _njit(name, fn, signature):
    """A small validator, compiled on first use for exactly ``signature``: arguments of other
    types raise TypeError (the dispatcher is the type check)."""
    f = _COMPILED.get(name)
    if f is None:
        from numba import njit
        f = _COMPILED[name] = njit(signature, cache=True, nogil=True)(fn)
    return f


def _csr_ok_py(off, src, dist, bear, n):
    if off.shape[0] != n + 1 or off[0] != 0 or dist.shape[0] != src.shape[0] or bear.shape[0] != src.shape[0]:
        return False
    for r in range(n):
        if off[r + 1] < off[r]:
            return False
    m = off[n]
    if src.shape[0] != m:
        return False
    for j in range(m):
        if src[j] < 0 or src[j] >= n or not (math.isfinite(dist[j]) and math.isfinite(bear[j])):
            return False
    return True


_KIND = KE["kind"]
_NDARRAY = frozenset({np.ndarray})
_DTYPE = operator.attrgetter("dtype")
_FAST_DTYPES = frozenset(np.dtype(t) for t in (np.bool_, np.int8, np.int16, np.int32, np.int64, np.uint8, np.uint16,
                                                np.uint32, np.uint64, np.float32, np.float64))
_PAD = np.zeros(1)
#: the compiled gathers; a model with more inputs takes the slow path (a host profile of this
#: package offers at most 12 inputs)
_WIDTHS = (4, 8, 16)


def _row_py(X, plan, k, a):
    """Check input ``a`` (row ``k`` of the plan) and copy it into ``X[k]``; ``k`` if it is not
    admissible (not of shape (n,), NaN or infinite, outside its kind or range), else -1."""
    n = X.shape[1]
    if a.ndim != 1 or a.size != n:
        return k
    kind, lo, hi, limit = plan[0, k], plan[1, k], plan[2, k], plan[3, k]
    for r in range(n):
        v = np.float64(a.flat[r])
        if not (v - v == 0.0):           # NaN or infinite
            return k
        if kind == 1.0 and v != 0.0 and v != 1.0:
            return k
        if kind == 2.0 and (v < 0.0 or v >= limit or v != np.floor(v)):
            return k
        if kind == 3.0 and v != np.floor(v):
            return k
        if v < lo or v > hi:
            return k
        X[k, r] = v
    return -1


def _gather4_py(X, plan, k, a0, a1, a2, a3):
    """The first ``k`` of the arrays checked and copied into X: the first bad input's index, or -1."""
    b = _row(X, plan, 0, a0)
    if b < 0 and k > 1:
        b = _row(X, plan, 1, a1)
    if b < 0 and k > 2:
        b = _row(X, plan, 2, a2)
    if b < 0 and k > 3:
        b = _row(X, plan, 3, a3)
    return b


def _gather8_py(X, plan, k, a0, a1, a2, a3, a4, a5, a6, a7):
    b = _row(X, plan, 0, a0)
    if b < 0 and k > 1:
        b = _row(X, plan, 1, a1)
    if b < 0 and k > 2:
        b = _row(X, plan, 2, a2)
    if b < 0 and k > 3:
        b = _row(X, plan, 3, a3)
    if b < 0 and k > 4:
        b = _row(X, plan, 4, a4)
    if b < 0 and k > 5:
        b = _row(X, plan, 5, a5)
    if b < 0 and k > 6:
        b = _row(X, plan, 6, a6)
    if b < 0 and k > 7:
        b = _row(X, plan, 7, a7)
    return b


def _gather16_py(X, plan, k, a0, a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11, a12, a13, a14, a15):
    b = _row(X, plan, 0, a0)
    if b < 0 and k > 1:
        b = _row(X, plan, 1, a1)
    if b < 0 and k > 2:
        b = _row(X, plan, 2, a2)
    if b < 0 and k > 3:
        b = _row(X, plan, 3, a3)
    if b < 0 and k > 4:
        b = _row(X, plan, 4, a4)
    if b < 0 and k > 5:
        b = _row(X, plan, 5, a5)
    if b < 0 and k > 6:
        b = _row(X, plan, 6, a6)
    if b < 0 and k > 7:
        b = _row(X, plan, 7, a7)
    if b < 0 and k > 8:
        b = _row(X, plan, 8, a8)
    if b < 0 and k > 9:
        b = _row(X, plan, 9, a9)
    if b < 0 and k > 10:
        b = _row(X, plan, 10, a10)
    if b < 0 and k > 11:
        b = _row(X, plan, 11, a11)
    if b < 0 and k > 12:
        b = _row(X, plan, 12, a12)
    if b < 0 and k > 13:
        b = _row(X, plan, 13, a13)
    if b < 0 and k > 14:
        b = _row(X, plan, 14, a14)
    if b < 0 and k > 15:
        b = _row(X, plan, 15, a15)
    return b


_row = _gather4 = _gather8 = _gather16 = None      # their compiled dispatchers, set by _gather()


def _gather(width: int):
    """The compiled gather for ``width`` inputs. Compiled on first call for the dtypes it is given
    (one specialisation per combination, kept in Numba's cache); the four functions call each other
    through this module's globals, which therefore hold the compiled dispatchers before any call."""
    f = _COMPILED.get(width)
    if f is None:
        from numba import njit
        g = globals()
        for name in ("_row",) + tuple(f"_gather{w}" for w in _WIDTHS):
            g[name] = njit(cache=True, nogil=True)(g[name + "_py"])
        _COMPILED.update({w: g[f"_gather{w}"] for w in _WIDTHS})
        f = _COMPILED[width]
    return f


def _csr_ok(m: "Messages", n: int) -> bool:
    """Well-formed CSR arrays of the kernel's types (int64 offsets and senders, float64
    distances and bearings, contiguous); anything else is False (the slow path names it)."""
    f = _COMPILED.get("csr") or _njit("csr", _csr_ok_py,
                                      "boolean(int64[::1], int64[::1], float64[::1], float64[::1], int64)")
    try:
        return f(m.offsets, m.sender, m.distance, m.bearing, n)
    except TypeError:
        return False


def _dtype_word(s: Slot) -> str:
    if s.dtype.startswith("index:"):
        return f"a member of '{s.dtype[6:]}' (0..K-1)"
    return {"bool": "bool", "float": "float"}.get(s.dtype, s.dtype)


