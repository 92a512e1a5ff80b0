"""Random mutations of every shipped scenario file either load (and a few run two steps) or
fail with a cnmpc error, never with another exception.

Each mutation changes one thing in the file's text: a number becomes a string, negative, zero,
huge, tiny, nan or inf; a line is dropped or duplicated; a key is renamed; an array loses its
last entry. The mutants are seeded, so a failure is reproducible from its test id.
"""

from __future__ import annotations

import random
import re
from collections.abc import Callable

import pytest

from cnmpc.errors import CnmpcError
from cnmpc.experiment import run_scenario
from cnmpc.scenarios.files import builtin_dir, builtin_names, builtin_path, loads_scenario

MUTANTS_PER_FILE = 60
#: Mutants that load and are then run for two closed-loop steps (a Controller build each).
RUNS_PER_FILE = 1
SEED = 15

_STRING = re.compile(r'"(?:[^"\\\n]|\\.)*"')
_NUMBER = re.compile(r"(?<![\w.\-+])[-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?(?![\w.])")
_KEY = re.compile(r"^(\s*)([A-Za-z_][\w-]*)(\s*=)")
_ARRAY = re.compile(r",\s*([^,\[\]{}]+)\]")
NUMBERS = ('"x"', "-1", "0", "-0.0", "1e308", "-1e308", "1e-308", "nan", "inf", "-inf", "1e6")


def _code(line: str) -> str:
    """The line without its comment (a ``#`` inside a string is kept)."""
    masked = _STRING.sub(lambda m: "_" * len(m.group()), line)
    cut = masked.find("#")
    return line if cut < 0 else line[:cut]


def _number_spans(line: str) -> list[tuple[int, int]]:
    code = _code(line)
    strings = [m.span() for m in _STRING.finditer(code)]
    return [
        m.span() for m in _NUMBER.finditer(code) if not any(a <= m.start() < b for a, b in strings)
    ]


def _replace_number(lines: list[str], rng: random.Random) -> str | None:
    spots = [(i, s) for i, ln in enumerate(lines) for s in _number_spans(ln)]
    if not spots:
        return None
    i, (a, b) = rng.choice(spots)
    lines[i] = lines[i][:a] + rng.choice(NUMBERS) + lines[i][b:]
    return f"number on line {i + 1}"


def _drop_line(lines: list[str], rng: random.Random) -> str | None:
    i = rng.choice([k for k, ln in enumerate(lines) if _code(ln).strip()])
    del lines[i]
    return f"drop line {i + 1}"


def _duplicate_line(lines: list[str], rng: random.Random) -> str | None:
    i = rng.choice([k for k, ln in enumerate(lines) if _code(ln).strip()])
    lines.insert(i, lines[i])
    return f"duplicate line {i + 1}"


def _rename_key(lines: list[str], rng: random.Random) -> str | None:
    keys = [k for k, ln in enumerate(lines) if _KEY.match(_code(ln))]
    if not keys:
        return None
    i = rng.choice(keys)
    lines[i] = _KEY.sub(lambda m: f"{m.group(1)}{m.group(2)}x{m.group(3)}", lines[i], count=1)
    return f"rename key on line {i + 1}"


def _shorten_array(lines: list[str], rng: random.Random) -> str | None:
    spots = [(i, m.span()) for i, ln in enumerate(lines) for m in _ARRAY.finditer(_code(ln))]
    if not spots:
        return None
    i, (a, b) = rng.choice(spots)
    lines[i] = lines[i][:a] + "]" + lines[i][b:]
    return f"shorten array on line {i + 1}"


MUTATIONS: tuple[Callable[[list[str], random.Random], str | None], ...] = (
    _replace_number,
    _replace_number,
    _replace_number,
    _drop_line,
    _duplicate_line,
    _rename_key,
    _shorten_array,
)


def _mutants(name: str) -> list[tuple[str, str]]:
    """``MUTANTS_PER_FILE`` (description, text) pairs for one shipped file."""
    rng = random.Random(f"{SEED}:{name}")
    text = builtin_path(name).read_text(encoding="utf-8")
    out = []
    while len(out) < MUTANTS_PER_FILE:
        lines = text.splitlines()
        what = rng.choice(MUTATIONS)(lines, rng)
        if what is not None:
            out.append((what, "\n".join(lines) + "\n"))
    return out


def test_mutations_change_the_file() -> None:
    """The mutator finds numbers, keys and arrays in every file (else the test proves little)."""
    for name in builtin_names():
        text = builtin_path(name).read_text(encoding="utf-8")
        changed = [m for _, m in _mutants(name) if m != text]
        assert len(changed) >= MUTANTS_PER_FILE * 0.9, name
    assert _number_spans('a = [1.5, -2, 3e4]  # 7 "8"') == [(5, 8), (10, 12), (14, 17)]
    assert _number_spans('name = "link7 0.5"') == []


@pytest.mark.parametrize("name", builtin_names())
def test_mutated_files_load_or_fail_with_a_cnmpc_error(name: str) -> None:
    runs = 0
    outcomes = {"loaded": 0, "rejected": 0}
    for what, text in _mutants(name):
        try:
            loaded = loads_scenario(text, source=f"{name}.toml", base_dir=builtin_dir())
            scenario = loaded.scenario()
        except CnmpcError:
            outcomes["rejected"] += 1
            continue
        except Exception as exc:
            pytest.fail(f"{name}, mutation {what!r}: {type(exc).__name__}: {exc}")
        outcomes["loaded"] += 1
        if runs < RUNS_PER_FILE:
            runs += 1
            try:
                result = run_scenario(scenario, steps=2)
            except CnmpcError:
                continue
            except Exception as exc:
                pytest.fail(f"{name}, mutation {what!r}, 2 steps: {type(exc).__name__}: {exc}")
            assert len(result.log.t) == 2
    assert outcomes["rejected"] > 0 and outcomes["loaded"] > 0, outcomes
