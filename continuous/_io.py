"""Small shared helpers: atomic file writes, RNG state capture, dataclass -> argparse, checks of
user input (field types, seeds, output directories) that name the option at fault."""

from __future__ import annotations

import argparse
import ast
import dataclasses
import hashlib
import inspect
import itertools
import json
import math
import os
import random
import tempfile
import textwrap
from collections.abc import Callable
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
import torch


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to a temporary file next to ``path``, then ``os.replace`` it."""
    atomic_write_with(path, lambda fh: fh.write(data))


def atomic_write_with(path: str | os.PathLike, write: Callable[[BinaryIO], Any]) -> None:
    """Call ``write(fh)`` on a temporary binary file next to ``path``, then ``os.replace`` it
    (for writers that stream into a file, e.g. a pickled replay buffer of gigabytes)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_torch_save(obj: Any, path: str | os.PathLike) -> None:
    """``torch.save`` through a temporary file and ``os.replace`` (never a half-written file)."""
    import io

    buf = io.BytesIO()
    torch.save(obj, buf)
    atomic_write_bytes(path, buf.getvalue())


def atomic_write_json(obj: Any, path: str | os.PathLike, allow_nan: bool = True) -> None:
    """JSON dump through a temporary file and ``os.replace`` (``allow_nan=False``: refuse NaN /
    inf, which are not valid JSON, with ``ValueError``)."""
    text = json.dumps(obj, indent=2, default=_json_default, allow_nan=allow_nan)
    atomic_write_bytes(path, (text + "\n").encode())


