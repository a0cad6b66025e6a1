//! Cross-engine comparison by backend name: the scene built on the first two compiled
//! backends and run through [`inhand_core::comparison::compare_simulators`] (the sweep, the
//! deviations and the report live there, beside the engines' contract).

use std::io::Write;

use anyhow::{bail, Context};
use inhand_core::comparison::{compare_simulators, CompareReport, CompareSettings};
use inhand_core::Scene;

use crate::backends::{compiled_backends, factory};

/// Runs `scene` on the first two compiled backends under the scripted open/close sweep and
/// measures how far they drift apart (see [`compare_simulators`]; `series` gets the per-step
/// CSV).
pub fn compare_engines(
    scene: &Scene,
    settings: &CompareSettings,
    series: Option<&mut dyn Write>,
) -> anyhow::Result<CompareReport> {
    settings.check()?;
    let backends = compiled_backends();
    let [first, second, ..] = backends[..] else {
        bail!("compare needs two backends, but only {backends:?} is compiled in: rebuild with `--features mujoco`");
    };
    let build =
        |name: &str| factory(name)?(scene).with_context(|| format!("building the scene on {name}"));
    let sims = [build(first)?, build(second)?];
    Ok(compare_simulators(scene, sims, settings, series)?)
}
