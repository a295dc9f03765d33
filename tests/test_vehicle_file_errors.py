"""One malformed vehicle file per rule of shared/vehicle-format.md, each with its exact message.

Every case edits one valid base file (BASE) and names the exact problem lines expected; numbers
that appear in messages (loads, residuals) are hand calculations written out next to the case.
"""

from __future__ import annotations

import subprocess
import sys

import pytest
from combistab.scenarios import InputFileError, load_vehicle

G = 9.80665  # standard gravity, the value combistab uses for static loads

BASE = """\
name = "test rig"

[tyre]
model = "schallamach-turner"
cornering_stiffness = { law = "sine-atan", a3_N_per_rad = 171887.0, a4_N = 50000.0 }
friction = { mu0 = 0.9, mu1_per_N = 4.0e-6 }

[[units]]
name = "tractor"
mass_kg = 7600.0
yaw_inertia_kg_m2 = 46000.0
cm_x_m = 0.0
rear_hitch_x_m = -2.095
axles = [
  { x_m = 1.105, track_m = 2.6, tyres = 2 },
  { x_m = -2.395, track_m = 2.6, tyres = 4 },
]

[[units]]
name = "semitrailer"
front_hitch_carries_load = true
mass_kg = 25400.0
yaw_inertia_kg_m2 = 450000.0
cm_x_m = -6.596
axles = [ { x_m = -7.7, track_m = 2.4, tyres = 8 } ]
"""

TRAILER_AXLES = "axles = [ { x_m = -7.7, track_m = 2.4, tyres = 8 } ]"
TRACTOR_FRONT_AXLE = "{ x_m = 1.105, track_m = 2.6, tyres = 2 }"
W_TRAILER = 25400.0 * G
W_TRACTOR = 7600.0 * G

# Hand calculation for the tipping case: semitrailer mass centre 1.0 m AHEAD of its kingpin;
# moments about the kingpin: Q_axle * (-7.7) = W * 1.0.
TIP_AXLE_LOAD = W_TRAILER * 1.0 / -7.7

# Hand calculation for the unbalanced tandem: axles at -7.2 and -8.2 m, 100 kN each; the weight's
# moment about the kingpin is W * (-6.596); the residual is sum(Q x) - W x_cm, the limit 0.1 % of
# W times the span of the supports (kingpin at 0 to -8.2 m).
TANDEM_RESIDUAL = 100_000.0 * -7.2 + 100_000.0 * -8.2 - W_TRAILER * -6.596
TANDEM_LIMIT = 1e-3 * W_TRAILER * 8.2

# Hand calculation for the friction override: the semitrailer's axle carries W * 6.596 / 7.7
# (lever rule about the kingpin), over 2 wheels of 4 tyres: Fz = that / 8.
TRAILER_TYRE_FZ = W_TRAILER * 6.596 / 7.7 / 8
# Tractor front axle (lever rule about the rear axle, with the kingpin load W_TRAILER * 1.104 / 7.7
# at -2.095 m): F_front = (W_tractor * 2.395 + R * (2.395 - 2.095)) / 3.5, one tyre per wheel.
KINGPIN_LOAD = W_TRAILER * 1.104 / 7.7
TRACTOR_FRONT_TYRE_FZ = (W_TRACTOR * 2.395 + KINGPIN_LOAD * 0.3) / 3.5 / 2

OVERRIDE = 'model = "schallamach-turner", cornering_stiffness = { law = "constant", value_N_per_rad = 1.5e5 }'

