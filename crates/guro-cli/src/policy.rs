//! Scripted policies for the plain simulation (`guro sim --policy`).

use std::sync::Arc;

use clap::ValueEnum;
use guro_mpc::crawl::{CrawlConfig, ForceCrawl};
use guro_sim::{BoxError, Controller, Data, LocomotionTask, SimRng, Task, World};
use rand::{RngExt, SeedableRng};
use serde::Serialize;

/// A scripted policy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PolicyKind {
    /// Action 0: the servos hold the standing pose.
    Stand,
    /// Motors off (actuation disabled in the model): the robot collapses.
    Zero,
    /// Uniform random actions in [−1, 1], drawn from the seed.
    Random,
    /// The contact-force crawl of `guro_mpc::crawl` with its default settings: climbs the
    /// μ 0.3 incline at about 0.09 m/s.
    ForceCrawl,
}

impl PolicyKind {
    /// The name on the command line, as clap derives it, which is also the JSON name (`stand`,
    /// `zero`, `random`, `force-crawl`).
    ///
    /// # Example
    /// ```
    /// assert_eq!(guro_cli::policy::PolicyKind::ForceCrawl.name(), "force-crawl");
    /// ```
    #[must_use]
    pub fn name(self) -> String {
        self.to_possible_value().map_or_else(|| format!("{self:?}"), |v| v.get_name().to_string())
    }
}

/// A running scripted policy.
#[derive(Debug, Clone)]
pub struct Policy {
    kind: PolicyKind,
    rng: SimRng,
    crawl: Option<ForceCrawl>,
}

impl Policy {
    /// A policy of `kind` for `task` whose random stream (if any) comes from `seed`.
    ///
    /// # Errors
    /// The crawl refuses a robot model without the AlienGo's bodies or position servos.
    pub fn new(kind: PolicyKind, seed: u64, task: &Arc<LocomotionTask>) -> Result<Self, guro_mpc::MpcError> {
        let mut rng = SimRng::seed_from_u64(seed);
        rng.set_stream(u64::MAX);
        let crawl = match kind {
            PolicyKind::ForceCrawl => Some(ForceCrawl::new(Arc::clone(task), CrawlConfig::default())?),
            _ => None,
        };
        Ok(Self { kind, rng, crawl })
    }

    /// Which policy this is.
    #[must_use]
    pub fn kind(&self) -> PolicyKind {
        self.kind
    }

    /// Writes the next action for the state in `data` into `out`. (Only the crawl reads the
    /// state; it runs `mj_forward` on it, which changes no state.)
    pub fn act(&mut self, data: &mut Data, out: &mut [f64]) {
        match (self.kind, self.crawl.as_mut()) {
            (PolicyKind::ForceCrawl, Some(crawl)) => crawl.act(data, out),
            (PolicyKind::Random, _) => out.iter_mut().for_each(|a| *a = self.rng.random_range(-1.0..=1.0)),
            _ => out.iter_mut().for_each(|a| *a = 0.0),
        }
    }
}

impl Controller for Policy {
    fn act(&mut self, _task: &dyn Task, world: &mut World, action: &mut [f64]) -> Result<(), BoxError> {
        Policy::act(self, world.data_mut(), action);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_match_the_command_line_and_json() {
        for kind in PolicyKind::value_variants() {
            let cli = kind.to_possible_value().expect("no hidden variants");
            assert_eq!(kind.name(), cli.get_name());
            assert_eq!(serde_json::to_value(kind).unwrap(), kind.name().as_str());
        }
    }
}
