"""The code cites the model by the numbered sections of docs/model.md, which exist."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_cited_section_of_docs_model_exists():
    headings = (ROOT / "docs" / "model.md").read_text(encoding="utf-8")
    sections = {int(n) for n in re.findall(r"^## (\d+)\. ", headings, flags=re.M)}
    assert sections == set(range(1, max(sections) + 1))  # numbered 1..n, none missing
    cited = {}
    for path in sorted((ROOT / "woven_nlp").rglob("*")):
        if path.suffix not in (".py", ".toml"):
            continue
        text = path.read_text(encoding="utf-8")
        # a citation names the file in the repository, never a copy outside it
        assert "MODEL.md" not in text, path
        for group in re.findall(r"docs/model\.md,? ((?:§\d+(?:, |–| and )?)+)", text):
            for n in re.findall(r"§(\d+)", group):
                cited.setdefault(int(n), []).append(path.name)
    assert cited, "no citation found: the pattern no longer matches the code's"
    missing = {n: files for n, files in cited.items() if n not in sections}
    assert not missing, missing