# name -> (list of (old, new) text replacements in BASE, expected problem lines without "file: ")
CASES: dict[str, tuple[list[tuple[str, str]], list[str]]] = {
    "unknown key in a unit": (
        [("mass_kg = 7600.0\n", 'mass_kg = 7600.0\ncolour = "red"\n')],
        [
            'units[0].colour: "red": unknown key; valid keys: axles, cm_x_m, mass_kg, name, '
            "rear_hitch_x_m, yaw_inertia_kg_m2"
        ],
    ),
    "unknown key at the top": (
        [('name = "test rig"\n', 'name = "test rig"\nspeed_mps = 25.0\n')],
        ["speed_mps: 25.0: unknown key; valid keys: description, name, tyre, units"],
    ),
    "missing key": (
        [("yaw_inertia_kg_m2 = 450000.0\n", "")],
        ["units[1].yaw_inertia_kg_m2: (missing): required key is missing"],
    ),
    "wrong type": (
        [("mass_kg = 7600.0", 'mass_kg = "7600"')],
        ['units[0].mass_kg: "7600": must be a number, not a string'],
    ),
    "boolean is not a number": (
        [("mass_kg = 7600.0", "mass_kg = true")],
        ["units[0].mass_kg: true: must be a number, not a boolean"],
    ),
    "NaN": (
        [("mass_kg = 7600.0", "mass_kg = nan")],
        ["units[0].mass_kg: nan: must be finite"],
    ),
    "infinite": (
        [("cm_x_m = -6.596", "cm_x_m = -inf")],
        ["units[1].cm_x_m: -inf: must be finite"],
    ),
    "negative mass": (
        [("mass_kg = 7600.0", "mass_kg = -7600.0")],
        ["units[0].mass_kg: -7600.0: must be > 0"],
    ),
    "zero inertia": (
        [("yaw_inertia_kg_m2 = 450000.0", "yaw_inertia_kg_m2 = 0.0")],
        ["units[1].yaw_inertia_kg_m2: 0.0: must be > 0"],
    ),
    "negative track": (
        [("track_m = 2.4", "track_m = -2.4")],
        ["units[1].axles[0].track_m: -2.4: must be > 0"],
    ),
    "odd tyre count": (
        [("tyres = 4 }", "tyres = 3 }")],
        ["units[0].axles[1].tyres: 3: must be a positive even number (two lumped wheels of tyres/2 each)"],
    ),
    "tyre count as float": (
        [("tyres = 4 }", "tyres = 4.0 }")],
        ["units[0].axles[1].tyres: 4.0: must be an integer, not a float"],
    ),
    "zero friction": (
        [("mu0 = 0.9", "mu0 = 0.0")],
        ["tyre.friction.mu0: 0.0: must be > 0"],
    ),
    "friction not a table": (
        [("friction = { mu0 = 0.9, mu1_per_N = 4.0e-6 }", "friction = 0.9")],
        ["tyre.friction: 0.9: must be a table, not a float"],
    ),
    "unknown tyre model": (
        [('model = "schallamach-turner"', 'model = "magic"')],
        ['tyre.model: "magic": unknown tyre model; valid: schallamach-turner'],
    ),
    "unknown stiffness law": (
        [('law = "sine-atan"', 'law = "cubic"')],
        [
            'tyre.cornering_stiffness.law: "cubic": unknown cornering-stiffness law; valid: constant, quadratic, sine-atan'
        ],
    ),
    "stiffness key of another law": (
        [("a4_N = 50000.0", "c2_per_N_rad = 1.0")],
        [
            "tyre.cornering_stiffness.a4_N: (missing): required key is missing",
            "tyre.cornering_stiffness.c2_per_N_rad: 1.0: unknown key; valid keys: a3_N_per_rad, a4_N, law",
        ],
    ),
    "towing unit mass centre off its origin": (
        [("cm_x_m = 0.0", "cm_x_m = 0.5")],
        ["units[0].cm_x_m: 0.5: must be 0.0 (the towing unit's origin is its mass centre)"],
    ),
    "front hitch on the towing unit": (
        [("mass_kg = 7600.0\n", "mass_kg = 7600.0\nfront_hitch_carries_load = true\n")],
        ["units[0].front_hitch_carries_load: true: the towing unit has no front hitch; remove the key"],
    ),
    "rear hitch on the last unit": (
        [("cm_x_m = -6.596\n", "cm_x_m = -6.596\nrear_hitch_x_m = -10.0\n")],
        ["units[1].rear_hitch_x_m: -10.0: the last unit tows nothing; remove the key"],
    ),
    "missing rear hitch before a coupled unit": (
        [("rear_hitch_x_m = -2.095\n", "")],
        ["units[0].rear_hitch_x_m: (missing): required key is missing: units[1] is coupled here"],
    ),
    "coupled unit without an axle": (
        [(TRAILER_AXLES, "axles = []")],
        ["units[1].axles: []: every unit needs at least one axle"],
    ),
    "duplicate unit names": (
        [('name = "semitrailer"', 'name = "tractor"')],
        ['units[1].name: "tractor": unit names must be unique (units[0] has it too)'],
    ),
    "indeterminate unit without loads": (
        [
            (
                TRAILER_AXLES,
                "axles = [ { x_m = -7.2, track_m = 2.4, tyres = 4 }, { x_m = -8.2, track_m = 2.4, tyres = 4 } ]",
            )
        ],
        [
            f"units[1].axles[{j}].static_load_N: (missing): required: units[1] has 3 supports, so its loads "
            "are statically indeterminate and every axle must give its load"
            for j in (0, 1)
        ],
    ),
    "static load on a determinate unit": (
        [("tyres = 8 }", "tyres = 8, static_load_N = 200000.0 }")],
        [
            "units[1].axles[0].static_load_N: 200000.0: only for a unit with three or more supports; "
            "units[1] has 2 and its loads follow from balance"
        ],
    ),
    "loads that do not balance": (
        [
            (
                TRAILER_AXLES,
                "axles = [ { x_m = -7.2, track_m = 2.4, tyres = 4, static_load_N = 100000.0 },"
                " { x_m = -8.2, track_m = 2.4, tyres = 4, static_load_N = 100000.0 } ]",
            )
        ],
        [
            "units[1].axles: [100000.0, 100000.0] N: the given static_load_N do not balance units[1] within "
            f"0.1 %: pitch moment residual {TANDEM_RESIDUAL:.6g} N m exceeds {TANDEM_LIMIT:.6g} N m"
        ],
    ),
    "a unit that tips": (
        [("cm_x_m = -6.596", "cm_x_m = 1.0")],
        [
            f"units[1].axles[0]: {TIP_AXLE_LOAD:.6g} N: computed static load must be > 0, or the unit would tip"
        ],
    ),
    "single axle off balance": (
        [("front_hitch_carries_load = true", "front_hitch_carries_load = false")],
        [
            "units[1].axles[0].x_m: -7.7: units[1] rests on this one axle, so its load resultant must act "
            "within 1 mm of it; it acts at x = -6.596 m (weight and rear-hitch load)"
        ],
    ),
    "two supports at one place": (
        [
            ("front_hitch_carries_load = true", "front_hitch_carries_load = false"),
            (
                TRAILER_AXLES,
                "axles = [ { x_m = -7.7, track_m = 2.4, tyres = 4 }, { x_m = -7.7, track_m = 2.4, tyres = 4 } ]",
            ),
        ],
        [
            "units[1].axles[1].x_m: -7.7: units[1]'s two supports are at the same x, so their loads are indeterminate"
        ],
    ),
    "friction not positive at the load (axle override)": (
        [
            (
                "tyres = 8 }",
                f"tyres = 8, tyre = {{ {OVERRIDE}, friction = {{ mu0 = 0.1, mu1_per_N = 1.0e-5 }} }} }}",
            )
        ],
        [
            f"units[1].axles[0]: Fz = {TRAILER_TYRE_FZ:.6g} N: per-tyre friction from "
            f"units[1].axles[0].tyre.friction is {0.1 - 1e-5 * TRAILER_TYRE_FZ:.6g}; must be > 0"
        ],
    ),
    "stiffness not positive at the load (axle override)": (
        [
            (
                TRACTOR_FRONT_AXLE,
                '{ x_m = 1.105, track_m = 2.6, tyres = 2, tyre = { model = "schallamach-turner", '
                'cornering_stiffness = { law = "quadratic", c1_per_rad = 5.0, c2_per_N_rad = 1.0e-3 }, '
                "friction = { mu0 = 0.9, mu1_per_N = 4.0e-6 } } }",
            )
        ],
        [
            f"units[0].axles[0]: Fz = {TRACTOR_FRONT_TYRE_FZ:.6g} N: per-tyre cornering stiffness from "
            f"units[0].axles[0].tyre.cornering_stiffness is "
            f"{5.0 * TRACTOR_FRONT_TYRE_FZ - 1e-3 * TRACTOR_FRONT_TYRE_FZ**2:.6g} N/rad; must be > 0"
        ],
    ),
}


