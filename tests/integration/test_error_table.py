"""docs/api.md's table of errors against the daemon's one table
(server/errors.c): every (status, type) pair the daemon can answer with is
documented, and the documentation lists no other."""
import os
import re

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def code_rows():
    with open(os.path.join(ROOT, "server", "errors.c")) as f:
        text = f.read()
    table = text[text.index("table[] = {"):text.index("};")]
    return set(re.findall(r'\{\s*[A-Z_]+,\s*(\d{3}),\s*"([a-z_]+)"\}', table))


def doc_rows():
    with open(os.path.join(ROOT, "docs", "api.md")) as f:
        text = f.read()
    section = text[text.index("## Errors"):text.index("## Native endpoints")]
    return set(re.findall(r"^\| (\d{3}) \| `([a-z_]+)`", section, re.M))


def test_docs_list_the_table():
    code, docs = code_rows(), doc_rows()
    assert len(code) >= 13, code
    assert code == docs, f"only in errors.c: {sorted(code - docs)}; only in docs: {sorted(docs - code)}"
