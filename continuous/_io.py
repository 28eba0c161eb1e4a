"""Small shared helpers: atomic file writes, one reader for the run files (JSON, JSON lines,
torch checkpoints) whose errors name the file and the defect, RNG state capture, dataclass ->
argparse and the command lines' parser (:class:`CLIParser`), checks of user input (field types,
seeds, output directories) that name the option at fault. torch is imported where it is
used, so that :mod:`continuous.config`, which imports this module, loads without torch."""

from __future__ import annotations

import argparse
import ast
import dataclasses
import hashlib
import inspect
import io
import itertools
import json
import math
import os
import random
import sys
import tempfile
import textwrap
from collections.abc import Callable
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np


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
    import torch  # lazy: continuous.config imports _io and must load without torch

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


# ---------------------------------------------------------------------------- reading run files
def _first_line(e: BaseException) -> str:
    return (str(e).strip().splitlines() or [""])[0]


def _existing_file(path: str | os.PathLike, what: str) -> Path:
    """``path`` as a ``Path`` if it is a file; else ``FileNotFoundError`` ``"what: path ..."``."""
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"{what}: {p} does not exist")
    if not p.is_file():
        raise FileNotFoundError(f"{what}: {p} is not a file")
    return p


def read_json(path: str | os.PathLike, what: str, *, expect: type | None = dict,
              require: tuple[str, ...] = ()) -> Any:
    """The JSON document in ``path``, checked; errors name ``what`` (the option or the kind of
    file, e.g. ``"reward_from"``) and the file, and say what is wrong.

    Raises ``FileNotFoundError`` (no such file, or a directory) or ``ValueError``: empty (only
    whitespace), not UTF-8 text, truncated (the text ends inside the document, e.g. a process
    killed while writing it), otherwise not valid JSON (the message and line / column of
    ``json``), not of type ``expect`` (default a JSON object; ``None``: any), or (an object)
    lacking one of the keys ``require``.
    """
    p = _existing_file(path, what)
    raw = p.read_bytes()
    if not raw.strip():
        raise ValueError(f"{what}: {p} is empty ({len(raw)} bytes), not a JSON document")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ValueError(f"{what}: {p} is not a JSON text file (not UTF-8 at byte "
                         f"{e.start})") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        # torn: an object or array whose error sits in its last line (a partial token such as
        # `nu` or `-` included), where a write cut short leaves it; a mistake further up, or
        # text that never was JSON, is not torn
        torn = "truncated (the text ends inside the document), " if e.msg.startswith(
            "Unterminated") or (e.pos > 0 and text.lstrip()[:1] in "{["
                                and "\n" not in text[e.pos:].strip()) else ""
        raise ValueError(f"{what}: {p} is not valid JSON: {torn}{e.msg} (line {e.lineno}, "
                         f"column {e.colno})") from None
    if expect is not None and not isinstance(doc, expect):
        want = "a JSON object" if expect is dict else f"a JSON {expect.__name__}"
        raise ValueError(f"{what}: {p} holds a JSON {type(doc).__name__}, not {want}")
    missing = [k for k in require if k not in doc]
    if missing:
        raise ValueError(f"{what}: {p} has no {', '.join(repr(k) for k in missing)} "
                         f"{'key' if len(missing) == 1 else 'keys'}")
    return doc


def read_jsonl(path: str | os.PathLike, what: str, *, torn_last: str = "note") -> list[dict]:
    """The records (JSON objects, one a line; blank lines skipped) of a ``.jsonl`` file such as
    a run's ``metrics.jsonl``.

    A malformed line raises ``ValueError`` naming ``what``, the file and the line, except the
    last one, which a kill during its write leaves torn: ``torn_last`` ``"note"`` drops it with
    a note on stderr, ``"drop"`` drops it silently, ``"error"`` raises as for any other line.
    ``FileNotFoundError`` as :func:`read_json`.
    """
    p = _existing_file(path, what)
    try:
        text = p.read_bytes().decode("utf-8")
    except UnicodeDecodeError as e:
        raise ValueError(f"{what}: {p} is not a JSON-lines text file (not UTF-8 at byte "
                         f"{e.start})") from None
    numbered = [(i, ln) for i, ln in enumerate(text.split("\n"), 1) if ln.strip()]
    out = []
    for k, (i, ln) in enumerate(numbered):
        try:
            rec = json.loads(ln)
            err = None if isinstance(rec, dict) else f"a JSON {type(rec).__name__}, not an object"
        except json.JSONDecodeError as e:
            rec, err = None, e.msg
        if err is None:
            out.append(rec)
            continue
        if k == len(numbered) - 1 and torn_last != "error":
            if torn_last == "note":
                print(f"note: {p}, line {i}: skipped a torn last line ({len(ln)} characters, "
                      "written when the run was stopped)", file=sys.stderr)
            continue
        raise ValueError(f"{what}: {p}, line {i}: not a JSON record ({err})")
    return out