def edited(replacements: list[tuple[str, str]]) -> str:
    text = BASE
    for old, new in replacements:
        assert text.count(old) == 1, f"case text {old!r} must occur once in BASE"
        text = text.replace(old, new)
    return text


def problem_lines(path) -> list[str]:
    with pytest.raises(InputFileError) as caught:
        load_vehicle(path)
    assert caught.value.source == str(path)
    return caught.value.lines()


def test_base_file_is_valid(write_toml):
    vehicle = load_vehicle(write_toml(BASE))
    assert [u.name for u in vehicle.units] == ["tractor", "semitrailer"]


@pytest.mark.parametrize("case", sorted(CASES))
def test_each_rule_has_its_exact_message(case, write_toml):
    replacements, expected = CASES[case]
    path = write_toml(edited(replacements))
    assert problem_lines(path) == [f"{path}: {line}" for line in expected]


def test_at_least_fifteen_distinct_rules():
    # The issue asks for one malformed file per rule, at least 15 rules.
    rules = {line.split(": ", 2)[-1].split(";")[0] for _, lines in CASES.values() for line in lines}
    assert len(rules) >= 15


def test_all_problems_are_listed_at_once(write_toml):
    text = edited(
        [
            ('name = "test rig"\n', ""),
            ("mass_kg = 7600.0", "mass_kg = nan"),
            ("tyres = 4 }", "tyres = 3 }"),
            ("yaw_inertia_kg_m2 = 450000.0\n", "yaw_inertia_kg_m2 = 450000.0\nwheelbase_m = 7.7\n"),
            ('model = "schallamach-turner"', 'model = "magic"'),
        ]
    )
    path = write_toml(text)
    assert problem_lines(path) == [
        f"{path}: {line}"
        for line in [
            "name: (missing): required key is missing",
            'tyre.model: "magic": unknown tyre model; valid: schallamach-turner',
            "units[0].mass_kg: nan: must be finite",
            "units[0].axles[1].tyres: 3: must be a positive even number (two lumped wheels of tyres/2 each)",
            "units[1].wheelbase_m: 7.7: unknown key; valid keys: axles, cm_x_m, front_hitch_carries_load, "
            "mass_kg, name, yaw_inertia_kg_m2",
        ]
    ]


