"""The docs are executed: every fenced block of README.md and docs/*.md is regenerated,
run, or marked not-run and counted here (docs/regen.py has the mechanism and the
normalisation; CONTRIBUTING.md, "The docs", the rules).

- regenerated blocks (cog markers): ``python docs/regen.py --check`` per doc, in this
  process — the doc must be what the code prints now;
- executed blocks (Sybil): ```cosmos (``cosmos check``, then ``cosmos run``; ```cosmos
  check-only`` is checked only), ```toml sweep / robot / scene (loaded by the loader the doc
  documents), ```python (run), ```sh (each `cosmos ...` line run, exit 0; a `cosmos sweep`
  runs sampled: ``--sample random:2``);
- a block after ``<!-- skip: next "REASON" -->`` is not run; ``NOT_RUN`` counts them per
  doc, so a new one is a deliberate edit here.
"""

from __future__ import annotations

import re
import shlex
import unittest
from pathlib import Path
from typing import Any

import pytest
from sybil import Example, Sybil
from sybil.parsers.markdown import CodeBlockParser, PythonCodeBlockParser, SkipParser

from docs import regen

ROOT = regen.ROOT
DOCS = [p.relative_to(ROOT).as_posix() for p in regen.DOCS]
GENERATED = [d for d in DOCS if "[[[cog" in (ROOT / d).read_text()]

NOT_RUN: dict[str, int] = {
    "README.md": 1,
    "docs/decoder.md": 1,
    "docs/hardware.md": 1,
    "docs/repl.md": 1,
    "docs/scenes.md": 1,
    "docs/sweep.md": 1,
}
"""Blocks marked ``<!-- skip: next "REASON" -->``, per doc (the reasons are in the docs)."""


# --- the evaluators ------------------------------------------------------------------


def _workdir(example: Example) -> Path:
    return regen.workdir(str(example.path))


def _cli(argv: list[str], directory: Path, stdin: str = "") -> str:
    with regen.chdir(directory):
        rc, out = regen.run_cli(argv, stdin)
    assert rc == 0, f"cosmos {shlex.join(argv)} exited {rc}:\n{out}"
    return out


def _source(example: Example) -> str:
    return str(example.parsed)


class CosmosParser(CodeBlockParser):
    """```cosmos: checked by `cosmos check`, then run (``check-only``: checked only)."""

    language = "cosmos"

    def __call__(self, document: Any) -> Any:
        for region in self.lexers(document):
            info = str(region.lexemes["arguments"]).split()
            if info and info[0] == self.language:
                region.parsed = region.lexemes["source"]
                check_only = info[1:] == ["check-only"]
                region.evaluator = self.evaluate_check if check_only else self.evaluate_run
                yield region

    def evaluate_check(self, example: Example) -> None:
        d = _workdir(example)
        path = d / f"block{example.line}.cos"
        path.write_text(_source(example))
        _cli(["check", path.name], d)

    def evaluate_run(self, example: Example) -> None:
        self.evaluate_check(example)
        _cli(["run", "-q", f"block{example.line}.cos"], _workdir(example))


class TomlParser(CodeBlockParser):
    """```toml KIND: a sweep file (KIND `sweep`: `cosmos sweep`'s own reading, every axis
    checked against its script), an arm's descriptor (`robot`) or a scene file (`scene`)."""

    language = "toml"

    def __call__(self, document: Any) -> Any:
        for region in self.lexers(document):
            info = str(region.lexemes["arguments"]).split()
            if info and info[0] == self.language:
                region.parsed = (info[1:2] or [""])[0], region.lexemes["source"]
                region.evaluator = self.evaluate
                yield region

    def evaluate(self, example: Example) -> None:
        kind, source = example.parsed
        d = _workdir(example) / f"toml{example.line}"
        d.mkdir(exist_ok=True)
        for cos in (ROOT / "examples").glob("*.cos"):  # a sweep file's script is beside it
            if not (d / cos.name).exists():
                (d / cos.name).symlink_to(cos)
        path = d / f"block.{kind}.toml"
        path.write_text(str(source))
        if kind == "sweep":
            import argparse

            from cosmos_lang.studies.sweep.cli import add_arguments, spec_from_args

            parser = argparse.ArgumentParser(prog="cosmos sweep")
            add_arguments(parser)
            spec, _conf = spec_from_args(parser.parse_args([str(path)]))
            assert spec.axes, "a sweep file with no axis"
        elif kind == "robot":
            from runtime.robots import descriptor

            descriptor.load(str(path))
        elif kind == "scene":
            from runtime.scenes import file

            file.load(str(path))
        else:
            raise AssertionError(f"```toml {kind}: say which loader (sweep, robot, scene)")


