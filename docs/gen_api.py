r"""Generate the API sections of the algorithm pages from the docstrings.

Each page ``docs/algorithms/<page>.md`` holds one or more blocks between the markers
``<!-- api:<block>:start -->`` and ``<!-- api:<block>:end -->``. A block is the header line
:data:`HEADER` followed, for each object of :data:`API_OBJECTS`, by

* a heading ``#### `name` `` (the name as listed below),
* its signature in a ``python`` code block (``class Name(...)`` / ``def name(...)``, without
  annotations or ``self``; defaults as ``repr``),
* its docstring (``inspect.getdoc``) converted from reStructuredText / numpy style to Markdown:
  ````x```` -> `` `x` ``, ``:math:`x``` -> ``$x$``, ``.. math::`` -> ``$$...$$`` (one line),
  ``:func:`~a.b``` (and the other roles) -> `` `a.b` ``, simple RST tables -> pipe tables,
  and the sections ``Parameters`` / ``Returns`` / ``Attributes`` / ... -> a bold title and one
  bullet per entry (``name : text`` -> ``- `name`: text``, continuation lines joined), prose
  sections (``Notes``, ...) -> a bold title and the text.

The docstrings are the reference; these blocks are a copy that must not drift. Usage, from the
repository root::

    python docs/gen_api.py           # rewrite the blocks in place (only between the markers)
    python docs/gen_api.py --check   # exit 1 and name each stale page/block; rewrite nothing

(exit 2: a page is missing or its markers are broken).

``tests/test_docs_api.py`` runs the check. Only the standard library and the project's own
packages are imported.
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import re
import sys
from collections.abc import Callable, Iterable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGES_DIR = ROOT / "docs" / "algorithms"

HEADER = (
    "Generated from the docstrings (the reference; `help(...)` shows the same). "
    "Regenerate after API changes."
)

# page (docs/algorithms/<page>.md) -> block name (the <!-- api:<block>:start/end --> markers)
# -> objects, in page order. A name is resolved inside ``wail_ref`` unless it starts with
# ``continuous.`` (so ``algorithms.WAIL`` is ``wail_ref.algorithms.WAIL``); the heading shows it
# as written here. ``Class.method`` documents a method.
API_OBJECTS: dict[str, dict[str, tuple[str, ...]]] = {
    "wail": {
        "wail": (
            "algorithms.WAIL",
            "algorithms.WAIL.fit",
            "regularized.omega",
            "regularized.ot_dual_objective",
            "regularized.ot_dual_objective_two_potentials",
            "regularized.maximize_ot_dual",
            "ot.wasserstein",
            "costs.euclidean_cost",
            "apprenticeship.wasserstein_apprenticeship",
            "apprenticeship.adversarial_apprenticeship",
            "apprenticeship.apprenticeship_dual_value",
            "convergence.wail_tabular",
            "continuous.rewards.wail_dual_objective",
            "continuous.rewards.ground_cost",
            "continuous.rewards.reward_inputs",
            "continuous.rewards.FeatureScaler",
            "continuous.rewards.cost_feature_columns",
            "continuous.rewards.cost_shares",
            "continuous.rewards.rollout_samples",
            "continuous.rewards.demo_samples",
            "continuous.rewards.policy_rewards",
            "continuous.networks.ScalarNet",
            "continuous.train.TrainConfig",
            "continuous.train.train",
            "continuous.train.resume",
        ),
    },
    "gail": {
        "gail": (
            "algorithms.GAIL",
            "algorithms.GAIL.fit",
            "algorithms.discriminator_objective",
            "apprenticeship.gail_discriminator",
            "apprenticeship.gail_objective",
            "apprenticeship.gail_apprenticeship",
            "apprenticeship.jensen_shannon",
            "continuous.rewards.gail_discriminator_loss",
            "continuous.rewards.gail_reward",
        ),
    },
    "bc": {
        "bc": (
            "algorithms.BC",
            "algorithms.BC.fit",
            "continuous.rl.bc.bc_loss",
            "continuous.rl.bc.fit_bc",
            "continuous.rl.bc.fit_bc_validated",
            "continuous.rl.bc.ValidatedBC",
        ),
    },
    "mce_irl": {
        "mce_irl": (
            "algorithms.MCEIRL",
            "algorithms.MCEIRL.fit",
            "algorithms.mce_features",
            "planning.soft_value_iteration",
            "planning.temperature_for",
            "apprenticeship.soft_optimal_value",
        ),
    },
    "trpo": {
        "trpo": (
            "continuous.rl.trpo.compute_gae",
            "continuous.rl.trpo.conjugate_gradient",
            "continuous.rl.trpo.mean_kl",
            "continuous.rl.trpo.fisher_vector_product",
            "continuous.rl.trpo.trpo_step",
            "continuous.rl.trpo.TRPOStepResult",
            "continuous.rl.trpo.fit_value",
            "continuous.rl.trpo.update_policy",
            "algorithms.mirror_policy_step",
            "convergence.trpo_step",
            "convergence.kl_schedule",
        ),
    },
}

# numpy-style sections: entries ("name : text") rendered as bullets, or prose kept as text
LIST_SECTIONS = (
    "Parameters", "Other Parameters", "Returns", "Yields", "Receives", "Attributes", "Raises",
    "Warns", "Methods",
)
PROSE_SECTIONS = ("Notes", "References", "Examples", "See Also", "Warnings")

_ENTRY = re.compile(r"^(?P<name>\*{0,2}[A-Za-z_]\w*(?:\s*,\s*\*{0,2}[A-Za-z_]\w*)*)\s+:\s*(?P<text>.*)$")
_TABLE_BORDER = re.compile(r"^=+(?: +=+)+$")
_ROLE = re.compile(r":(?:py:)?(?:func|class|meth|mod|attr|data|obj|exc|const|ref):`([^`]+)`")
_MATH_ROLE = re.compile(r":math:`([^`]*)`", re.DOTALL)
_LITERAL = re.compile(r"``(.+?)``", re.DOTALL)


# ----------------------------------------------------------------------------- resolving


def resolve(name: str) -> tuple[object, bool]:
    """The object named ``name`` (see :data:`API_OBJECTS`) and whether it is a method.

    Imports the longest importable module prefix, then follows attributes.
    """
    if str(ROOT) not in sys.path:  # `python docs/gen_api.py` puts docs/, not the root, first
        sys.path.insert(0, str(ROOT))
    full = name if name.startswith("continuous.") else f"wail_ref.{name}"
    parts = full.split(".")
    for k in range(len(parts) - 1, 0, -1):
        module = ".".join(parts[:k])
        try:
            obj: object = importlib.import_module(module)
        except ModuleNotFoundError as e:
            if e.name is not None and f"{module}.".startswith(f"{e.name}."):
                continue  # not a module: an attribute of a shorter prefix
            raise  # a missing dependency of a project module: say so, do not mask it
        owner: object = None
        for attr in parts[k:]:
            owner, obj = obj, getattr(obj, attr)
        is_method = inspect.isclass(owner) and not isinstance(
            inspect.getattr_static(owner, parts[-1]), staticmethod | classmethod
        )
        return obj, is_method
    raise ImportError(f"cannot import any module prefix of {full!r}")


# ----------------------------------------------------------------------------- signature


def signature(name: str, obj: object, is_method: bool) -> str:
    """``class Name(a, b=1)`` or ``def name(a, *, b=1)``: no annotations, no ``self``."""
    params = list(inspect.signature(obj).parameters.values())
    if is_method and params:
        params = params[1:]
    out: list[str] = []
    star_done = False
    for i, p in enumerate(params):
        if p.kind is p.VAR_POSITIONAL:
            out.append(f"*{p.name}")
            star_done = True
            continue
        if p.kind is p.VAR_KEYWORD:
            out.append(f"**{p.name}")
            continue
        if p.kind is p.KEYWORD_ONLY and not star_done:
            out.append("*")
            star_done = True
        text = p.name if p.default is p.empty else f"{p.name}={p.default!r}"
        out.append(text)
        nxt = params[i + 1] if i + 1 < len(params) else None
        if p.kind is p.POSITIONAL_ONLY and (nxt is None or nxt.kind is not p.POSITIONAL_ONLY):
            out.append("/")
    keyword = "class" if inspect.isclass(obj) else "def"
    return f"{keyword} {name.rsplit('.', 1)[-1]}({', '.join(out)})"


# ----------------------------------------------------------------------------- docstring


def inline(text: str) -> str:
    """Inline reST -> Markdown: literals, math, cross-reference roles."""
    text = _MATH_ROLE.sub(lambda m: f"${m.group(1)}$", text)
    text = _LITERAL.sub(lambda m: f"`{m.group(1)}`", text)

    def role(m: re.Match[str]) -> str:
        target = m.group(1)
        if target.endswith(">") and "<" in target:  # `title <target>`
            target = target[: target.rindex("<")].strip()
        return f"`{target.lstrip('~!')}`"

    return _ROLE.sub(role, text)


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


def _math_block(lines: list[str], i: int) -> tuple[str, int]:
    """``.. math::`` at ``lines[i]`` -> (``$$...$$``, index after the block)."""
    parts = [lines[i].strip()[len(".. math::"):].strip()]
    base = _indent(lines[i])
    j = i + 1
    while j < len(lines) and (not lines[j].strip() or _indent(lines[j]) > base):
        parts.append(lines[j].strip())
        j += 1
    while j > i + 1 and not lines[j - 1].strip():  # give back trailing blank lines
        j -= 1
    body = " ".join(p for p in parts if p)
    return f"\n$${body}$$", j


def _table(lines: list[str], i: int) -> tuple[list[str], int]:
    """Simple RST table starting at ``lines[i]`` (a border) -> Markdown pipe table lines."""
    border = lines[i]
    spans = [(m.start(), m.end()) for m in re.finditer(r"=+", border)]
    rows: list[list[str]] = []
    header_rows = 0
    borders = 1
    j = i + 1
    while j < len(lines) and lines[j].strip():
        if _TABLE_BORDER.match(lines[j].strip()):
            borders += 1
            j += 1
            if borders == 2:
                header_rows = len(rows)
                continue
            break
        line = lines[j]
        cells = []
        for k, (a, _) in enumerate(spans):
            b = spans[k + 1][0] if k + 1 < len(spans) else len(line)
            cells.append(line[a:b].strip())
        rows.append(cells)
        j += 1
    if borders < 3:  # two borders only: a table without header
        header_rows = 0

    def fmt(cells: list[str]) -> str:
        return "| " + " | ".join(inline(c).replace("|", r"\|") for c in cells) + " |"

    head = rows[:header_rows] if header_rows else [[""] * len(spans)]
    out = [fmt(head[0])]
    out.append("|" + "|".join("---" for _ in spans) + "|")
    out += [fmt(r) for r in head[1:]]
    out += [fmt(r) for r in rows[header_rows:]]
    return out, j


def _prose(lines: list[str]) -> list[str]:
    """Body text: math directives, tables and inline markup; line breaks are kept."""
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        stripped = line.strip()
        if stripped.startswith(".. math::"):
            text, i = _math_block(lines, i)
            out.append(text)
            continue
        if _TABLE_BORDER.match(stripped) and not line.startswith(" "):
            table, i = _table(lines, i)
            out += table
            continue
        out.append(line)
        i += 1
    return inline("\n".join(out)).split("\n")


def _entries(lines: list[str]) -> list[str]:
    """Section entries -> Markdown bullets.

    A line at the section's indentation that reads ``name : text`` (``name`` one or more
    comma-separated identifiers) starts an entry; every other non-blank line continues the
    current one (indented descriptions, and wrapped free text such as a ``Returns`` sentence).
    A named entry becomes one line ``- `name`: text``; free text keeps its line breaks, the
    continuation lines indented under the bullet.
    """
    items: list[tuple[str | None, list[str]]] = []
    for line in lines:
        if not line.strip():
            continue
        m = _ENTRY.match(line) if _indent(line) == 0 else None
        if m:
            items.append((m.group("name"), [m.group("text")] if m.group("text") else []))
        elif items:
            items[-1][1].append(line.strip())
        else:
            items.append((None, [line.strip()]))
    bullets = []
    for name, text in items:
        if name is not None:
            bullets.append(f"- `{name}`: " + inline(" ".join(text)))
        else:  # free text (e.g. a wrapped Returns sentence): one bullet, line breaks kept
            bullets.append("- " + inline("\n".join(text)).replace("\n", "\n  "))
    return bullets


def _split_sections(lines: list[str]) -> list[tuple[str | None, list[str]]]:
    known = LIST_SECTIONS + PROSE_SECTIONS
    sections: list[tuple[str | None, list[str]]] = [(None, [])]
    i = 0
    while i < len(lines):
        line = lines[i]
        nxt = lines[i + 1] if i + 1 < len(lines) else ""
        if (
            line.strip() in known
            and _indent(line) == 0
            and re.fullmatch(r"-{3,}", nxt.strip())
        ):
            sections.append((line.strip(), []))
            i += 2
            continue
        sections[-1][1].append(line)
        i += 1
    return sections


def render_docstring(doc: str) -> str:
    """A cleaned docstring (``inspect.getdoc``) as Markdown."""
    blocks: list[str] = []
    for title, lines in _split_sections(doc.splitlines()):
        while lines and not lines[0].strip():
            lines = lines[1:]
        while lines and not lines[-1].strip():
            lines = lines[:-1]
        if title is None:
            if lines:
                blocks.append("\n".join(_prose(lines)))
            continue
        body = _entries(lines) if title in LIST_SECTIONS else _prose(lines)
        blocks.append(f"**{title}**\n\n" + "\n".join(body))
    return "\n\n".join(blocks)


# ----------------------------------------------------------------------------- blocks


def render_object(name: str) -> str:
    """The Markdown of one object: heading, signature, docstring."""
    obj, is_method = resolve(name)
    doc = inspect.getdoc(obj)
    if not doc:
        raise ValueError(f"{name}: has no docstring (the API docs are generated from it)")
    return (
        f"#### `{name}`\n\n```python\n{signature(name, obj, is_method)}\n```\n\n"
        f"{render_docstring(doc)}\n"
    )


def render_block(names: Iterable[str]) -> str:
    """Everything between a block's start and end markers (newline-delimited)."""
    return "\n" + HEADER + "\n\n" + "\n".join(render_object(n) for n in names) + "\n"