def file_sha256(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file's bytes (the fingerprint of a demonstration file)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def remove_orphan_tmp(directory: str | os.PathLike) -> list[Path]:
    """Delete ``NAME.*.tmp`` files left in ``directory`` by :func:`atomic_write_bytes` calls that
    a ``kill -9`` stopped mid-write; returns the removed paths."""
    removed = []
    for p in sorted(Path(directory).glob("*.*.tmp")):
        if p.is_file():
            p.unlink()
            removed.append(p)
    return removed


def _json_default(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def rng_state() -> dict:
    """States of python's and torch's global RNGs (the code never draws from numpy's global
    RNG: environments carry their own generators, captured by the sampler)."""
    return {"python": random.getstate(), "torch": torch.get_rng_state()}


def set_rng_state(st: dict) -> None:
    """Restore :func:`rng_state`."""
    random.setstate(st["python"])
    torch.set_rng_state(st["torch"])


#: Largest accepted seed: numpy's legacy range, so that ``seed + offset`` (per-environment and
#: evaluation seeds) stays far inside what torch and numpy accept.
SEED_MAX = 2**32 - 1


def check_seed(seed: Any, name: str = "seed") -> None:
    """Raise ``ValueError`` unless ``seed`` is an int with ``0 <= seed <= SEED_MAX``."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ValueError(f"{name} must be an integer, got {seed!r}")
    if not 0 <= seed <= SEED_MAX:
        raise ValueError(f"{name} must satisfy 0 <= {name} <= 2**32 - 1 = {SEED_MAX}, got {seed}")


def seed_everything(seed: int) -> None:
    """Seed python's and torch's global RNGs."""
    random.seed(seed)
    torch.manual_seed(seed)


def field_docs(cls) -> dict[str, str]:
    """Docstrings written under the fields of a dataclass (``x: int = 1`` then ``\"\"\"doc\"\"\"``)."""
    src = textwrap.dedent(inspect.getsource(cls))
    body = ast.parse(src).body[0].body
    docs: dict[str, str] = {}
    for a, b in itertools.pairwise(body):
        if (
            isinstance(a, ast.AnnAssign)
            and isinstance(a.target, ast.Name)
            and isinstance(b, ast.Expr)
            and isinstance(b.value, ast.Constant)
            and isinstance(b.value.value, str)
        ):
            docs[a.target.id] = " ".join(b.value.value.split())
    return docs


def _field_type(cls, f: dataclasses.Field):
    """The annotation of field ``f`` of ``cls`` as an object (annotations may be strings)."""
    return f.type if not isinstance(f.type, str) else eval(f.type, vars(inspect.getmodule(cls)))


def _base_type(typ):
    """``int`` for ``int | None`` (the one non-None member of an optional), else ``typ``."""
    if getattr(typ, "__args__", None):
        return next(t for t in typ.__args__ if t is not type(None))
    return typ


def check_fields(obj, allow_none: bool = False) -> None:
    """Raise ``ValueError`` naming the first field of the dataclass ``obj`` whose value does not
    fit its annotation: ``int`` fields take ints (not bools), ``float`` fields finite real
    numbers (NaN / inf are refused: a silent NaN poisons a run or ``config.json``), ``bool``
    fields bools, ``str`` fields strings. ``None`` passes only where the annotation allows it
    and ``allow_none`` is true."""
    cls = type(obj)
    for f in dataclasses.fields(cls):
        typ = _field_type(cls, f)
        v = getattr(obj, f.name)
        if v is None:
            if allow_none and getattr(typ, "__args__", None) and type(None) in typ.__args__:
                continue
            raise ValueError(f"{f.name} must be set, got None")
        base = _base_type(typ)
        if base is bool:
            ok = isinstance(v, (bool, np.bool_))
        elif base is int:
            ok = isinstance(v, (int, np.integer)) and not isinstance(v, bool)
        elif base is float:
            ok = isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
            if ok and not math.isfinite(v):
                raise ValueError(f"{f.name} must be a finite number, got {v}")
        elif base is str:
            ok = isinstance(v, str)
        else:
            continue
        if not ok:
            raise ValueError(f"{f.name} must be {base.__name__}, got {v!r} ({type(v).__name__})")


def prepare_dir(path: str | os.PathLike, name: str) -> Path:
    """Create directory ``path`` (and its parents) or raise ``ValueError`` naming the option
    ``name``: ``path`` is a file, lies under a file, or cannot be created."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ValueError(f"{name}: {p} is a file, not a directory")
    for anc in p.parents:
        if anc.exists():
            if not anc.is_dir():
                raise ValueError(f"{name}: {p} lies under {anc}, which is a file")
            break
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ValueError(f"{name}: cannot create directory {p}: {e.strerror or e}") from None
    return p


def add_dataclass_arguments(parser: argparse.ArgumentParser, cls, skip=(),
                            default_help: dict[str, str] | None = None) -> None:
    """One ``--field-name`` option per dataclass field, help = the field's docstring followed by
    ``(default: ...)`` (the field default's repr, or ``default_help[name]``; nothing is added
    when the docstring already says ``(default``)."""
    docs = field_docs(cls)
    default_help = default_help or {}
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        opt = "--" + f.name.replace("_", "-")
        default = f.default
        typ = _field_type(cls, f)
        help_ = docs.get(f.name, "")
        if "(default" not in help_:
            help_ += f" (default: {default_help.get(f.name, repr(default))})"
        help_ = help_.replace("%", "%%")
        if _base_type(typ) is bool:
            parser.add_argument(opt, dest=f.name, action=argparse.BooleanOptionalAction,
                                default=None, help=help_)
        else:
            parser.add_argument(opt, dest=f.name, type=_base_type(typ), default=None, help=help_)


def dataclass_from_args(cls, args: argparse.Namespace, **overrides):
    """Instantiate ``cls`` from parsed options (unset options keep the field defaults)."""
    kw = {}
    for f in dataclasses.fields(cls):
        v = getattr(args, f.name, None)
        if v is not None:
            kw[f.name] = v
    kw.update(overrides)
    return cls(**kw)


def fill_task_defaults(cfg, base: dict, per_task: dict) -> None:
    """Set each task-dependent field of the config dataclass ``cfg`` that is still ``None`` to
    ``per_task[env_id][name]``, else ``base[name]`` (``env_id`` resolved from ``cfg.env``).
    The ``__post_init__`` of ``TrainConfig`` and ``ExpertConfig``: library and CLI alike."""
    from continuous.envs import resolve_env_id

    unset = [k for k in base if getattr(cfg, k) is None]
    if unset:
        task = per_task.get(resolve_env_id(cfg.env), {})
        for k in unset:
            setattr(cfg, k, task.get(k, base[k]))
