"""The [locate] configuration section: every cross-check names the field and the range."""

import re

import pytest

from arva_es.design.config import PAPER_CONFIG_PATH, ConfigError, parse_config

TEXT = PAPER_CONFIG_PATH.read_text()


def _edit(pattern: str, repl: str) -> str:
    new, n = re.subn(pattern, repl, TEXT, count=1, flags=re.M)
    assert n == 1, pattern
    return new


def test_paper_values():
    loc = parse_config(TEXT).locate
    assert (loc.recent_samples, loc.archive_samples, loc.work_hz) == (64, 64, 50)
    assert loc.start_depths_m == (3.0, 8.0, 15.0)


@pytest.mark.parametrize("pattern, repl, message", [
    (r"^work_hz = 50", "work_hz = 60", "locate.work_hz: value 60 does not divide"),
    (r"^fit_min_samples = 20", "fit_min_samples = 200", "locate.fit_min_samples: value 200 is out of range"),
    (r"^start_depths_m = .*$", "start_depths_m = []", "locate.start_depths_m: expected 1 to 8"),
    (r"^start_depths_m = .*$", "start_depths_m = [1.0, 0.0]", "locate.start_depths_m[1]: value 0.0 is out of range"),
    (r"^recent_samples = 64", "recent_samples = 4", "locate.recent_samples: value 4 is out of range"),
    (r"^field_noise = .*$", "field_noise = nan", "locate.field_noise: value nan is not finite"),
    (r"^rows_per_step = 32", "rows_per_step = 0", "locate.rows_per_step: value 0 is out of range"),
])
def test_bad_values_are_named(pattern, repl, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        parse_config(_edit(pattern, repl))
