//! The SI decomposition of the unit names the FMUs of this workspace use, so that
//! `<UnitDefinitions>` can be collected automatically from the units that appear in a
//! variable table (every `<Unit>` gets its `<BaseUnit>` exponents).

use crate::description::BaseUnit;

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
