//! The SI decomposition of the unit names the FMUs of this workspace use, so that
//! `<UnitDefinitions>` can be collected automatically from the units that appear in a
//! variable table (every `<Unit>` gets its `<BaseUnit>` exponents).

use crate::description::{BaseUnit, DisplayUnit};

const fn base(kg: i32, m: i32, s: i32, rad: i32) -> BaseUnit {
    BaseUnit {
        kg,
        m,
        s,
        a: 0,
        k: 0,
        mol: 0,
        cd: 0,
        rad,
        factor: 1.0,
        offset: 0.0,
    }
}

/// Unit names (FMI/Modelica style: `.` for products, `/` for a quotient, trailing digits for
/// powers) and their SI base-unit exponents `(kg, m, s, rad)`.
pub const KNOWN_UNITS: &[(&str, BaseUnit)] = &[
    ("1", base(0, 0, 0, 0)),
    ("s", base(0, 0, 1, 0)),
    ("1/s", base(0, 0, -1, 0)),
    ("Hz", base(0, 0, -1, 0)),
    ("m", base(0, 1, 0, 0)),
    ("m/s", base(0, 1, -1, 0)),
    ("m/s2", base(0, 1, -2, 0)),
    ("kg", base(1, 0, 0, 0)),
    ("kg.m2", base(1, 2, 0, 0)),
    ("N", base(1, 1, -2, 0)),
    ("N/m", base(1, 0, -2, 0)),
    ("N.s/m", base(1, 0, -1, 0)),
    ("N.m", base(1, 2, -2, 0)),
    ("J", base(1, 2, -2, 0)),
    ("rad", base(0, 0, 0, 1)),
    ("1/rad", base(0, 0, 0, -1)),
    ("rad/s", base(0, 0, -1, 1)),
    ("rad/s2", base(0, 0, -2, 1)),
    ("N.m/rad", base(1, 2, -2, -1)),
    ("N.m/rad2", base(1, 2, -2, -2)),
    ("N.m/rad3", base(1, 2, -2, -3)),
    ("N.m.s/rad", base(1, 2, -1, -1)),
    ("N.m.s2/rad", base(1, 2, 0, -1)),
    ("1/s2", base(0, 0, -2, 0)),
];

/// The base-unit decomposition of a known unit name.
pub fn base_unit_of(name: &str) -> Option<BaseUnit> {
    KNOWN_UNITS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, b)| *b)
}

/// The display units (FMI 2.0 §2.2.2 `<DisplayUnit>`) a variable of the table may declare:
/// `(unit, display unit, factor, offset)`, the value shown being `factor * value + offset`.
/// Angles in degrees (factor 180/π), lengths in millimetres.
pub const KNOWN_DISPLAY_UNITS: &[(&str, &str, f64, f64)] = &[
    ("rad", "deg", 180.0 / std::f64::consts::PI, 0.0),
    ("rad/s", "deg/s", 180.0 / std::f64::consts::PI, 0.0),
    ("rad/s2", "deg/s2", 180.0 / std::f64::consts::PI, 0.0),
    ("m", "mm", 1000.0, 0.0),
    ("m/s", "mm/s", 1000.0, 0.0),
];

/// The display unit `display` of the unit `unit`, if it is one of [`KNOWN_DISPLAY_UNITS`].
pub fn display_unit_of(unit: &str, display: &str) -> Option<DisplayUnit> {
    KNOWN_DISPLAY_UNITS
        .iter()
        .find(|(u, d, _, _)| *u == unit && *d == display)
        .map(|&(_, d, factor, offset)| DisplayUnit {
            name: d.to_string(),
            factor,
            offset,
        })
}
