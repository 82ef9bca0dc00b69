//! Injected bugs for the tests that prove `verify` catches them: each names a defect a check
//! must detect (a wrong bound, a law with a flipped sign, a plant outside its declared box).
//!
//! In a normal build nothing here can be switched on: [`active`] is `false` and [`set`] does
//! nothing. Only the crate's own unit tests (`cfg(test)`) set a mutant, per thread; the parallel
//! case runner hands the caller's mutant to its workers, so one test's mutant never leaks into
//! another test running at the same time.

/// One injected bug.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Mutant {
    /// None: the code as written.
    #[default]
    None,
    /// The power law's ultimate bound solved from α̃x = d_max (β̃ term dropped).
    UltimateBoundWithoutBeta,
    /// The saturated law's ultimate bound taken as d_max/α̃.
    SaturatedBoundOverAlpha,
    /// The plant's spring twice as stiff as the controller and the declared box believe.
    StiffSpring,
    /// The controller's validation allowing ρ up to 1.2.
    RhoUpTo1_2,
    /// The α̃s term of the reaching law with its sign flipped (reduced loop).
    FlippedAlphaS,
    /// The closed-form reaching time 5 % too short.
    ReachingTimeShort,
    /// The robot joint's true inertia half of what the declared inertia factor box allows.
    RobotInertiaOutsideBox,
    /// The full-joint prediction's bound on |d̄_k| (d'_max and the initial kick) halved
    /// (`crate::full_joint`).
    FullJointHalfBound,
    /// The full-joint prediction's initial kick decaying with the linear lag alone (the
    /// deflection-rate filter's slower decay ignored, `crate::full_joint`).
    FullJointLagOnlyKick,
    /// The affine product without the new symbol that carries its quadratic rest
    /// (`crate::deployed::affine`).
    AffineProductWithoutRest,
    /// The affine arithmetic without its rounding terms (internal and the program's).
    AffineWithoutRounding,
    /// The deployed robot rows claiming a region of attraction of 40 mrad (10 mm for
    /// joint 3) that no analysis certified (`crate::deployed::robot_joints`).
    DeployedRegionClaimed,
    /// The f64 replay of a single-joint band exit reading the plant's own noisy encoders
    /// instead of the chosen noise sequence (`crate::deployed::theory`): the confirmation
    /// must then fail.
    DeployedTheoryReplayOwnNoise,
    /// The f64 replay of a robot counterexample (`crate::deployed::robot_proof`, and so the
    /// boundary-layer exits of `crate::deployed::robot_layer`) reading the plant's own noisy
    /// encoders instead of the chosen noise sequence: the confirmation must then fail.
    DeployedRobotReplayOwnNoise,
}

#[cfg(test)]
thread_local! {
    static ACTIVE: std::cell::Cell<Mutant> = const { std::cell::Cell::new(Mutant::None) };
}

/// Is `m` the mutant of this thread? Always false outside the crate's unit tests.
#[inline]
pub fn active(m: Mutant) -> bool {
    #[cfg(test)]
    {
        ACTIVE.with(|a| a.get() == m)
    }
    #[cfg(not(test))]
    {
        let _ = m;
        false
    }
}

/// The mutant of this thread (for handing to worker threads).
#[inline]
pub fn current() -> Mutant {
    #[cfg(test)]
    {
        ACTIVE.with(|a| a.get())
    }
    #[cfg(not(test))]
    {
        Mutant::None
    }
}

/// Set this thread's mutant (a no-op outside the crate's unit tests).
#[inline]
pub fn set(m: Mutant) {
    #[cfg(test)]
    ACTIVE.with(|a| a.set(m));
    #[cfg(not(test))]
    let _ = m;
}
