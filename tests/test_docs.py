"""The documentation runs: README.md and docs/*.md.

* Every ```python block is executed in a fresh namespace in a temporary folder,
  unless an HTML comment ``<!-- not run -->`` stands on the line before its
  opening fence (an illustrative block: a dask cluster, a long solve).
* Every ``fipymodel ...`` command of a ```bash or ```sh block is parsed by the
  CLI's own argument parser (the subcommand exists, its options are valid),
  without running it; every ``python path/to/script.py`` names a file that
  exists in the repository.
* No page points outside the repository (``../shared``), and the pages carry
  no commit hashes or issue numbers.
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import matplotlib
import pytest

matplotlib.use("Agg")

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^```(\w*)\s*$")
NOT_RUN = "<!-- not run -->"


def blocks(page: Path):
    """(language, first line number, text, runnable) of each fenced block of a page."""
    lines = page.read_text(encoding="utf-8").splitlines()
    out, i = [], 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if m and m.group(1):
            lang, start = m.group(1), i + 1
            j = start
            while j < len(lines) and not lines[j].startswith("```"):
                j += 1
            previous = next((lines[k].strip() for k in range(i - 1, -1, -1) if lines[k].strip()), "")
            out.append((lang, start + 1, "\n".join(lines[start:j]) + "\n", previous != NOT_RUN))
            i = j + 1
        else:
            i += 1
    return out


def _cases(languages):
    for page in PAGES:
        for lang, line, text, runnable in blocks(page):
            if lang in languages:
                yield pytest.param(text, runnable, id=f"{page.relative_to(ROOT)}:{line}")


PYTHON = list(_cases({"python"}))
SHELL = list(_cases({"bash", "sh"}))


def test_the_pages_exist_and_have_code():
    names = {p.name for p in PAGES}
    assert {"README.md", "model.md", "user-guide.md", "numerics.md", "extending.md",
            "verification.md", "performance.md"} <= names
    assert len(PYTHON) >= 8 and len(SHELL) >= 4


@pytest.mark.parametrize("code, runnable", PYTHON)
def test_python_block_runs(code, runnable, tmp_path, monkeypatch):
    if not runnable:
        pytest.skip("marked <!-- not run -->")
    import matplotlib.pyplot as plt
    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": "__docs__"}
    try:
        exec(compile(code, "<docs block>", "exec"), namespace)
    finally:
        plt.close("all")


def _commands(code: str):
    """The shell commands of a block: comments dropped, continuation lines joined,
    chains split at && and ;."""
    joined = code.replace("\\\n", " ")
    for line in joined.splitlines():
        line = re.sub(r"(^|\s)#.*$", "", line).strip()
        for part in re.split(r"&&|;", line):
            part = part.strip()
            if part:
                yield part


@pytest.mark.parametrize("code, runnable", SHELL)
def test_shell_block_commands_are_valid(code, runnable):
    from fipymodel.cli_arguments import build_parser
    for command in _commands(code):
        words = shlex.split(command)
        while words and re.fullmatch(r"[A-Z_]+=\S*", words[0]):       # VAR=value prefixes
            words = words[1:]
        if not words:
            continue
        if words[0] == "fipymodel":
            try:
                build_parser().parse_args(words[1:])
            except SystemExit as stop:
                if stop.code == 0:                  # --help
                    continue
                pytest.fail(f"not a valid command line: {command!r} (exit {stop.code})")
        elif words[0] == "python" and len(words) > 1 and words[1].endswith(".py"):
            assert (ROOT / words[1]).is_file(), f"{command!r}: no file {words[1]}"
        elif words[:3] == ["python", "-m", "pytest"]:
            for w in words[3:]:
                if w.startswith("tests/"):
                    assert (ROOT / w.split("::")[0]).exists(), f"{command!r}: no {w}"


def _text_files():
    yield from PAGES
    for folder in ("fipymodel", "studies"):
        for path in (ROOT / folder).rglob("*"):
            if path.is_file() and path.suffix in {".py", ".md", ".toml", ".txt", ".json"}:
                yield path


def test_nothing_points_outside_the_repository():
    offenders = [str(p.relative_to(ROOT)) for p in _text_files()
                 if "../shared" in p.read_text(encoding="utf-8", errors="replace")]
    assert not offenders, f"'../shared' in {offenders}"


HASH = re.compile(r"\b[0-9a-f]{7,40}\b")          # also long digit runs: write 145,480
ISSUE = re.compile(r"\bissues?\s+#?\d+", re.IGNORECASE)


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_pages_carry_no_history(page):
    text = page.read_text(encoding="utf-8")
    assert "shared/MODEL" not in text and "MODEL" + ".md" not in text     # the outside spec
    assert not HASH.findall(text), f"commit hashes in {page.name}: {HASH.findall(text)}"
    assert not ISSUE.findall(text), f"issue numbers in {page.name}: {ISSUE.findall(text)}"


def test_readme_is_a_front_page():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 250
    first = blocks(ROOT / "README.md")[0]
    assert first[0] == "bash"
    assert first[2].splitlines()[0].startswith("pip install -e '.[test]' && fipymodel run")
    assert first[2].splitlines()[1].startswith("python -m pytest ")
    for target in re.findall(r"\]\((docs/[^)#]+)\)", text):
        assert (ROOT / target).is_file(), target


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(page):
    text = page.read_text(encoding="utf-8")
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if target.startswith(("http://", "https://", "mailto:", "#")):
            continue
        path = (page.parent / target.split("#")[0]).resolve()
        assert path.exists(), f"{page.name}: broken link {target}"
