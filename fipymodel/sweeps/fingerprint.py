"""Keys of callables: a study's case store names a scene that holds a Python callable
(a law, a mask) by a fingerprint of the callable's code, constants, defaults, closure
values and the globals it uses, so two different lambdas are two cases and the same
code is one.  A callable that cannot be fingerprinted reliably (it holds an object that
cannot be pickled) raises :class:`UnkeyableCallable`."""

from __future__ import annotations

import functools
import hashlib
import pickle
import secrets
import types

import numpy as np

__all__ = ["PROCESS_SALT", "UnkeyableCallable", "callable_fingerprint", "callable_name"]

PROCESS_SALT = secrets.token_hex(8)
_PLAIN = (type(None), bool, int, float, complex, str, bytes)


class UnkeyableCallable(ValueError):
    """A callable whose code or values cannot be fingerprinted reliably."""


def callable_name(value) -> str:
    return getattr(value, "__qualname__", None) or type(value).__name__


def callable_fingerprint(value) -> str:
    """SHA-256 of a callable's code and of every value it depends on: for a Python
    function its bytecode and constants (nested functions included), argument and
    variable names, defaults, the values its closure cells hold and the globals
    it names (recursively for functions, by name for modules, by content for
    data); for other callables their class's ``__call__`` and their pickled state.
    ``UnkeyableCallable`` if a value cannot be fingerprinted (cannot be pickled)."""
    return hashlib.sha256(repr(_token(value, set())).encode()).hexdigest()


def _code_token(code: types.CodeType, seen: set) -> tuple:
    consts = tuple(_code_token(c, seen) if isinstance(c, types.CodeType) else _token(c, seen)
                   for c in code.co_consts)
    return ("code", code.co_code.hex(), consts, code.co_names, code.co_varnames,
            code.co_freevars, code.co_cellvars, code.co_argcount, code.co_posonlyargcount,
            code.co_kwonlyargcount, code.co_flags)


def _global_names(code: types.CodeType) -> set:
    names = set(code.co_names)
    for c in code.co_consts:
        if isinstance(c, types.CodeType):
            names |= _global_names(c)
    return names


def _function_token(fn: types.FunctionType, seen: set) -> tuple:
    if id(fn) in seen:                              # recursion (a function naming itself)
        return ("function-ref", fn.__module__, fn.__qualname__)
    seen.add(id(fn))
    closure = []
    for cell in fn.__closure__ or ():
        try:
            contents = cell.cell_contents
        except ValueError:                          # an empty cell
            closure.append(("empty-cell",))
        else:
            closure.append(_token(contents, seen))
    used = sorted(n for n in _global_names(fn.__code__) if n in fn.__globals__)
    return ("function", fn.__module__, fn.__qualname__, _code_token(fn.__code__, seen),
            _token(fn.__defaults__, seen), _token(fn.__kwdefaults__, seen), tuple(closure),
            tuple((n, _token(fn.__globals__[n], seen)) for n in used))


def _token(value, seen: set):
    """A hashable, printable stand-in for ``value`` (see :func:`callable_fingerprint`)."""
    if isinstance(value, _PLAIN):
        return (type(value).__name__, repr(value))
    if isinstance(value, (tuple, list)):
        return (type(value).__name__, tuple(_token(v, seen) for v in value))
    if isinstance(value, (set, frozenset)):
        return (type(value).__name__, tuple(sorted(repr(_token(v, seen)) for v in value)))
    if isinstance(value, dict):
        return ("dict", tuple(sorted((repr(_token(k, seen)), repr(_token(v, seen)))
                                     for k, v in value.items())))
    if isinstance(value, np.ndarray):
        if value.dtype == object:
            return ("ndarray", "object", value.shape, _token(value.tolist(), seen))
        data = hashlib.sha256(np.ascontiguousarray(value).tobytes()).hexdigest()
        return ("ndarray", value.dtype.str, value.shape, data)
    if isinstance(value, np.generic):
        return ("numpy", value.dtype.str, value.tobytes().hex())
    if isinstance(value, types.ModuleType):
        return ("module", value.__name__)
    if isinstance(value, types.FunctionType):
        return _function_token(value, seen)
    if isinstance(value, types.MethodType):
        return ("method", _token(value.__func__, seen), _token(value.__self__, seen))
    if isinstance(value, functools.partial):
        return ("partial", _token(value.func, seen), _token(value.args, seen),
                _token(value.keywords, seen))
    if isinstance(value, type):
        return ("class", value.__module__, value.__qualname__)
    if isinstance(value, (types.BuiltinFunctionType, np.ufunc)):
        owner = getattr(value, "__self__", None)
        name = (getattr(value, "__module__", None), getattr(value, "__qualname__", value.__name__))
        if owner is None or isinstance(owner, types.ModuleType):
            return ("builtin", *name)
        return ("builtin-method", *name, _token(owner, seen))
    try:
        state = pickle.dumps(value, protocol=4)
    except Exception as exc:  # noqa: BLE001 - anything unpicklable has no fingerprint
        raise UnkeyableCallable(f"it uses a {type(value).__module__}.{type(value).__qualname__} "
                                f"object that cannot be fingerprinted (not picklable: "
                                f"{type(exc).__name__}: {exc})") from None
    call = getattr(type(value), "__call__", None)
    return ("object", type(value).__module__, type(value).__qualname__,
            hashlib.sha256(state).hexdigest(),
            _function_token(call, seen) if isinstance(call, types.FunctionType) else None)
