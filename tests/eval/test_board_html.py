"""Issue 17, item 8: the static HTML board in a real headless browser (Debian's ``chromium`` and
``chromium-driver`` through Selenium; ``.ci/run`` installs them): the page loads from disk
without console errors, each scenario's table holds the JSON's primary rows, sorting works, the
intervals are drawn, the plots and the per-episode result files are linked, and a policy name
is shown as text, never run as HTML."""

import json
import os
import pathlib
import shutil

import pytest
from selenium import webdriver
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.by import By

from eval.leaderboard import board as leaderboard
from eval.leaderboard import html as board_html


@pytest.fixture(scope="module")
def board_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("board")
    leaderboard.build(
        "smoke",
        ["random", "lawnmower", "stc_splay"],
        out,
        workers=1,
        progress=False,
        scenarios=["gp-smoke", "td-smoke"],
    )
    return out


# .ci/run installs the browser and sets this: there, a missing browser fails these tests
REQUIRE_BROWSER = "MARL_SAMPLING_REQUIRE_BROWSER"


def browser_paths() -> tuple[str, str]:
    """Chromium and ChromeDriver on PATH (Debian's packages). Where either is missing, the tests
    that need them are skipped with the reason, or fail where ``REQUIRE_BROWSER`` is set."""
    chromium, chromedriver = shutil.which("chromium"), shutil.which("chromedriver")
    missing = [n for n, p in (("chromium", chromium), ("chromedriver", chromedriver)) if not p]
    if missing:
        why = (
            f"no headless browser: {' and '.join(missing)} not on PATH (Debian: apt-get install "
            "chromium chromium-driver; .ci/run installs them)"
        )
        if os.environ.get(REQUIRE_BROWSER):
            pytest.fail(f"{why}, and {REQUIRE_BROWSER} is set")
        pytest.skip(why)
    return chromium, chromedriver


def test_a_missing_browser_is_a_skip_here_and_a_failure_where_required(monkeypatch):
    monkeypatch.setattr(shutil, "which", lambda name: None)
    monkeypatch.delenv(REQUIRE_BROWSER, raising=False)
    with pytest.raises(pytest.skip.Exception, match="chromium and chromedriver"):
        browser_paths()
    monkeypatch.setenv(REQUIRE_BROWSER, "1")
    with pytest.raises(pytest.fail.Exception, match=REQUIRE_BROWSER):
        browser_paths()


@pytest.fixture(scope="module")
def browser():
    chromium, chromedriver = browser_paths()
    options = webdriver.ChromeOptions()
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"):
        options.add_argument(arg)
    options.binary_location = chromium
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    service = Service(chromedriver)
    driver = webdriver.Chrome(options=options, service=service)
    yield driver
    driver.quit()


def open_page(browser, path: pathlib.Path):
    browser.get(path.resolve().as_uri())
    assert browser.find_element(By.TAG_NAME, "body").get_attribute("data-ready") == "true"
    errors = [e for e in browser.get_log("browser") if e["level"] in ("SEVERE", "WARNING")]
    assert errors == [], errors


def table_rows(browser, scenario):
    table = browser.find_element(By.CSS_SELECTOR, f'table[data-scenario="{scenario}"]')
    return [
        {
            td.get_attribute("data-key"): td.get_attribute("data-value")
            for td in tr.find_elements(By.TAG_NAME, "td")
        }
        for tr in table.find_elements(By.CSS_SELECTOR, "tbody tr")
    ], table


