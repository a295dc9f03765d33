"""A sweep's loadings in words: the [vary] label, offset, scale and unit, and their validation."""

from __future__ import annotations

import pytest
from combistab.scenarios import (
    InputFileError,
    SweepLabel,
    bundled_vehicle,
    loading_path_segment,
    loading_text,
)
from combistab.scenarios._scenario import load_scenario

KEY = "units[1].cm_x_m"
D1 = SweepLabel(KEY, "d1 [m] (semitrailer mass centre ahead of its axle)", 7.7, values=(-7.5, -7.2, -5.6))


def test_a_loading_reads_as_the_label_name_the_shifted_value_and_the_unit():
    # -7.2 + 7.7 = 0.5: two decimals, the label's bracket gives the unit.
    assert loading_text({"loading": {KEY: -7.2}}, D1) == "d1 = 0.50 m"
    assert loading_text({KEY: -7.2}, D1.document()) == "d1 = 0.50 m"  # a loading dict, a stored table
    assert loading_path_segment({"loading": {KEY: -7.2}}, D1) == "d1=0.50 m"
    assert loading_text({"loading": {}}, D1) == "-"
    assert loading_path_segment({"loading": {}}, D1) == "bundled"


def test_scale_and_unit_change_the_display_and_decimals_tell_the_values_apart():
    nose = SweepLabel(
        "units[1].nose_share",
        "nose load (share of the caravan)",
        scale=100.0,
        unit="%",
        values=(0.04, 0.045, 0.05),
    )
    # 0.045 * 100 = 4.5 and 0.04 * 100 = 4.0: two decimals already tell them apart.
    assert loading_text({"units[1].nose_share": 0.045}, nose) == "nose load = 4.50 %"
    close = SweepLabel(KEY, "d1 [m]", 7.7, values=(-6.0, -6.001))
    assert loading_text({KEY: -6.001}, close) == "d1 = 1.699 m"  # 1.70 would equal 1.700's text


def test_without_a_label_the_key_names_the_loading_and_paths_hold_no_slash_or_bracket():
    assert loading_text({KEY: -4.25}) == "units[1].cm_x_m = -4.25"
    segment = loading_path_segment({KEY: -4.25}, SweepLabel(KEY, unit="m/s"))
    assert segment == "units_1_.cm_x_m=-4.25 m_s"
    assert not set(segment) & set("/[](){}")


def test_scale_and_unit_are_read_and_bad_ones_named_with_file_key_and_rule(write_toml):
    vehicle = bundled_vehicle()
    head = f'vehicle = "{vehicle}"\n[predict]\n[vary]\nkey = "{KEY}"\nvalues = [-6.5, -6.2]\n'
    scenario = load_scenario(
        write_toml(head + 'label = "d1 [m]"\noffset = 7.7\nscale = 100\nunit = "cm"\n', "good.toml")
    )
    assert loading_text({KEY: -6.5}, scenario.sweep) == "d1 = 120.00 cm"
    path = write_toml(head + "scale = 0\nunit = 3\n", "bad.toml")
    with pytest.raises(InputFileError) as error:
        load_scenario(path)
    text = str(error.value)
    assert str(path) in text
    assert "vary.scale: 0: must be nonzero" in text
    assert "vary.unit: 3: must be a string" in text