def _markers(block: str) -> tuple[str, str]:
    return f"<!-- api:{block}:start -->", f"<!-- api:{block}:end -->"


def page_path(page: str) -> Path:
    return PAGES_DIR / f"{page}.md"


def regenerate(page: str, text: str) -> tuple[str, list[str]]:
    """``text`` of ``page`` with its blocks regenerated, and the names of the blocks that changed.

    Raises ``ValueError`` if a block's markers are missing, repeated or out of order.
    """
    stale = []
    for block, names in API_OBJECTS[page].items():
        start, end = _markers(block)
        if text.count(start) != 1 or text.count(end) != 1:
            raise ValueError(
                f"{page_path(page).name}: expected exactly one {start} and one {end}"
            )
        a = text.index(start) + len(start)
        b = text.index(end)
        if b < a:
            raise ValueError(f"{page_path(page).name}: {end} comes before {start}")
        new = render_block(names)
        if text[a:b] != new:
            stale.append(block)
            text = text[:a] + new + text[b:]
    return text, stale


def stale_blocks(pages: Iterable[str] | None = None) -> list[tuple[str, str]]:
    """(page file, block) for every block whose committed Markdown differs from the generator."""
    out = []
    for page in pages if pages is not None else API_OBJECTS:
        path = page_path(page)
        _, stale = regenerate(page, path.read_text(encoding="utf-8"))
        out += [(_show(path), block) for block in stale]
    return out


def _show(path: Path) -> str:
    try:
        return str(path.relative_to(ROOT))
    except ValueError:
        return str(path)


def main(argv: list[str] | None = None, echo: Callable[[str], None] = print) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument(
        "--check", action="store_true",
        help="exit 1 if a block differs from the docstrings; rewrite nothing",
    )
    args = parser.parse_args(argv)
    try:
        if args.check:
            stale = stale_blocks()
            for path, block in stale:
                echo(f"stale: {path} block api:{block} (run `python docs/gen_api.py`)")
            if not stale:
                echo(f"API docs are current ({sum(map(len, API_OBJECTS.values()))} blocks)")
            return 1 if stale else 0
        for page in API_OBJECTS:
            path = page_path(page)
            new, stale = regenerate(page, path.read_text(encoding="utf-8"))
            if stale:
                path.write_text(new, encoding="utf-8")
                echo(f"rewrote {_show(path)}: {', '.join(stale)}")
        return 0
    except (OSError, ValueError) as e:  # a missing page, broken markers
        echo(f"error: {e}")
        return 2


if __name__ == "__main__":
    sys.exit(main())
