"""A scenario is found the way a user types it; a wrong name says where it looked."""

import os

import pytest

from wmr_controller.common.errors import ConfigError
from wmr_controller.common.paths import CONFIG_DIR
from wmr_controller.sim.scenario import load_scenario, scenario_path

CASE1 = CONFIG_DIR / "paper" / "pd_digital_case1.yaml"


@pytest.mark.parametrize(
    "typed",
    ["pd_digital_case1", "pd_digital_case1.yaml", "paper/pd_digital_case1",
     "paper/pd_digital_case1.yaml", str(CASE1)],
)  # fmt: skip
def test_the_names_a_user_types_find_the_file(typed, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # not the repository: names resolve under config/
    assert scenario_path(typed).resolve() == CASE1.resolve()
    assert load_scenario(typed).name == "pd_digital_case1"


def test_a_file_here_wins_over_config(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "pd_digital_case1.yaml").write_text(
        CASE1.read_text().replace("name: pd_digital_case1", "name: mine")
    )
    assert load_scenario("pd_digital_case1").name == "mine"


def test_controllers_folder_and_relative_paths(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert load_scenario("figure_eight_pd_digital").name == "figure_eight_pd_digital"
    os.mkdir("sub")
    (tmp_path / "sub" / "s.yaml").write_text(CASE1.read_text())
    assert load_scenario("sub/s").source.resolve() == (tmp_path / "sub" / "s.yaml").resolve()


def test_a_misspelt_name_is_one_line_with_where_it_looked_and_close_names(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ConfigError) as exc:
        load_scenario("pd_digtal_case1")
    text = str(exc.value)
    assert "\n" not in text and text.startswith("scenario: file not found: pd_digtal_case1")
    assert str(tmp_path) in text and str(CONFIG_DIR) in text
    assert "did you mean paper/pd_digital_case1" in text
    with pytest.raises(ConfigError, match="file not found: zzz_nothing") as exc:
        load_scenario("zzz_nothing")
    assert "did you mean" not in str(exc.value)


def test_a_bare_name_in_two_folders_is_ambiguous(tmp_path, monkeypatch):
    from wmr_controller.common import paths  # noqa: PLC0415

    for folder in ("paper", "controllers"):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "twin.yaml").write_text(CASE1.read_text())
    monkeypatch.setattr(paths, "CONFIG_DIR", tmp_path)
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")
    with pytest.raises(ConfigError, match="twin is ambiguous: paper/twin.yaml, controllers/twin"):
        paths.find_file("twin", "scenario", ("paper", "controllers"))
