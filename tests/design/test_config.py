"""Configuration loading and every validation error path."""

import re
import subprocess
import sys

import pytest

from arva_es.design.config import PAPER_CONFIG_PATH, ConfigError, load_config, parse_config

TEXT = PAPER_CONFIG_PATH.read_text()


def _edit(pattern: str, repl: str, count: int = 1) -> str:
    new, n = re.subn(pattern, repl, TEXT, count=count, flags=re.M)
    assert n == count, f"pattern {pattern!r} not found"
    return new


def test_default_config_is_the_recommended_one():
    """Without a name the configuration is default.toml, the recommended one (an overlay of
    tuned.toml, itself of paper.toml), not the paper's."""
    from arva_es.design.config import DEFAULT_CONFIG_PATH
    assert DEFAULT_CONFIG_PATH.name == "default.toml"
    assert load_config() == load_config("default") != load_config("paper")
    assert load_config().mission.aperture_time_s > 0.0
    assert load_config("paper").mission.aperture_time_s == 0.0


def test_paper_config_is_the_paper():
    cfg = load_config("paper")
    assert cfg.es.alpha_max == 20.0 and cfg.es.kappa == 0.07 and cfg.es.omega_rad_s == 0.65
    assert (cfg.rates.llc_hz, cfg.rates.es_hz, cfg.rates.arva_hz) == (250, 10, 1)
    assert cfg.scenario.victim_ned_m == (24.0866, 34.0866, -16.8773)
    assert cfg.vehicle.mass_kg == 1.5 and cfg.vehicle.v_max_mps == 4.0
    assert len(cfg.hash) == 16


def test_hash_ignores_comments_but_not_values():
    a = parse_config(TEXT)
    b = parse_config("# another comment\n" + TEXT)
    c = parse_config(_edit(r"^kappa = 0\.07", "kappa = 0.08"))
    assert a.sha256 == b.sha256
    assert a.sha256 != c.sha256


@pytest.mark.parametrize("pattern, repl, message", [
    (r"^kappa = 0\.07", 'kappa = "high"', r"es\.kappa: expected a number .*'high'"),
    (r"^kappa = 0\.07", "kappa = -1.0", r"es\.kappa: value -1\.0 is out of range; allowed \[0\.0001, 10\]"),
    (r"^llc_hz = 250", "llc_hz = 250.5", r"rates\.llc_hz: expected an integer"),
    (r"^llc_hz = 250", "llc_hz = 10000", r"rates\.llc_hz: value 10000 is out of range; allowed \[50, 2000\] Hz"),
    (r"^es_hz = 10", "es_hz = 7", r"rates\.es_hz: value 7 does not divide rates\.llc_hz = 250"),
    (r"^arva_hz = 1", "arva_hz = 4", r"rates\.arva_hz: value 4 does not divide"),
    (r"^alpha_max = 20\.0", "alpha_max = 20.0\nalpha_min = 1.0", r"es\.alpha_min: unknown key"),
    (r"^kappa = 0\.07.*$", "", r"es\.kappa: missing"),
    (r"^mass_kg = 1\.5", "mass_kg = true", r"vehicle\.mass_kg: expected a number"),
    (r"^mass_kg = 1\.5", "mass_kg = nan", r"vehicle\.mass_kg: value nan is not finite"),
    (r"^inertia_kgm2 = .*$", "inertia_kgm2 = [0.03, 0.03]", r"vehicle\.inertia_kgm2: expected 3 entries"),
    (r"^rotor_spin = .*$", "rotor_spin = [1, 1, 1, -1]", r"vehicle\.rotor_spin: .*two \+1"),
    (r"^rotor_spin = .*$", "rotor_spin = [1, 0, -1, -1]", r"vehicle\.rotor_spin\[1\]: value 0"),
    (r"^lowpass_cutoff_hz = .*$", "lowpass_cutoff_hz = 0.5", r"arva\.lowpass_cutoff_hz: value 0\.5 is out of range"),
    (r"^roll = \{ q = \[100\.0, ", "roll = { q = [", r"llc\.roll\.q: expected 7 entries"),
    (r"^\[sim\]", "[simulation]", r"simulation: unknown key"),
    (r"^victim_ned_m = \[24\.0866", "victim_ned_m = [\"a\"", r"scenario\.victim_ned_m\[0\]: expected a number"),
])
def test_validation_errors_name_field_value_and_range(pattern, repl, message):
    with pytest.raises(ConfigError, match=message):
        parse_config(_edit(pattern, repl))


def test_bad_toml_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="not valid TOML"):
        parse_config("this is = = not toml")
    with pytest.raises(ConfigError, match="cannot read configuration"):
        load_config(tmp_path / "absent.toml")


