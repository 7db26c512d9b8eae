"""Settings defined once: a dataclass field carries its description, its command-line flag and its
range, and the command lines (`c4il train`, `c4il experiment`) and the learner node's ROS
parameters are derived from it, so that none of them restates a default, a description or a bound.

    total_timesteps: int = setting(300_000, "--timesteps", above=0, doc="Training budget in steps.")

ROS-free and light (no torch, no SB3): command lines import it before checking their arguments.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any

from c4il_learner.errors import ConfigError


@dataclass(frozen=True)
class Setting:
    """What a dataclass field says about itself besides its type and default.

    :param doc: the description (``--help`` text and the ROS parameter's description).
    :param flag: its command-line flag, e.g. ``--lr`` (None: no flag).
    :param parse: command-line text -> value (None: the type of the default).
    :param low: inclusive lower bound; ``above``: exclusive lower bound; ``high``: inclusive upper
        bound (None: unbounded). `check_ranges` enforces them; ROS parameters declare them.
    """

    doc: str
    flag: str | None = None
    parse: Callable[[str], Any] | None = None
    low: float | None = None
    above: float | None = None
    high: float | None = None

    @property
    def bounded(self) -> bool:
        return self.low is not None or self.above is not None or self.high is not None

    def bounds_text(self) -> str:
        """The range in words: ``> 0``, ``>= 0``, ``in (0, 1]``."""
        lower = self.low if self.low is not None else self.above
        if self.high is None:
            return f"{'>=' if self.low is not None else '>'} {_num(lower)}"
        opening = "[" if self.low is not None else "("
        return f"in {opening}{_num(lower)}, {_num(self.high)}]" if lower is not None else f"<= {self.high}"

    def closed_range(self, integer: bool) -> tuple[float, float]:
        """The range as inclusive bounds, as ROS parameter ranges are: an exclusive integer bound a
        becomes a + 1, an exclusive float bound stays (`check_ranges` rejects the bound itself);
        unbounded ends are the int64 limits or infinities."""
        lowest, highest = (-(2**63), 2**63 - 1) if integer else (-math.inf, math.inf)
        low = self.low
        if low is None and self.above is not None:
            low = self.above + 1 if integer else self.above
        return (lowest if low is None else low, highest if self.high is None else self.high)

    def holds(self, value: float) -> bool:
        return (
            (self.low is None or value >= self.low)
            and (self.above is None or value > self.above)
            and (self.high is None or value <= self.high)
        )


def _num(x: float | None) -> str:
    # Integral bounds print as integers (``> 0``, not ``> 0.0``).
    return str(int(x)) if x is not None and float(x).is_integer() else str(x)


def setting(
    default: Any = dataclasses.MISSING,
    flag: str | None = None,
    *,
    doc: str,
    factory: Callable[[], Any] | None = None,
    parse: Callable[[str], Any] | None = None,
    low: float | None = None,
    above: float | None = None,
    high: float | None = None,
) -> Any:
    """A dataclass field with its `Setting` (``factory`` for mutable defaults)."""
    meta = {"setting": Setting(" ".join(doc.split()), flag, parse, low, above, high)}
    if factory is not None:
        return dataclasses.field(default_factory=factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def settings_of(cls: type) -> Iterator[tuple[dataclasses.Field[Any], Setting]]:
    """Each field of the dataclass ``cls`` that is a `setting`, in declaration order."""
    for f in dataclasses.fields(cls):
        if "setting" in f.metadata:
            yield f, f.metadata["setting"]


def default_of(f: dataclasses.Field[Any]) -> Any:
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return f.default


def check_ranges(obj: Any) -> None:
    """Raise `ConfigError` for the first setting of ``obj`` outside its range (None is unset)."""
    for f, s in settings_of(type(obj)):
        value = getattr(obj, f.name)
        if not s.bounded or value is None:
            continue
        if (isinstance(value, float) and not math.isfinite(value)) or not s.holds(value):
            raise ConfigError(f"{f.name} must be {s.bounds_text()}; got {value}")


# Parsers of command-line text, for `Setting.parse`.


def names(text: str) -> tuple[str, ...]:
    """'a, b,c' -> ('a', 'b', 'c')."""
    return tuple(n.strip() for n in text.split(",") if n.strip())


def int_list(text: str) -> tuple[int, ...]:
    """'128,128' -> (128, 128)."""
    try:
        return tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated integers like 128,128; got {text!r}"
        ) from None


def json_object(text: str) -> dict[str, Any]:
    try:
        value = json.loads(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected a JSON object, got {text!r} ({exc})") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"expected a JSON object of matching parameters, got {text!r}")
    return value


def _parser_of(f: dataclasses.Field[Any], s: Setting) -> Callable[[str], Any]:
    if s.parse is not None:
        return s.parse
    default = default_of(f)
    if isinstance(default, bool):
        raise TypeError(f"{f.name}: a bool setting needs parse= (flags of bools are switches)")
    return type(default) if default is not None else str


def add_flags(
    parser: argparse.ArgumentParser,
    cls: type,
    only: Iterable[str] | None = None,
    defaults: dict[str, Any] | None = None,
) -> None:
    """Add the flag of each setting of ``cls`` that has one (or of those named in ``only``).

    Every flag's default is None, so that `flag_values` returns only what a user gave and the flags
    override a ``--config`` file and the dataclass' defaults. The help names the default: the
    field's, or ``defaults[name]`` where a command sets its own (an experiment's budget).
    """
    wanted = set(only) if only is not None else None
    for f, s in settings_of(cls):
        if s.flag is None or (wanted is not None and f.name not in wanted):
            continue
        shown = (defaults or {}).get(f.name, default_of(f))
        shown = ",".join(map(str, shown)) if isinstance(shown, tuple | list) else shown
        text = s.doc + ("" if shown is None else f" (default: {shown})")
        if isinstance(default_of(f), bool):
            # A bool defaulting to True gets a --no-x switch, one defaulting to False an --x switch.
            store = "store_false" if default_of(f) else "store_true"
            parser.add_argument(s.flag, dest=f.name, action=store, default=None, help=text)
        else:
            parser.add_argument(s.flag, dest=f.name, type=_parser_of(f, s), default=None, help=text)


def flag_values(args: argparse.Namespace, cls: type) -> dict[str, Any]:
    """The settings of ``cls`` that were given as flags (those added by `add_flags`)."""
    return {
        f.name: getattr(args, f.name)
        for f, s in settings_of(cls)
        if s.flag is not None and getattr(args, f.name, None) is not None
    }
