"""How the leaderboard's tools write names and estimates: escaped for a Markdown cell or a
terminal, an estimate with its interval, a metric with its direction."""

from __future__ import annotations

_MARKDOWN_SPECIAL = set("\\`*[]|<>&")


def markdown_text(text) -> str:
    """``text`` safe in a Markdown table cell: the marks that end a cell (``|``) or make HTML, a
    link, code or emphasis (``< > & [ ] ` * \\``) backslash-escaped, control characters
    (newlines, ESC, ...) written as ``\\xNN``."""
    out = []
    for c in str(text):
        if c in _MARKDOWN_SPECIAL:
            out.append("\\" + c)
        elif not c.isprintable():
            out.append(f"\\x{ord(c):02x}" if ord(c) < 256 else f"\\u{ord(c):04x}")
        else:
            out.append(c)
    return "".join(out)


def terminal_text(text) -> str:
    """``text`` safe to print on a terminal: control characters (ESC sequences, carriage
    returns, newlines) written as ``\\xNN`` or ``\\uNNNN``."""
    return "".join(
        c if c.isprintable() else (f"\\x{ord(c):02x}" if ord(c) < 256 else f"\\u{ord(c):04x}")
        for c in str(text)
    )


def estimate_text(iqm, low, high) -> str:
    """An estimate with its interval at 3 significant digits, ``"0.104 [0.0625, 0.146]"``
    (``"-"`` for none): how the tools print a row's IQM and its 95% interval."""
    if iqm is None:
        return "-"
    return f"{iqm:.3g} [{low:.3g}, {high:.3g}]"


def direction_text(row: dict) -> str:
    """``"captures_per_1000_steps: higher is better (captures / 1000 steps)"``: a row's metric,
    its direction and its unit (from the env's record, ``marl_sampling.registry.Metric``)."""
    way = "higher" if row["higher_is_better"] else "lower"
    unit = f" ({row['unit']})" if row.get("unit") else ""
    return f"{row['metric']}: {way} is better{unit}"
