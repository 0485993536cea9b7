r"""The scenario reference page (``docs/scenarios.md``), generated from the schema so the page and the validator cannot drift."""

from __future__ import annotations

from pathlib import Path

from vlink.scenario.dump import plain_value, toml_value
from vlink.scenario.parsers import REQUIRED, Derived
from vlink.scenario.schema import SECTIONS, Key, keys_of

# -- the reference page -------------------------------------------------------------------

BEGIN_MARK = "<!-- BEGIN GENERATED: vlink.scenario.reference_markdown() -->"
END_MARK = "<!-- END GENERATED -->"

_TITLES = {
    "": "Top level",
    "robot": "`[robot]`",
    "virtual_link": "`[virtual_link]`",
    "target": "`[target]`",
    "target.estimator": "`[target.estimator]` (used when `velocity_known = false` and when the target is unseen)",
    "sensor": "`[sensor]`",
    "sensor.faults": "`[sensor.faults]` (fault injection; all off by default)",
    "simulator": "`[simulator]` (what closes the loop: the kinematic model, or MuJoCo's physics and rendered camera)",
    "obstacles": "`[[obstacles]]` (any number)",
    "tasks": "`[[tasks]]`: keys of every task (highest priority first)",
    "solver": "`[solver]`",
    "output": "`[output]`",
}


def _format_default(key: Key) -> str:
    if key.default is REQUIRED:
        return "required"
    if isinstance(key.default, Derived):
        return key.default.text
    if key.default is None:
        return "omitted"
    return f"`{toml_value(plain_value(key.default))}`"


def reference_markdown() -> str:
    """The schema as Markdown tables: the generated part of ``docs/scenarios.md``."""
    out = [BEGIN_MARK, ""]
    for section in SECTIONS:
        keys = keys_of(section)
        if not keys:
            continue
        if section.startswith("tasks."):
            title = f"`[[tasks]]` with `type = \"{section.split('.', 1)[1]}\"`"
        else:
            title = _TITLES[section]
        out += [f"### {title}", "", "| key | type | unit | default | allowed | meaning |",
                "|---|---|---|---|---|---|"]
        for key in keys:
            doc = key.doc
            if key.when is not None:
                doc += f" Only when `{key.when[0]}` is " + " or ".join(f"`{v}`" for v in key.when[1]) + "."
            cells = [f"`{key.dotted}`", key.type, key.unit or "-", _format_default(key), key.allowed, doc]
            out.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
        out.append("")
    out.append(END_MARK)
    return "\n".join(out) + "\n"


def update_reference_page(path: str | Path) -> bool:
    """Rewrite the generated part of the reference page; True if it changed."""
    path = Path(path)
    text = path.read_text()
    head, rest = text.split(BEGIN_MARK, 1)
    _, tail = rest.split(END_MARK, 1)
    new = head + reference_markdown().rstrip("\n") + tail
    if new != text:
        path.write_text(new)
    return new != text

