"""The command-line convention of every tool: ``a..b`` ranges, ``key=value`` arguments, and one
place where a user error (an :class:`MPOError`) becomes one line on stderr and exit code 2."""

from __future__ import annotations

import contextlib
import logging
import re
import sys

from .errors import ConfigError, MPOError

_RANGE = re.compile(r"^(-?\d+)\.\.(-?\d+)$")
_KEY_RANGE = re.compile(r"^([A-Za-z_][\w.@/+~-]*)=(-?\d+\.\.-?\d+)$")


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


def parse_key_values(argv: list[str], required: tuple[str, ...], optional: dict, usage: str) -> dict:
    """``key=value`` arguments, as the Hydra entry point takes them (``--key value`` too)."""
    if any(a in ("-h", "--help") for a in argv):
        print(usage)
        sys.exit(0)
    args, rest = dict(optional), list(argv)
    while rest:
        a = rest.pop(0)
        if a.startswith("--") and "=" not in a and rest:
            a = f"{a[2:]}={rest.pop(0)}"
        key, sep, value = a.removeprefix("--").partition("=")
        if not sep or key not in (*required, *optional):
            raise ConfigError(f"unexpected argument {a!r}\n{usage}")
        args[key] = value
    missing = [k for k in required if not args.get(k)]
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
