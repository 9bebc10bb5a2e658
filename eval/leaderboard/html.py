"""The static HTML board: ``index.html`` in the board's folder, opened from disk (no server).

``write_index(board, out)`` writes one self-contained page (no external scripts, styles or
fonts) holding the board's JSON (``leaderboard.json``'s header and rows) in a
``<script type="application/json">`` element and a small script that draws, per scenario, a
table of the primary metric's rows (policy, metric, IQM, the 95% interval drawn to a common
scale per table, mean, normalised score with its note, episodes, failures, privileged, a link to
the per-episode result file where the board has public ones), sortable by clicking a column's
header (again to reverse); below each table the scenario's plots; above them the provenance
(suite, commit, hardware, versions, reference commits) and the skipped pairs. Every value is set
as text (``textContent``), never parsed as HTML: a policy name is a submitter's string.
Policies are shown by their short label (``eval.leaderboard.policies.policy_label``; the full SPEC
as the cell's tooltip), and each table is headed by its metric's direction and unit (the env
record's ``Metric``).

Without JavaScript the page still reads: the same tables, with the same numbers, are written
into the page as static HTML (``static_tables``, every value escaped), and the script replaces
them with the sortable ones. ``tests/eval/test_board_html.py`` loads the page in headless Chromium,
with and without JavaScript.
"""

from __future__ import annotations

import html
import pathlib
import re

from eval.leaderboard.text import direction_text
from eval.provenance import dumps

PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>Leaderboard: __TITLE__</title>
<link rel="icon" href="data:,">
<style>
body { font-family: sans-serif; margin: 1.5em; color: #222; }
table.board { border-collapse: collapse; margin: 0.5em 0 1em; }
table.board th, table.board td { border: 1px solid #ccc; padding: 0.2em 0.5em; }
table.board th { background: #eee; cursor: pointer; user-select: none; }
table.board th[aria-sort=ascending]::after { content: " \\25B2"; }
table.board th[aria-sort=descending]::after { content: " \\25BC"; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
svg.ci line { stroke: #1f77b4; stroke-width: 2; }
svg.ci circle { fill: #1f77b4; }
img.plot { max-width: 45%; margin-right: 1em; }
.note { color: #666; font-size: 0.85em; }
</style>
</head>
<body>
<h1>Leaderboard: suite <code id="suite"></code></h1>
<div id="provenance"></div>
<div id="scenarios">__STATIC__</div>
<div id="skipped"></div>
<script type="application/json" id="board-data">__DATA__</script>
<script>
"use strict";
const board = JSON.parse(document.getElementById("board-data").textContent);
const header = board.header;
const COLUMNS = [
  ["policy", "policy", "text"], ["metric", "metric", "text"], ["iqm", "IQM", "num"],
  ["ci", "95% CI", "num"], ["mean", "mean", "num"], ["normalised", "normalised", "num"],
  ["episodes", "episodes", "num"], ["failures", "failed", "num"],
  ["privileged", "privileged", "text"], ["runs_file", "results", "text"],
];
function el(tag, text, attrs) {
  const node = document.createElement(tag);
  if (text !== undefined && text !== null) node.textContent = String(text);
  for (const [k, v] of Object.entries(attrs || {})) node.setAttribute(k, v);
  return node;
}
function fmt(x, digits) { return x === null || x === undefined ? "-" : x.toFixed(digits); }
function sortValue(row, key) {
  if (key === "ci") return row.ci_low;
  if (key === "privileged") return row.privileged ? "yes" : "no";
  return row[key];
}
function interval(row, lo, hi) {
  const svgNS = "http://www.w3.org/2000/svg";
  const svg = document.createElementNS(svgNS, "svg");
  svg.setAttribute("class", "ci");
  svg.setAttribute("width", "120");
  svg.setAttribute("height", "12");
  if (row.ci_low === null || !(hi > lo)) return svg;
  const x = v => 5 + 110 * (v - lo) / (hi - lo);
  const line = document.createElementNS(svgNS, "line");
  line.setAttribute("x1", x(row.ci_low)); line.setAttribute("x2", x(row.ci_high));
  line.setAttribute("y1", "6"); line.setAttribute("y2", "6");
  const dot = document.createElementNS(svgNS, "circle");
  dot.setAttribute("cx", x(row.iqm)); dot.setAttribute("cy", "6"); dot.setAttribute("r", "3");
  svg.appendChild(line); svg.appendChild(dot);
  return svg;
}
function direction(row) {
  return row.metric + ": " + (row.higher_is_better ? "higher" : "lower") + " is better" +
    (row.unit ? " (" + row.unit + ")" : "");
}
function rowNode(row, lo, hi) {
  const tr = el("tr", null, {"data-policy": row.policy});
  for (const [key, , kind] of COLUMNS) {
    const td = el("td", null, {"data-key": key, "class": kind});
    const value = sortValue(row, key);
    td.dataset.value = value === null || value === undefined ? "" : String(value);
    if (key === "ci") {
      td.appendChild(el("span", row.ci_low === null ? "-" :
        "[" + fmt(row.ci_low, 3) + ", " + fmt(row.ci_high, 3) + "] "));
      td.appendChild(interval(row, lo, hi));
    } else if (key === "runs_file") {
      if (row.runs_file) td.appendChild(el("a", "episodes", {"href": row.runs_file}));
    } else if (key === "normalised") {
      td.textContent = fmt(row.normalised, 2);
      if (row.normalised_note) td.setAttribute("title", row.normalised_note);
    } else if (key === "iqm" || key === "mean") {
      td.textContent = fmt(row[key], 3);
    } else if (key === "policy") {
      td.textContent = row.label || row.policy;
      td.setAttribute("title", row.policy);
    } else {
      td.textContent = String(value);
    }
    tr.appendChild(td);
  }
  return tr;
}
function sortTable(table, index) {
  const th = table.tHead.rows[0].cells[index];
  const kind = COLUMNS[index][2];
  const dir = th.getAttribute("aria-sort") === "ascending" ? -1 : 1;
  for (const other of table.tHead.rows[0].cells) other.removeAttribute("aria-sort");
  th.setAttribute("aria-sort", dir === 1 ? "ascending" : "descending");
  const body = table.tBodies[0];
  const rows = Array.from(body.rows);
  const key = r => r.cells[index].dataset.value;
  rows.sort((a, b) => {
    const x = key(a), y = key(b);
    if (x === "" || y === "") return (x === "") - (y === "");  // missing values last
    const c = kind === "num" ? Number(x) - Number(y) : x.localeCompare(y);
    return dir * c;
  });
  for (const r of rows) body.appendChild(r);
}
function provenance() {
  const div = document.getElementById("provenance");
  document.getElementById("suite").textContent = header.suite;
  const facts = [
    ["commit", header.git_commit], ["hardware", header.hardware],
    ["versions", Object.entries(header.versions).map(([k, v]) => k + " " + v).join(", ")],
    ["reference scores", Object.entries(header.reference_commits || {})
      .map(([k, v]) => k + " at " + v).join("; ") || "none"],
    ["seeds", header.private_seeds ? "private (results not published)"
                                   : "the suite's public seeds"],
  ];
  const ul = el("ul");
  for (const [k, v] of facts) ul.appendChild(el("li", k + ": " + v));
  div.appendChild(ul);
  div.appendChild(el("p", "IQM over episodes with stratified-bootstrap 95% intervals; " +
    "normalised: 0 = random, 1 = best analytic baseline of the stored reference scores. " +
    "Click a column's header to sort.", {"class": "note"}));
}
function scenarios() {
  const root = document.getElementById("scenarios");
  root.replaceChildren();  // the static tables, for readers without JavaScript
  for (const id of header.scenarios) {
    const rows = board.rows.filter(r => r.scenario === id && r.primary);
    const section = el("section", null, {"id": "scenario-" + id});
    section.appendChild(el("h2", id));
    if (rows.length && "higher_is_better" in rows[0]) {
      section.appendChild(el("p", direction(rows[0]), {"class": "direction"}));
    }
    const table = el("table", null, {"class": "board", "data-scenario": id});
    const head = table.createTHead().insertRow();
    COLUMNS.forEach(([key, label], i) => {
      const th = el("th", label, {"data-key": key});
      th.addEventListener("click", () => sortTable(table, i));
      head.appendChild(th);
    });
    const body = table.createTBody();
    const lows = rows.filter(r => r.ci_low !== null).map(r => r.ci_low);
    const highs = rows.filter(r => r.ci_high !== null).map(r => r.ci_high);
    const lo = Math.min(...lows), hi = Math.max(...highs);
    for (const r of rows) body.appendChild(rowNode(r, lo, hi));
    section.appendChild(table);
    const notes = [...new Set(rows.map(r => r.normalised_note).filter(Boolean))];
    for (const n of notes) section.appendChild(el("p", "Not normalised: " + n, {"class": "note"}));
    for (const plot of header.plots.filter(p => p === "bars_" + safe(id) + ".png" ||
                                                p === "curves_" + safe(id) + ".png")) {
      section.appendChild(el("img", null, {"src": plot, "alt": plot, "class": "plot"}));
    }
    root.appendChild(section);
  }
}
function safe(text) { return text.replace(/[^A-Za-z0-9._-]/g, "_"); }
function skipped() {
  if (!header.skipped.length) return;
  const div = document.getElementById("skipped");
  div.appendChild(el("h2", "Skipped"));
  const ul = el("ul");
  for (const s of header.skipped) ul.appendChild(el("li", s));
  div.appendChild(ul);
}
provenance();
scenarios();
skipped();
document.body.dataset.ready = "true";
</script>
</body>
</html>
"""


# the static tables' columns: (row key, header), as the script's COLUMNS
STATIC_COLUMNS = (
    ("policy", "policy"), ("metric", "metric"), ("iqm", "IQM"), ("ci", "95% CI"),
    ("mean", "mean"), ("normalised", "normalised"), ("episodes", "episodes"),
    ("failures", "failed"), ("privileged", "privileged"), ("runs_file", "results"),
)  # fmt: skip


def _number(x, digits: int) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def _static_cell(row: dict, key: str) -> str:
    """One cell of a static table: the text the script shows, escaped."""
    esc = html.escape
    if key == "policy":
        label = row.get("label") or row["policy"]
        return f'<td title="{esc(row["policy"])}">{esc(label)}</td>'
    if key == "ci":
        text = "-" if row["ci_low"] is None else (
            f"[{_number(row['ci_low'], 3)}, {_number(row['ci_high'], 3)}]"
        )  # fmt: skip
        return f'<td class="num">{text}</td>'
    if key in ("iqm", "mean"):
        return f'<td class="num">{_number(row[key], 3)}</td>'
    if key == "normalised":
        note = row.get("normalised_note")
        title = f' title="{esc(note)}"' if note else ""
        return f'<td class="num"{title}>{_number(row.get("normalised"), 2)}</td>'
    if key == "privileged":
        return f"<td>{'yes' if row['privileged'] else 'no'}</td>"
    if key == "runs_file":
        link = row.get("runs_file")
        return f'<td><a href="{esc(link)}">episodes</a></td>' if link else "<td></td>"
    cls = ' class="num"' if key in ("episodes", "failures") else ""
    return f"<td{cls}>{esc(str(row[key]))}</td>"


def static_tables(board: dict) -> str:
    """Per scenario of the board, its primary rows as a plain HTML table (what the script
    draws, less the interval bars and the sorting), headed by the metric's direction and
    unit, and the board's provenance in one line: the page for a reader without JavaScript."""

    header, esc = board["header"], html.escape
    parts = [
        f'<p class="note">Commit {esc(str(header.get("git_commit")))}, '
        f"{esc(str(header.get('hardware')))}; IQM over episodes with stratified-bootstrap 95% "
        "intervals; normalised: 0 = random, 1 = best analytic baseline of the stored reference "
        "scores. (Without JavaScript: the tables are not sortable.)</p>"
    ]
    for sid in header["scenarios"]:
        rows = [r for r in board["rows"] if r["scenario"] == sid and r["primary"]]
        parts.append(f'<section class="static" id="static-{esc(sid)}"><h2>{esc(sid)}</h2>')
        if rows and "higher_is_better" in rows[0]:
            parts.append(f'<p class="direction">{esc(direction_text(rows[0]))}</p>')
        head = "".join(f"<th>{esc(label)}</th>" for _, label in STATIC_COLUMNS)
        body = "".join(
            "<tr>" + "".join(_static_cell(r, key) for key, _ in STATIC_COLUMNS) + "</tr>"
            for r in rows
        )
        parts.append(
            f'<table class="board static" data-scenario="{esc(sid)}"><thead><tr>{head}</tr>'
            f"</thead><tbody>{body}</tbody></table></section>"
        )
    return "\n".join(parts)


def page(board: dict) -> str:
    """The HTML of ``board`` (``{"header": ..., "rows": ...}``)."""

    # "<" only occurs inside JSON strings, where \u003c is the same character: no "</script>"
    data = dumps(board).replace("<", "\\u003c")
    title = html.escape(str(board["header"]["suite"]))
    parts = {"__TITLE__": title, "__STATIC__": static_tables(board), "__DATA__": data}
    # one pass: a submitter's string that reads "__DATA__" stays text
    return re.sub("|".join(parts), lambda m: parts[m.group()], PAGE)


def write_index(board: dict, out) -> pathlib.Path:
    path = pathlib.Path(out) / "index.html"
    path.write_text(page(board))
    return path
