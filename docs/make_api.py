"""Write docs/api.md from the package's docstrings: ``python docs/make_api.py``.

Each public module (its ``__all__``) gets a section; each public function or
class its signature and docstring (and the public methods of classes).
"""

from __future__ import annotations

import importlib
import inspect
from pathlib import Path

MODULES = ["system", "arithmetic", "discount", "errors", "dp", "orbits", "dissipativity", "reachability", "mpc", "theory",
           "strategies", "grid", "continuous", "continuous.storage", "continuous.refine", "models", "io", "plot", "paper", "paper.discounts",
           "cli"]


def _doc(obj) -> str:
    return inspect.cleandoc(obj.__doc__ or "(no docstring)")


def _signature(name, obj) -> str:
    try:
        return f"{name}{inspect.signature(obj)}"
    except (TypeError, ValueError):
        return name


def module_section(modname: str) -> str:
    mod = importlib.import_module(f"finite_empc.{modname}")
    parts = [f"## `finite_empc.{modname}`\n", _doc(mod), ""]
    for name in getattr(mod, "__all__", []):
        obj = getattr(mod, name)
        if inspect.isclass(obj):
            parts += [f"### class `{_signature(name, obj)}`\n", "```text", _doc(obj), "```", ""]
            for mname, member in inspect.getmembers(obj):
                if mname.startswith("_") or mname not in obj.__dict__:
                    continue
                if inspect.isfunction(member) or isinstance(obj.__dict__[mname], (classmethod, staticmethod)):
                    parts += [f"#### `{name}.{_signature(mname, member)}`\n", "```text", _doc(member), "```", ""]
                elif isinstance(obj.__dict__[mname], property) and member.__doc__:
                    parts += [f"#### `{name}.{mname}` (property)\n", _doc(member), ""]
        elif callable(obj):
            parts += [f"### `{_signature(name, obj)}`\n", "```text", _doc(obj), "```", ""]
        else:
            parts += [f"### `{name}`\n", f"`{obj!r}`", ""]
    return "\n".join(parts)


def main() -> None:
    sections = ["# API reference\n", "Generated from the docstrings by `python docs/make_api.py`; "
                "do not edit by hand.\n"]
    for m in MODULES:
        try:
            sections.append(module_section(m))
        except ImportError:
            continue
    Path(__file__).with_name("api.md").write_text("\n".join(sections))


if __name__ == "__main__":
    main()
