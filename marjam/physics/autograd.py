"""The compiled physics, run on another array library (torch, for autograd).

The models of `channels`, `energy`, `reward` and `uav` are written once, as
elementwise numpy code that numba compiles for the step kernel.  An
optimiser that wants gradients (`marjam.analysis.upper_bound`) needs the same
formulas on torch tensors; copying them into torch would give two sources
that drift apart.  Instead, `on_namespace(fn, xp)` takes the Python source
numba compiled (``fn.py_func``) and rebinds its module global ``np`` to an
array-API namespace ``xp`` (``array_api_compat.torch`` by default): the same
code object, evaluated by torch.  The numba kernels are untouched.

Two things keep the rebinding honest:

* every ``np.<name>`` the function reads must exist in ``xp`` (checked when
  the function is rebound, so a formula using a numpy-only call fails loudly
  rather than at the first tensor);
* array-API functions want at least one array argument, while the physics
  also calls them on two scalars (``np.maximum(r_min, 1e-300)``); the
  namespace handed to the function lifts all-scalar calls to 0-d float64
  arrays of ``xp``, and does the same for every float argument of the
  functions outside the array API that want arrays only (`TENSORS_ONLY`:
  ``np.fmax(x, 0.0)``).

Other compiled functions the source calls are rebound the same way, so a
model built from smaller models works too.
"""

import dis
import functools
import itertools
import types

__all__ = ["TENSORS_ONLY", "numpy_attributes", "on_namespace", "torch_namespace"]

TENSORS_ONLY = frozenset({"fmax", "fmin"})
"""Functions whose float arguments the namespace lifts to 0-d arrays even beside an array (torch's
own `fmax` and `fmin`, which the array-API wrapper does not cover, take tensors only)."""


def _source_function(fn):
    """The plain Python function behind a numba dispatcher (or `fn` itself)."""
    return getattr(fn, "py_func", fn)


def numpy_attributes(fn, module_name="np"):
    """The names ``fn`` reads from its global `module_name` (``np.maximum`` -> ``maximum``)."""
    code = _source_function(fn).__code__
    names = set()
    instructions = list(dis.get_instructions(code))
    for first, second in itertools.pairwise(instructions):
        if first.opname == "LOAD_GLOBAL" and first.argval == module_name and second.opname in (
                "LOAD_ATTR", "LOAD_METHOD"):
            names.add(second.argval)
    return names


class _ScalarLiftingNamespace:
    """An array-API namespace whose functions accept all-scalar arguments, lifted to 0-d arrays."""

    def __init__(self, xp):
        self._xp = xp

    def __repr__(self):
        return f"<{self._xp.__name__}, all-scalar calls lifted>"

    def __getattr__(self, name):
        value = getattr(self._xp, name)
        if not callable(value) or isinstance(value, type):
            return value
        xp = self._xp
        tensors_only = name in TENSORS_ONLY

        @functools.wraps(value)
        def lifted(*args, **kwargs):
            if tensors_only:
                args = tuple(xp.asarray(a, dtype=xp.float64) if isinstance(a, float) else a for a in args)
            elif args and all(isinstance(a, (int, float)) for a in args):
                args = (xp.asarray(args[0], dtype=xp.float64), *args[1:])
            return value(*args, **kwargs)

        setattr(self, name, lifted)  # cache: later lookups skip __getattr__
        return lifted


@functools.cache
def torch_namespace():
    """``array_api_compat.torch``, with all-scalar calls lifted to 0-d float64 tensors."""
    import array_api_compat.torch

    return _ScalarLiftingNamespace(array_api_compat.torch)


def _is_compiled(value):
    return hasattr(value, "py_func") and callable(value)


_REBOUND = {}  # (function, id(namespace)) -> (namespace, rebound function); holds the namespace alive


def _rebound(fn, namespace):
    key = (fn, id(namespace))
    if key not in _REBOUND:
        _REBOUND[key] = (namespace, _rebind(fn, namespace))
    return _REBOUND[key][1]


def _rebind(fn, namespace):
    source = _source_function(fn)
    missing = sorted(n for n in numpy_attributes(source) if not hasattr(namespace, n))
    if missing:
        raise NotImplementedError(f"{source.__module__}.{source.__name__} uses np.{', np.'.join(missing)}, "
                                  f"which the namespace {namespace!r} lacks")
    scope = dict(source.__globals__)
    scope["np"] = namespace
    for name in source.__code__.co_names:  # compiled helpers the source calls
        value = scope.get(name)
        if _is_compiled(value):
            scope[name] = _rebound(value, namespace)
    twin = types.FunctionType(source.__code__, scope, source.__name__, source.__defaults__, source.__closure__)
    twin.__qualname__, twin.__doc__ = source.__qualname__, source.__doc__
    twin.__wrapped__ = source
    return twin


def on_namespace(fn, xp=None):
    """`fn` (a numba-compiled elementwise physics function, or its Python source) evaluated
    with ``np`` bound to the array namespace `xp` (default: torch, see `torch_namespace`).

    The result computes exactly what `fn` computes, in the same units, on `xp`'s arrays;
    on torch tensors it is differentiable by autograd.  Raises `NotImplementedError` when
    `fn` reads an ``np`` attribute that `xp` lacks."""
    return _rebound(fn, torch_namespace() if xp is None else xp)