def test_no_units(write_toml):
    text = BASE.split("[[units]]")[0].replace('name = "test rig"\n', 'name = "test rig"\nunits = []\n')
    path = write_toml(text)
    assert problem_lines(path) == [f"{path}: units: []: at least one unit (the towing unit) is required"]


def test_unit_that_is_not_a_table(write_toml):
    text = BASE.split("[[units]]")[0].replace('name = "test rig"\n', 'name = "test rig"\nunits = [5]\n')
    path = write_toml(text)
    assert problem_lines(path) == [f"{path}: units[0]: 5: must be a table, not an integer"]


def test_not_toml(write_toml):
    path = write_toml('name = "x"\nmass_kg = \n')
    (line,) = problem_lines(path)
    assert line.startswith(
        f"{path}: (document): (not TOML): invalid TOML: Invalid value (at line 2, column 11)"
    )


def test_missing_file(tmp_path):
    path = tmp_path / "nowhere.toml"
    assert problem_lines(path) == [
        f"{path}: (document): (unreadable): cannot read the file: No such file or directory"
    ]


def test_cli_validate_reports_every_file_and_exits_2(write_toml):
    bad = write_toml(edited([("mass_kg = 7600.0", "mass_kg = -7600.0")]), "bad.toml")
    good = write_toml(BASE, "good.toml")
    run = subprocess.run(
        [sys.executable, "-m", "combistab.scenarios", "validate", str(bad), str(good)],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 2
    assert run.stderr == f"{bad}: units[0].mass_kg: -7600.0: must be > 0\n"
    assert run.stdout.startswith(f"{good}: ok: 'test rig', 2 units, 3 axles, 14 tyres, 33000 kg")


def test_balance_is_checked_even_when_an_earlier_unit_is_broken(write_toml):
    # Unit 0 fails the schema (NaN mass); unit 1, the tail of the chain, still parses, so its
    # balance is checked too: both problems are listed at once.
    text = edited([("mass_kg = 7600.0", "mass_kg = nan"), ("cm_x_m = -6.596", "cm_x_m = 1.0")])
    path = write_toml(text)
    assert problem_lines(path) == [
        f"{path}: units[0].mass_kg: nan: must be finite",
        f"{path}: units[1].axles[0]: {TIP_AXLE_LOAD:.6g} N: computed static load must be > 0, or the unit would tip",
    ]


def test_tyres_of_standing_units_are_checked_beside_a_tipping_one(write_toml):
    # The tractor's front tyre has a friction law that is negative at its load, while the
    # semitrailer tips; the tractor still stands (its loads are positive), so both are listed.
    override = (
        '{ x_m = 1.105, track_m = 2.6, tyres = 2, tyre = { model = "schallamach-turner", '
        'cornering_stiffness = { law = "constant", value_N_per_rad = 1.5e5 }, '
        "friction = { mu0 = 0.1, mu1_per_N = 1.0e-5 } } }"
    )
    path = write_toml(edited([(TRACTOR_FRONT_AXLE, override), ("cm_x_m = -6.596", "cm_x_m = 1.0")]))
    lines = problem_lines(path)
    assert (
        lines[0]
        == f"{path}: units[1].axles[0]: {TIP_AXLE_LOAD:.6g} N: computed static load must be > 0, or the unit would tip"
    )
    assert len(lines) == 2 and lines[1].startswith(f"{path}: units[0].axles[0]: Fz = ")
    assert "per-tyre friction from units[0].axles[0].tyre.friction is" in lines[1]