@pytest.mark.slow
def test_cli_exit_code_2_names_the_field(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(_edit(r"^omega_rad_s = 0\.65", "omega_rad_s = 50.0"))
    proc = subprocess.run([sys.executable, "-m", "arva_es.cli", "design", "--config", str(bad)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "es.omega_rad_s" in proc.stderr and "50.0" in proc.stderr and "[0.01, 10]" in proc.stderr


# --------------------------------------------------------------------------- hostile input

@pytest.mark.parametrize("pattern, repl, message", [
    # a 400-digit integer: no OverflowError, the range names it
    (r"^llc_hz = 250", "llc_hz = " + "9" * 400, r"rates\.llc_hz: value 9{20}\.\.\. \(400 digits\) is out of range"),
    (r"^mass_kg = 1\.5", "mass_kg = " + "9" * 400, r"vehicle\.mass_kg: value 9{20}\.\.\. \(400 digits\) is out of range"),
    # physically meaningless values inside loose ranges (a hang, a search that never moves)
    (r"^omega_rad_s = 0\.65", "omega_rad_s = 1e-300", r"es\.omega_rad_s: value 1e-300 is out of range; allowed \[0\.01, 10\]"),
    (r"^alpha_max = 20\.0", "alpha_max = 1e-300", r"es\.alpha_max: value 1e-300 is out of range; allowed \[0\.01, 1000\]"),
    (r"^kappa = 0\.07", "kappa = 1e-300", r"es\.kappa: value 1e-300 is out of range"),
    (r"^signal_timeout_s = 5\.0", "signal_timeout_s = 1.0", r"es\.signal_timeout_s: .*not longer than one ARVA sample"),
    (r"^omega_rad_s = 0\.65", "omega_rad_s = 8.0", r"es\.omega_rad_s: .*fewer than 8 ES steps per orbit"),
    (r"^lowpass_cutoff_hz = .*$", "lowpass_cutoff_hz = 1e-300", r"arva\.lowpass_cutoff_hz: value 1e-300 is out of range"),
    (r"^roll = .*$", "roll = { q = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], r = 2.0 }", r"llc\.roll\.q\[0\]: value 0\.0 must be positive"),
    (r"^yaw = .*$", "yaw = { q = [10.0, 1.0], r = 1e-300 }", r"llc\.yaw\.r: value 1e-300 is out of range"),
])
def test_degenerate_and_huge_values_are_named(pattern, repl, message):
    with pytest.raises(ConfigError, match=message):
        parse_config(_edit(pattern, repl))


@pytest.mark.slow
def test_undetectable_weights_are_a_config_error_not_a_linalg_traceback():
    """q = 0 on every internal-model state: the LQR has no solution (LinAlgError inside)."""
    from arva_es.design import compute_design
    cfg = parse_config(_edit(r"^roll = .*$", "roll = { q = [100.0, 10.0, 10.0, 0.5, 0.0, 0.0, 0.0], r = 2.0 }"))
    with pytest.raises(ConfigError, match=r"llc\.roll: the weights .* admit no stabilising LQR gain"):
        compute_design(cfg)


@pytest.mark.parametrize("content, message", [
    (b"\x7fELF\x02\x01\x01\x00\x00\x00" + bytes(range(256)), "not UTF-8 text|not a text file"),
    ("kappa = 0.07 # caf\u00e9".encode("latin-1"), r"not UTF-8 text \(byte 18: 0xe9\)"),
    (b"[es]\0kappa = 1", "not a text file"),
    (b"a = " + b"[" * 100_000, "not valid TOML"),
    (b"# " + b"x" * (300 * 1024), "larger than 262144 bytes"),
])
def test_unreadable_files_are_named(tmp_path, content, message):
    path = tmp_path / "bad.toml"
    path.write_bytes(content)
    with pytest.raises(ConfigError, match=message):
        load_config(path)


def test_dev_zero_is_refused_without_reading_it_all():
    with pytest.raises(ConfigError, match="larger than"):
        load_config("/dev/zero")


def test_a_folder_as_config(tmp_path):
    with pytest.raises(ConfigError, match="cannot read configuration"):
        load_config(tmp_path)


@pytest.mark.parametrize("name, content", [
    ("huge_int", _edit(r"^llc_hz = 250", "llc_hz = " + "9" * 400).encode()),
    ("binary", b"\x7fELF\x02\x01\x01\x00" + bytes(range(256))),
    ("latin1", "kappa = 0.07 # caf\u00e9".encode("latin-1")),
    ("zero_q", _edit(r"^yaw = .*$", "yaw = { q = [0.0, 0.0], r = 10.0 }").encode()),
    ("tiny_omega", _edit(r"^omega_rad_s = 0\.65", "omega_rad_s = 1e-300").encode()),
    ("tiny_alpha", _edit(r"^alpha_max = 20\.0", "alpha_max = 1e-300").encode()),
    ("dev_zero", None),
])
def test_every_hostile_config_is_exit_2_with_nothing_written(name, content, tmp_path, capsys):
    from arva_es import cli
    path = "/dev/zero" if content is None else tmp_path / f"{name}.toml"
    if content is not None:
        path.write_bytes(content)
    out = tmp_path / "out"
    assert cli.main(["generate", "--config", str(path), "--out", str(out)]) == 2
    assert "ConfigError" in capsys.readouterr().err
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_packaged_configurations_are_found_by_name_from_any_folder(tmp_path, monkeypatch):
    """``--config tuned`` (or ``configs/tuned.toml`` outside a checkout) is the packaged file."""
    from arva_es.design.config import PACKAGED, find_config, packaged_configs
    monkeypatch.chdir(tmp_path)
    assert set(packaged_configs()) >= {"paper", "tuned"} and "campaign-default" not in packaged_configs()
    tuned = (PACKAGED / "tuned.toml").read_text(encoding="utf-8")
    for name in ("tuned", "tuned.toml", "configs/tuned.toml"):
        assert find_config(name).read_text(encoding="utf-8") == tuned, name
    assert load_config("default") == load_config()
    (tmp_path / "tuned").mkdir()                          # a folder of that name does not hide it
    assert find_config("tuned").read_text(encoding="utf-8") == tuned
    mine = tmp_path / "tuned.toml"                        # a file here comes first
    mine.write_text(TEXT)
    assert find_config("tuned.toml").resolve() == mine


@pytest.mark.parametrize("given", ["nope", "configs/nope.toml", "/nonexistent/tuned.toml", "."])
def test_an_unknown_configuration_lists_the_packaged_ones(given, tmp_path, monkeypatch, capsys):
    from arva_es import cli
    monkeypatch.chdir(tmp_path)
    assert cli.main(["design", "--config", given]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "ConfigError" in err and given in err
    assert "(packaged: default, paper, tuned;" in err
