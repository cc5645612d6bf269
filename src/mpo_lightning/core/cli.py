"""The command-line convention of every tool: ``key=value`` arguments (:func:`parse_options`),
``a..b`` ranges, training overrides after ``--``, and one
place where a user error (an :class:`MPOError`) becomes one line on stderr and exit code 2."""

from __future__ import annotations

import contextlib
import json
import logging
import re
import sys
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

from .errors import ConfigError, MPOError

_RANGE = re.compile(r"^(-?\d+)\.\.(-?\d+)$")
_KEY_RANGE = re.compile(r"^([A-Za-z_][\w.@/+~-]*)=(-?\d+\.\.-?\d+)$")
_KEY = re.compile(r"^[A-Za-z_][\w-]*$")
_BOOL_WORDS = ("true", "false", "1", "0", "yes", "no")


_PLAIN_VALUE = re.compile(r"[\w\-+./:~@]+")  # what Hydra's override grammar reads as it is


def override(key: str, value: Any) -> str:
    """``key=value`` as a Hydra override, the value quoted where the grammar would read it
    otherwise: a folder named ``seed=0`` or with a space or a comma in it."""
    text = str(value)
    if _PLAIN_VALUE.fullmatch(text):
        return f"{key}={text}"
    return f"{key}='" + text.replace("'", "\\'") + "'"


def parse_range(text: str, key: str = "folds") -> list[int]:
    """``"0..9"`` -> [0, ..., 9] (inclusive); ``"3"`` -> [3]; ``"1,4"`` -> [1, 4]."""
    out = []
    for part in str(text).split(","):
        m = _RANGE.match(part.strip())
        try:
            out += list(range(int(m[1]), int(m[2]) + 1)) if m else [int(part)]
        except ValueError:
            raise ConfigError(f"{key}={text!r}: expected a number, a,b,... or a..b") from None
    return out


def expand_ranges(argv: list[str]) -> list[str]:
    """``key=a..b`` -> ``key=range(a,b+1)`` (inclusive), which Hydra's grammar understands."""
    out = []
    for arg in argv:
        m = _KEY_RANGE.match(arg)
        if m:
            values = parse_range(m[2], m[1])
            arg = f"{m[1]}=range({values[0]},{values[-1] + 1})"
        out.append(arg)
    return out


_KIND_NAMES = {int: "an integer", float: "a number", json.loads: "JSON"}
REQUIRED = object()  # an Option without a default must be given


@dataclass(frozen=True)
class Option:
    """One argument of a command. ``kind``: str, int, float, Path, bool (``true``/``false``; a
    bare ``--flag`` is true) or list (comma-separated; ``--key a b`` too). ``positional``: given
    as a bare word, in order (``nargs`` "?" for optional, "+" for the rest)."""

    name: str
    default: Any = REQUIRED
    help: str = ""
    kind: Any = str
    choices: tuple = ()
    positional: bool = False
    nargs: str = ""

    def convert(self, value: Any) -> Any:
        if self.kind is bool:
            return truthy(value, self.name)
        if self.kind is list:
            items = value if isinstance(value, list) else [v for v in str(value).split(",") if v]
            for item in items:
                self._check_choice(item)
            return items
        try:
            out = self.kind(value)
        except (TypeError, ValueError):
            expected = _KIND_NAMES.get(self.kind, "a valid value")
            raise ConfigError(f"{self.name}={value!r}: expected {expected}") from None
        self._check_choice(out)
        return out

    def _check_choice(self, value: Any) -> None:
        if self.choices and value not in self.choices:
            raise ConfigError(f"{self.name}={value!r}: one of {', '.join(map(str, self.choices))}")


def usage(prog: str, doc: str, options: list[Option]) -> str:
    """The help text: the command's docstring, then every option with its default."""
    lines = [f"usage: python -m mpo_lightning.{prog} " + " ".join(
        (f"[{o.name}]" if o.nargs == "?" else f"{o.name}..." if o.nargs == "+" else o.name)
        if o.positional else (f"{o.name}=<{o.name}>" if o.default is REQUIRED else f"[{o.name}=...]")
        for o in options), "", (doc or "").strip(), ""]
    for o in options:
        default = "" if o.default in (REQUIRED, None, "", []) else f" (default: {o.default})"
        choices = f" [{' | '.join(map(str, o.choices))}]" if o.choices else ""
        lines.append(f"  {o.name:18s} {o.help}{choices}{default}".rstrip())
    return "\n".join(lines)


