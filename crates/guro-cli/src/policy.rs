//! Scripted policies for the plain simulation (`guro sim --policy`).

use clap::ValueEnum;
use guro_sim::SimRng;
use rand::{RngExt, SeedableRng};
use serde::Serialize;

/// A scripted open-loop policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum PolicyKind {
    /// Action 0: the servos hold the standing pose.
    Stand,
    /// Motors off (actuation disabled in the model): the robot collapses.
    Zero,
    /// Uniform random actions in [−1, 1], drawn from the seed.
    Random,
}

/// A running scripted policy.
#[derive(Debug, Clone)]
pub struct Policy {
    kind: PolicyKind,
    rng: SimRng,
}

impl Policy {
    /// A policy of `kind` whose random stream (if any) comes from `seed`.
    #[must_use]
    pub fn new(kind: PolicyKind, seed: u64) -> Self {
        let mut rng = SimRng::seed_from_u64(seed);
        rng.set_stream(u64::MAX);
        Self { kind, rng }
    }

    /// Which policy this is.
    #[must_use]
    pub fn kind(&self) -> PolicyKind {
        self.kind
    }

    /// Writes the next action into `out`.
    pub fn act(&mut self, out: &mut [f64]) {
        match self.kind {
            PolicyKind::Stand | PolicyKind::Zero => out.iter_mut().for_each(|a| *a = 0.0),
            PolicyKind::Random => out.iter_mut().for_each(|a| *a = self.rng.random_range(-1.0..=1.0)),
        }
    }
}
