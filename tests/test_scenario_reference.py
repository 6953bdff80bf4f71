"""docs/SCENARIO_FIELDS.md is what sim.scenario_reference generates from the schema, and it
lists every field the validator knows."""

from conftest import REPO

from sim.scenario import SCHEMA
from sim.scenario_reference import markdown, rows


def test_the_reference_page_is_up_to_date():
    page = (REPO / "docs" / "SCENARIO_FIELDS.md").read_text()
    assert page == markdown(), "regenerate it: python -m sim.scenario_reference > docs/SCENARIO_FIELDS.md"


def test_every_field_is_listed_with_its_default_and_range():
    paths = {r[0] for r in rows(SCHEMA)}
    for must in ("duration_s", "rig.size_px", "subject.grasp.type", "objects[i].position_m", "subject.others[i].person",
                 "scene.background.clutter_count", "noise.pixel_sigma"):
        assert must in paths
    table = {r[0]: r for r in rows(SCHEMA)}
    assert table["duration_s"][2] == "**required**" and table["camera_fps"][3] == ">= 0.1, <= 1000"
    assert table["objects[i].position_m"][4] == "yes" and "`cup`" in table["objects[i].type"][3]