def parse_options(argv: list[str], options: list[Option], prog: str, doc: str = "") -> SimpleNamespace:
    """Every command's one grammar: ``key=value`` (``--key value``, ``--key=value`` and
    ``--key-name`` spell the same), bare words for the positional operands, a bare ``--flag``
    for a true boolean, ``-h``/``--help`` for the usage. Returns the converted values by name."""
    text = usage(prog, doc, options)
    if any(a in ("-h", "--help") for a in argv):
        print(text)
        sys.exit(0)
    by_name = {o.name: o for o in options if not o.positional}
    positional = [o for o in options if o.positional]
    given: dict[str, Any] = {}
    words: list[str] = []
    rest = list(argv)
    while rest:
        a = rest.pop(0)
        if a.startswith("--"):
            key, sep, value = a[2:].partition("=")
            option = by_name.get(key.replace("-", "_"))
            if option is None:
                raise ConfigError(f"unexpected argument {a!r}\n{text}")
            if not sep:
                if option.kind is bool and (not rest or rest[0].lower() not in _BOOL_WORDS):
                    value = "true"
                elif option.kind is list:
                    value = []
                    while rest and "=" not in rest[0] and not rest[0].startswith("-"):
                        value.append(rest.pop(0))
                elif rest:
                    value = rest.pop(0)
                else:
                    raise ConfigError(f"{a} needs a value\n{text}")
            given[option.name] = value
        elif _KEY.match(a.partition("=")[0]) and "=" in a:  # a key, not a path with "=" in it
            key = a.partition("=")[0].replace("-", "_")
            if key not in by_name:
                raise ConfigError(f"unexpected argument {a!r}\n{text}")
            given[key] = a.partition("=")[2]
        else:
            words.append(a)
    out = {}
    for o in positional:
        if o.nargs == "+":
            if not words and o.default is REQUIRED:
                raise ConfigError(f"{o.name} is required\n{text}")
            out[o.name], words = [o.convert(w) for w in words], []
        elif words:
            out[o.name] = o.convert(words.pop(0))
        elif o.default is REQUIRED:
            raise ConfigError(f"{o.name} is required\n{text}")
        else:
            out[o.name] = o.default
    if words:
        raise ConfigError(f"unexpected argument {words[0]!r}\n{text}")
    for name, o in by_name.items():
        if name in given:
            out[name] = o.convert(given[name])
        elif o.default is REQUIRED:
            raise ConfigError(f"{name}= is required\n{text}")
        else:
            out[name] = o.default
    return SimpleNamespace(**out)


def split_overrides(argv: list[str]) -> tuple[list[str], list[str]]:
    """A command's own arguments, and the training overrides after ``--`` (Hydra's grammar)."""
    if "--" not in argv:
        return list(argv), []
    i = argv.index("--")
    return list(argv[:i]), list(argv[i + 1:])


def parse_key_values(argv: list[str], required: tuple[str, ...], optional: dict, usage: str) -> dict:
    """:func:`parse_options` with every value a string, for the commands whose usage is their
    docstring."""
    options = [Option(k) for k in required] + [Option(k, v) for k, v in optional.items()]
    if any(a in ("-h", "--help") for a in argv):
        print(usage)
        sys.exit(0)
    try:
        args = vars(parse_options(argv, options, "", usage))
    except ConfigError as exc:  # the command's own usage, not the generated one
        raise ConfigError(f"{str(exc).split(chr(10))[0]}\n{usage}") from None
    missing = [k for k in required if not args[k]]
    if missing:
        raise ConfigError(f"{missing[0]}= is required\n{usage}")
    return args


def truthy(value: str | bool, key: str) -> bool:
    """``true`` / ``false`` (and 1 / 0, yes / no) of a ``key=value`` argument."""
    if isinstance(value, bool):
        return value
    v = str(value).strip().lower()
    if v in ("true", "1", "yes"):
        return True
    if v in ("false", "0", "no", ""):
        return False
    raise ConfigError(f"{key}={value!r}: true or false")


@contextlib.contextmanager
def user_errors(log: logging.Logger | None = None):
    """An :class:`MPOError` inside ends the process with its one line and exit code 2."""
    try:
        yield
    except MPOError as exc:
        if log is not None:
            log.error("%s", exc)
        else:
            print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)


def run_tool(fn, argv: list[str] | None = None) -> None:
    """``fn(argv)`` with user errors as exit code 2; its integer result as the exit code."""
    with user_errors():
        code = fn(sys.argv[1:] if argv is None else argv)
    sys.exit(code if isinstance(code, int) else 0)
