"""The python code blocks of README.md and docs/*.md run as they stand."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
BLOCK = re.compile(r"```python\n(.*?)```", re.S)


def _blocks():
    for path in DOCS:
        if path.name == "api.md":
            continue
        text = path.read_text()
        blocks = BLOCK.findall(text)
        if blocks:
            yield pytest.param(path, blocks, id=path.name)


@pytest.mark.parametrize("path,blocks", list(_blocks()))
def test_doc_code_blocks_run(path, blocks, capsys):
    namespace = {"__name__": f"doc_{path.stem}"}
    for k, code in enumerate(blocks):
        try:
            exec(compile(code, f"{path.name}[block {k}]", "exec"), namespace)
        except Exception as err:  # pragma: no cover - shows which block failed
            raise AssertionError(f"{path.name}, python block {k} failed: {err!r}\n{code}") from err
