"""argparse types that check a flag's value and name the flag and the bound in their message."""

from __future__ import annotations

import argparse

MAX_TIMEOUT_S = 86400.0  # a day: the longest --timeout or --path-budget taken

MAX_COUNT = 10**7  # the largest count any flag takes (episodes, epochs, checks): past it, a typo


def int_at_least(name: str, minimum: int, maximum: int = MAX_COUNT):
    """argparse type: an integer in [``minimum``, ``maximum``], with an error naming the flag and the bound."""

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {text[:40]!r}") from None
        if v < minimum:
            what = "non-negative" if minimum == 0 else f"at least {minimum}"
            raise argparse.ArgumentTypeError(f"{name} must be {what}, got {v}")
        if v > maximum:
            raise argparse.ArgumentTypeError(f"{name} must be at most {maximum}, got {v}")
        return v

    return parse


def positive(name: str, maximum: int = MAX_COUNT):
    return int_at_least(name, 1, maximum)


def nonneg(name: str, maximum: int = 2**31 - 1):
    return int_at_least(name, 0, maximum)


def real(name: str, lo: float | None = None, hi: float | None = None, lo_open: bool = False, hi_open: bool = False):
    """argparse type: a finite float within the bounds (NaN and infinities refused), the bound in the message."""
    from tamp.inputs import InputError, finite_number

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text[:40]!r}") from None
        try:
            return finite_number(value, name, lo, hi, lo_open=lo_open, hi_open=hi_open)
        except InputError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    return parse


def domain_checkpoint(text: str) -> tuple[str, str]:
    """argparse type of ``--checkpoint DOMAIN=PATH``: a domain's checkpoint other than its shipped ``erdt-DOMAIN``."""
    domain, eq, path = text.partition("=")
    if not eq or domain not in ("table", "shelf") or not path:
        raise argparse.ArgumentTypeError(f"{text!r}: expected table=PATH or shelf=PATH")
    return domain, path