def test_the_page_loads_and_its_tables_hold_the_json_rows(browser, board_dir):
    open_page(browser, board_dir / "index.html")
    board = json.loads((board_dir / "leaderboard.json").read_text())
    for scenario in ("gp-smoke", "td-smoke"):
        rows, table = table_rows(browser, scenario)
        want = [r for r in board["rows"] if r["scenario"] == scenario and r["primary"]]
        assert len(rows) == len(want) > 0
        for got, row in zip(rows, want):
            assert got["policy"] == row["policy"]
            assert float(got["iqm"]) == row["iqm"]
            assert float(got["ci"]) == row["ci_low"]
            norm = row["normalised"]
            assert (got["normalised"] == "") if norm is None else float(got["normalised"]) == norm
        # the interval of every row is drawn, within the cell's 120 px scale
        for line in table.find_elements(By.CSS_SELECTOR, "svg.ci line"):
            x1, x2 = float(line.get_attribute("x1")), float(line.get_attribute("x2"))
            assert 5 <= x1 <= x2 <= 115
        assert len(table.find_elements(By.CSS_SELECTOR, "svg.ci line")) == len(want)
        for link in table.find_elements(By.CSS_SELECTOR, "a"):
            assert (board_dir / link.get_attribute("href").split("/runs/")[-1]).name
            assert (board_dir / "runs" / link.get_attribute("href").split("/runs/")[-1]).exists()
    plots = browser.find_elements(By.CSS_SELECTOR, "#scenario-gp-smoke img.plot")
    assert {p.get_attribute("alt") for p in plots} == {"bars_gp-smoke.png", "curves_gp-smoke.png"}
    assert all(browser.execute_script("return arguments[0].naturalWidth", p) > 0 for p in plots)
    text = browser.find_element(By.ID, "provenance").text
    assert board["header"]["git_commit"] in text and board["header"]["hardware"] in text
    # the script replaced the static tables (one table per scenario), each headed by its
    # metric's direction and unit
    assert len(browser.find_elements(By.CSS_SELECTOR, "table.board")) == 2
    assert not browser.find_elements(By.CSS_SELECTOR, "table.static")
    heads = [p.text for p in browser.find_elements(By.CSS_SELECTOR, "section p.direction")]
    assert sorted(heads) == [
        "captures_per_1000_steps: higher is better (captures / 1000 steps)",
        "mean_mapping_error: lower is better (posterior variance (2.7), prior 1)",
    ]


def test_clicking_a_header_sorts_the_table(browser, board_dir):
    open_page(browser, board_dir / "index.html")
    rows, table = table_rows(browser, "gp-smoke")
    headers = table.find_elements(By.CSS_SELECTOR, "thead th")
    iqm = next(th for th in headers if th.get_attribute("data-key") == "iqm")
    iqm.click()
    up = [float(r["iqm"]) for r in table_rows(browser, "gp-smoke")[0]]
    assert up == sorted(up) and len(set(up)) == 3 and iqm.get_attribute("aria-sort") == "ascending"
    iqm.click()
    down = [float(r["iqm"]) for r in table_rows(browser, "gp-smoke")[0]]
    assert down == sorted(up, reverse=True)
    policy = next(th for th in headers if th.get_attribute("data-key") == "policy")
    policy.click()
    names = [r["policy"] for r in table_rows(browser, "gp-smoke")[0]]
    assert names == sorted(names) and names != [r["policy"] for r in rows]


def test_a_policy_name_is_text_not_html(browser, tmp_path):
    evil = '<img src=x onerror="document.body.dataset.pwned=1">'
    row = {
        "scenario": "s",
        "env": "e",
        "policy": evil + "</script><script>document.body.dataset.pwned=2</script>",
        "metric": "m",
        "primary": True,
        "iqm": 1.0,
        "mean": 1.0,
        "ci_low": 0.5,
        "ci_high": 1.5,
        "episodes": 2,
        "failures": 0,
        "privileged": False,
        "normalised": None,
        "normalised_note": "no reference",
        "runs_file": None,
    }
    header = {
        "suite": "x<b>",
        "scenarios": ["s"],
        "git_commit": "c",
        "hardware": "h",
        "versions": {},
        "skipped": [evil],
        "plots": [],
    }
    board_html.write_index({"header": header, "rows": [row]}, tmp_path)
    open_page(browser, tmp_path / "index.html")
    body = browser.find_element(By.TAG_NAME, "body")
    assert body.get_attribute("data-pwned") is None
    assert evil in browser.find_element(By.CSS_SELECTOR, 'table[data-scenario="s"]').text
