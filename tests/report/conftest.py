"""One chromium per pytest process for the page tests of tests/report/ (test_webmap, test_tiles,
test_fleet_html): each test opens its own context and page (browser.py's ``open_page``), so the
tests share no page state, only the browser process, whose start with Playwright's driver costs
about 2 s of CPU. pytest-xdist runs whole modules on one worker (``--dist loadscope``): a worker
that runs two of the three modules starts chromium once instead of twice."""

import pytest

from tests.report.browser import launched


@pytest.fixture(scope="session")
def browser():
    yield from launched()