def read_torch(path: str | os.PathLike, what: str, *, require: tuple[str, ...] = (),
               map_location: Any = None) -> Any:
    """``torch.load`` of a run file (``checkpoint.pt``, ``final_model.pt``, ...), checked;
    errors name ``what`` and the file.

    Raises ``FileNotFoundError`` (no such file) or ``ValueError``: empty (0 bytes), not
    readable by ``torch.load`` (truncated, e.g. half written, or not written by ``torch.save``:
    the loader's first message line is quoted), or, when ``require`` is given, not a dict with
    those keys.
    """
    import torch  # lazy: continuous.config imports _io and must load without torch

    p = _existing_file(path, what)
    if p.stat().st_size == 0:
        raise ValueError(f"{what}: {p} is empty (0 bytes), not a torch checkpoint")
    try:
        obj = torch.load(p, weights_only=False, map_location=map_location)
    except Exception as e:  # truncated zip, random bytes, OSError [Errno 22] of a torn file
        raise ValueError(f"{what}: {p} is not a readable checkpoint (truncated, or not written "
                         f"by torch.save; {type(e).__name__}: {_first_line(e)})") from None
    if require:
        if not isinstance(obj, dict):
            raise ValueError(f"{what}: {p} holds a {type(obj).__name__}, not a checkpoint dict")
        missing = [k for k in require if k not in obj]
        if missing:
            raise ValueError(f"{what}: {p} lacks the keys {missing} of this kind of checkpoint")
    return obj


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
    import torch  # lazy: continuous.config imports _io and must load without torch

    return {"python": random.getstate(), "torch": torch.get_rng_state()}


def set_rng_state(st: dict) -> None:
    """Restore :func:`rng_state`."""
    import torch  # lazy: continuous.config imports _io and must load without torch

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
    import torch  # lazy: continuous.config imports _io and must load without torch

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


class CLIParser(argparse.ArgumentParser):
    """The ``argparse`` parser of this package's command lines: a usage error prints two lines,
    ``PROG: error: MESSAGE`` and ``see 'PROG --help'``, and exits with status 2 (argparse's own
    prints the whole usage first, 37 lines for ``continuous.train``, before the line that
    matters). Subcommands' parsers (``add_subparsers``) are of the same class."""

    def error(self, message: str):
        """Print the one-line error and the pointer to ``--help``, exit 2."""
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())}\n"
                     f"see '{self.prog} --help'\n")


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


def package_relative(p: str | os.PathLike) -> str:
    """``p`` relative to the directory that holds the ``continuous`` package (e.g.
    ``continuous/data/hopper/demos.npz``) when it lies inside it, else ``p`` unchanged: result
    files then carry no absolute paths of the machine they ran on."""
    root = Path(__file__).resolve().parents[1]
    try:
        return Path(p).resolve().relative_to(root).as_posix()
    except ValueError:  # outside the package tree (a user's file): keep it as given
        return str(p)


def read_metrics(run_dir: str | Path) -> list[dict]:
    """The records of ``RUN_DIR/metrics.jsonl`` (:func:`continuous._io.read_jsonl`: a torn last
    line, left by a kill, is skipped with a note; another malformed line raises ``ValueError``
    naming the file and line)."""
    p = Path(run_dir) / "metrics.jsonl"
    if not p.exists():
        raise FileNotFoundError(f"no metrics.jsonl in {run_dir}")
    return read_jsonl(p, "RUN_DIR")
