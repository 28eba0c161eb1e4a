"""Small shared helpers: atomic file writes, RNG state capture, dataclass -> argparse."""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import itertools
import json
import os
import random
import tempfile
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import torch


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to a temporary file next to ``path``, then ``os.replace`` it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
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


def atomic_write_json(obj: Any, path: str | os.PathLike) -> None:
    """JSON dump through a temporary file and ``os.replace``."""
    atomic_write_bytes(path, (json.dumps(obj, indent=2, default=_json_default) + "\n").encode())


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


def add_dataclass_arguments(parser: argparse.ArgumentParser, cls, skip=()) -> None:
    """One ``--field-name`` option per dataclass field, help = the field's docstring."""
    docs = field_docs(cls)
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        opt = "--" + f.name.replace("_", "-")
        default = f.default
        typ = f.type if isinstance(f.type, type) else eval(f.type, vars(inspect.getmodule(cls)))
        help_ = docs.get(f.name, "") + f" (default: {default!r})"
        if typ is bool:
            parser.add_argument(opt, dest=f.name, action=argparse.BooleanOptionalAction,
                                default=None, help=help_)
        else:
            base = typ
            if getattr(typ, "__args__", None):  # Optional[...] / X | None
                base = next(t for t in typ.__args__ if t is not type(None))
            parser.add_argument(opt, dest=f.name, type=base, default=None, help=help_)


def dataclass_from_args(cls, args: argparse.Namespace, **overrides):
    """Instantiate ``cls`` from parsed options (unset options keep the field defaults)."""
    kw = {}
    for f in dataclasses.fields(cls):
        v = getattr(args, f.name, None)
        if v is not None:
            kw[f.name] = v
    kw.update(overrides)
    return cls(**kw)