class ShellParser(CodeBlockParser):
    """```sh: each `cosmos ...` line (with its `\\` continuations) runs and exits 0."""

    language = "sh"

    def evaluate(self, example: Example) -> None:
        commands = _source(example).replace("\\\n", " ").splitlines()
        d = _workdir(example)
        ran = 0
        for command in commands:
            words = shlex.split(command, comments=True)
            if not words:
                continue
            assert words[0] == "cosmos", (
                f"```sh runs cosmos commands only; mark this block not-run: {command}")
            argv = words[1:]
            if argv[0] == "sweep":
                argv += ["--sample", "random:2", "--workers", "0", "--out", f"sweep{ran}",
                         "--fresh", "-q"]
            _cli(argv, d, stdin="")
            ran += 1
        assert ran, "an ```sh block with no command"


SYBIL = Sybil(
    parsers=[SkipParser(), PythonCodeBlockParser(), CosmosParser(), TomlParser(), ShellParser()],
    path=str(ROOT),
)


# --- the tests ---------------------------------------------------------------------


@pytest.mark.parametrize("doc", DOCS)
def test_executed_blocks_run(doc: str) -> None:
    """Every executed block of the doc runs as written (in one working directory per doc,
    with `examples` linked)."""
    document = SYBIL.parse(ROOT / doc)
    skipped = 0
    with regen.chdir(regen.workdir(str(ROOT / doc))):
        for example in document.examples():
            try:
                example.evaluate()
            except unittest.SkipTest:  # Sybil's `skip: next "REASON"`
                skipped += 1
            except Exception as e:
                raise AssertionError(f"{doc}:{example.line}: {e}") from e
    assert skipped == NOT_RUN.get(doc, 0), (
        f"{doc}: {skipped} blocks marked not-run, NOT_RUN says {NOT_RUN.get(doc, 0)}")


@pytest.mark.parametrize("doc", GENERATED)
def test_generated_blocks_are_current(doc: str) -> None:
    """The doc's generated blocks are what `python docs/regen.py` prints now."""
    text = (ROOT / doc).read_text()
    new = regen.process(ROOT / doc)
    if new != text:
        import difflib

        diff = "\n".join(difflib.unified_diff(text.splitlines(), new.splitlines(),
                                              f"{doc} (the doc)", f"{doc} (now)", lineterm=""))
        raise AssertionError(f"{doc} is stale: run `python docs/regen.py {doc}`\n{diff}")


def test_every_block_is_accounted_for() -> None:
    """Every block is regenerated, executed, marked not-run or plain text; an indented
    block that holds a command is refused (fence it, with its language)."""
    problems = []
    for doc in DOCS:
        for line, lang, kind in regen.classify((ROOT / doc).read_text()):
            if kind == "unclassified":
                problems.append(f"{doc}:{line}: a block ```{lang} that nothing runs")
        for n, text in enumerate((ROOT / doc).read_text().splitlines(), 1):
            if "skip:" in text and not re.search(r'<!-- skip: next "[^"]+" -->', text):
                problems.append(f'{doc}:{n}: a skip without its reason: <!-- skip: next "WHY" -->')
    assert not problems, "\n".join(problems)
    marked = {doc: regen.counts(ROOT / doc).get("not run", 0) for doc in DOCS}
    assert {d: n for d, n in marked.items() if n} == NOT_RUN
