//! A deterministic, in-house mutation fuzzer for every file and text reader a user feeds:
//! URDF, OBJ/STL meshes, config files and `--set` overrides, checkpoints, state banks and the
//! object cache.
//!
//! Each [`Target`] has a harness: seed inputs built from the project's own writers (URDF
//! export of the hand, `write_obj`/`write_stl_binary`, saved checkpoints and banks, cache
//! entries, the shipped configs and every `--set` key), a dictionary of tokens (`NaN`,
//! `1e300`, `-1`, `""`, deep nesting, format keywords) and a function that calls the reader
//! and the steps a user's input goes through next. Inputs are mutated by a seeded ChaCha8
//! stream (bit flips, byte sets, interesting integers, deletions, duplications, truncation,
//! token insertion, number replacement, splicing with other corpus entries), so a run is
//! reproducible from `(target, seed, number of inputs)`. Inputs that load, and inputs that
//! fail with an error message not seen before, join the corpus (a cheap stand-in for coverage
//! feedback).
//!
//! Every call runs inside [`std::panic::catch_unwind`]; a panic is counted and its input kept.
//! Round-trip checks (a loaded bank saved and loaded again, a cache entry read back, an OBJ
//! written and read back, a config serialized and read back) count inputs whose data would
//! be lost as `lost`. Aborts (stack overflow, out of memory) cannot be caught: the readers
//! bound their sizes and nesting so that none can happen.

use std::cell::RefCell;
use std::collections::HashSet;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::Once;
use std::time::{Duration, Instant};

use inhand_assets::mjcf::scene_to_mjcf;
use inhand_assets::objects::cache::{Decoder, DiskCache, Encoder};
use inhand_assets::objects::mesh_io::{parse_obj, parse_stl, write_obj, write_stl_binary};
use inhand_assets::scenes::{hand_scene, HandSceneConfig};
use inhand_assets::urdf::{
    cylinder_hull, scene_from_urdf, scene_to_urdf, MeshLoader, UrdfImportOptions,
};
use inhand_assets::{scene_from_mjcf, MjcfImportOptions};
use inhand_core::env::VecEnv as _;
use inhand_core::geometry::TriMesh;
use inhand_core::layout::ModelLayout;
use inhand_core::math::Pose;
use inhand_core::scene::ConvexMesh;
use inhand_learners::checkpoint::{self, load_agent, load_optimizer, read_meta, sha256_hex};
use inhand_learners::config::{parse_config_text, TASK_TABLE};
use inhand_learners::runner::{Learner, SaveContext};
use inhand_learners::{Config, Device, Ppo};
use inhand_tasks::pendulum::PendulumVecEnv;
use inhand_tasks::state_bank::{BankState, StateBank};
use inhand_tasks::{TaskConfig, TaskKind};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Largest input a mutation may produce, bytes.
pub const MAX_INPUT_BYTES: usize = 1 << 20;
/// Most corpus entries kept per target.
const MAX_CORPUS: usize = 512;

/// A reader under test.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Target {
    /// The URDF importer.
    Urdf,
    /// The MJCF importer.
    Mjcf,
    /// The OBJ/STL mesh readers.
    Mesh,
    /// Config files (TOML/JSON) and `--set` overrides.
    Config,
    /// Checkpoint directories (`config.json` and the safetensors files).
    Checkpoint,
    /// State bank files.
    Bank,
    /// Object-cache payloads (`objects::cache::Decoder`).
    Cache,
}

impl Target {
    /// Every target, in the order runs visit them.
    pub const ALL: [Target; 7] = [
        Target::Urdf,
        Target::Mjcf,
        Target::Mesh,
        Target::Config,
        Target::Checkpoint,
        Target::Bank,
        Target::Cache,
    ];

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Target::Urdf => "urdf",
            Target::Mjcf => "mjcf",
            Target::Mesh => "mesh",
            Target::Config => "config",
            Target::Checkpoint => "checkpoint",
            Target::Bank => "bank",
            Target::Cache => "cache",
        }
    }

    /// The target with this command-line name.
    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.name() == name)
    }
}

impl std::fmt::Display for Target {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What one input did.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// The reader accepted it (and every round trip kept its data).
    Ok,
    /// The reader refused it with a typed error (the message).
    Error(String),
    /// Accepted, but a round trip changed or dropped data.
    Lost(String),
    /// The reader panicked (message and location).
    Panic(String),
}

/// Counters of one target.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Counters {
    /// Inputs run.
    pub inputs: u64,
    /// Inputs accepted.
    pub ok: u64,
    /// Inputs refused with a typed error.
    pub errors: u64,
    /// Inputs whose round trip changed or dropped data.
    pub lost: u64,
    /// Inputs that panicked.
    pub panics: u64,
    /// Distinct error messages (digits stripped), a rough measure of the paths reached.
    pub distinct_errors: usize,
    /// Inputs kept in the mutation corpus.
    pub corpus: usize,
    /// Slowest single input, s.
    pub slowest_s: f64,
}

/// A panicking (or data-losing) input.
#[derive(Clone, Debug)]
pub struct Finding {
    /// What the input did.
    pub outcome: Outcome,
    /// The input bytes.
    pub input: Vec<u8>,
    /// Where it was saved (with `save_crashes`).
    pub saved: Option<PathBuf>,
}

/// The result of fuzzing one target.
#[derive(Clone, Debug)]
pub struct TargetReport {
    /// The target fuzzed.
    pub target: Target,
    /// Its counters.
    pub counters: Counters,
    /// The first panicking input and the first data-losing input.
    pub findings: Vec<Finding>,
    /// Wall time spent on the target, s.
    pub wall_s: f64,
}

/// How long to fuzz a target.
#[derive(Clone, Copy, Debug)]
pub enum Budget {
    /// Run this many inputs.
    Inputs(u64),
    /// Run for this long.
    Time(Duration),
}

/// Settings of a run.
#[derive(Clone, Debug)]
pub struct FuzzOptions {
    /// Seed of input generation and mutation.
    pub seed: u64,
    /// How long to fuzz each target.
    pub budget: Budget,
    /// Folder for the first panicking / data-losing input of each target.
    pub save_crashes: Option<PathBuf>,
    /// Scratch folder for the file-based readers (created; removed at the end).
    pub scratch: PathBuf,
}

thread_local! {
    static CAPTURE: RefCell<Option<Option<String>>> = const { RefCell::new(None) };
}

/// Installs (once) a panic hook that records the message of panics inside [`call`] on this
/// thread instead of printing them, and forwards every other panic to the previous hook.
fn install_hook() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            let captured = CAPTURE.with(|c| {
                let mut c = c.borrow_mut();
                match c.as_mut() {
                    Some(slot) => {
                        let payload = info
                            .payload()
                            .downcast_ref::<&str>()
                            .map(|s| s.to_string())
                            .or_else(|| info.payload().downcast_ref::<String>().cloned())
                            .unwrap_or_else(|| "(non-string panic payload)".into());
                        let at = info
                            .location()
                            .map(|l| format!(" at {}:{}:{}", l.file(), l.line(), l.column()))
                            .unwrap_or_default();
                        *slot = Some(format!("{payload}{at}"));
                        true
                    }
                    None => false,
                }
            });
            if !captured {
                previous(info);
            }
        }));
    });
}

/// Runs `f` with panics caught and recorded.
fn call(f: impl FnOnce() -> Outcome) -> Outcome {
    install_hook();
    CAPTURE.with(|c| *c.borrow_mut() = Some(None));
    let result = catch_unwind(AssertUnwindSafe(f));
    let message = CAPTURE.with(|c| c.borrow_mut().take()).flatten();
    match result {
        Ok(outcome) => outcome,
        Err(_) => Outcome::Panic(message.unwrap_or_else(|| "panic".into())),
    }
}

/// A reader with its seeds.
trait Harness {
    fn seeds(&self) -> Vec<Vec<u8>>;
    /// Tokens specific to the format (the common ones are added).
    fn tokens(&self) -> Vec<Vec<u8>>;
    fn run(&mut self, input: &[u8]) -> Outcome;
}

fn err(e: impl std::fmt::Display) -> Outcome {
    Outcome::Error(e.to_string())
}

macro_rules! attempt {
    ($e:expr) => {
        match $e {
            Ok(v) => v,
            Err(e) => return err(e),
        }
    };
}

/// Text of an input (readers of text see what a lossy UTF-8 read would give them).
fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn tagged(tag: u8, body: impl AsRef<[u8]>) -> Vec<u8> {
    let mut v = vec![tag];
    v.extend_from_slice(body.as_ref());
    v
}

fn split_tag(input: &[u8]) -> (u8, &[u8]) {
    match input.split_first() {
        Some((&t, rest)) => (t, rest),
        None => (0, &[]),
    }
}

/// The kind of an error message: digits and quoted parts (names, values from the input)
/// removed, so `line 3: bad coordinate `x`` and `line 4: bad coordinate `y`` are one kind.
fn error_class(message: &str) -> String {
    let mut out = String::new();
    let mut quote: Option<char> = None;
    for c in message.chars() {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None if matches!(c, '`' | '"') => quote = Some(c),
            None if c.is_ascii_digit() => {}
            None => out.push(c),
        }
        if out.len() >= 80 {
            break;
        }
    }
    out
}

fn make_harness(target: Target, scratch: &Path) -> Result<Box<dyn Harness>, String> {
    Ok(match target {
        Target::Urdf => Box::new(UrdfHarness::new()),
        Target::Mjcf => Box::new(MjcfHarness::new()),
        Target::Mesh => Box::new(MeshHarness),
        Target::Config => Box::new(ConfigHarness),
        Target::Checkpoint => Box::new(CheckpointHarness::new(scratch)?),
        Target::Bank => Box::new(BankHarness::new()),
        Target::Cache => Box::new(CacheHarness::new(scratch)?),
    })
}

/// Runs one input of a target (what `--replay` and the regression tests use).
pub fn replay(target: Target, input: &[u8], scratch: &Path) -> Result<Outcome, String> {
    std::fs::create_dir_all(scratch).map_err(|e| format!("{}: {e}", scratch.display()))?;
    let mut harness = make_harness(target, scratch)?;
    Ok(call(|| harness.run(input)))
}

/// The seed inputs of a target (the valid files the mutations start from).
pub fn seeds(target: Target, scratch: &Path) -> Result<Vec<Vec<u8>>, String> {
    std::fs::create_dir_all(scratch).map_err(|e| format!("{}: {e}", scratch.display()))?;
    Ok(make_harness(target, scratch)?.seeds())
}

/// Fuzzes one target.
pub fn fuzz_target(target: Target, options: &FuzzOptions) -> Result<TargetReport, String> {
    let start = Instant::now();
    let scratch = options.scratch.join(target.name());
    std::fs::create_dir_all(&scratch).map_err(|e| format!("{}: {e}", scratch.display()))?;
    let mut harness = make_harness(target, &scratch)?;
    let mut corpus = harness.seeds();
    let mut tokens = common_tokens();
    tokens.extend(harness.tokens());
    let salt = target as u64 + 1;
    let mut mutator = Mutator {
        rng: ChaCha8Rng::seed_from_u64(options.seed ^ salt.wrapping_mul(0x9e37_79b9_7f4a_7c15)),
        tokens,
    };
    let mut counters = Counters::default();
    let mut classes = HashSet::new();
    let mut findings: Vec<Finding> = Vec::new();
    let mut index = 0u64;
    loop {
        let done = match options.budget {
            Budget::Inputs(n) => counters.inputs >= n,
            Budget::Time(d) => start.elapsed() >= d,
        };
        if done {
            break;
        }
        // Every seed once as it is, then mutations of corpus entries.
        let input = if (index as usize) < corpus.len() && index < 64 {
            corpus[index as usize].clone()
        } else {
            let base = corpus[mutator.rng.gen_range(0..corpus.len())].clone();
            mutator.mutate(&base, &corpus)
        };
        index += 1;
        let t0 = Instant::now();
        let outcome = call(|| harness.run(&input));
        counters.slowest_s = counters.slowest_s.max(t0.elapsed().as_secs_f64());
        counters.inputs += 1;
        let keep = match &outcome {
            Outcome::Ok => {
                counters.ok += 1;
                true
            }
            Outcome::Error(message) => {
                counters.errors += 1;
                classes.len() < 100_000 && classes.insert(error_class(message))
            }
            Outcome::Lost(_) | Outcome::Panic(_) => {
                let panic = matches!(outcome, Outcome::Panic(_));
                if panic {
                    counters.panics += 1;
                } else {
                    counters.lost += 1;
                }
                let first = !findings
                    .iter()
                    .any(|f| matches!(f.outcome, Outcome::Panic(_)) == panic);
                if first {
                    let saved = match &options.save_crashes {
                        Some(dir) => {
                            let kind = if panic { "panic" } else { "lost" };
                            let path =
                                dir.join(format!("{target}-{kind}-seed{}.bin", options.seed));
                            std::fs::create_dir_all(dir)
                                .and_then(|()| std::fs::write(&path, &input))
                                .map_err(|e| format!("{}: {e}", path.display()))?;
                            Some(path)
                        }
                        None => None,
                    };
                    findings.push(Finding {
                        outcome: outcome.clone(),
                        input: input.clone(),
                        saved,
                    });
                }
                false
            }
        };
        if keep && input.len() <= 256 * 1024 {
            if corpus.len() < MAX_CORPUS {
                corpus.push(input);
            } else {
                let i = mutator.rng.gen_range(0..corpus.len());
                corpus[i] = input;
            }
        }
    }
    counters.distinct_errors = classes.len();
    counters.corpus = corpus.len();
    let _ = std::fs::remove_dir_all(&scratch);
    Ok(TargetReport {
        target,
        counters,
        findings,
        wall_s: start.elapsed().as_secs_f64(),
    })
}

mod files;
mod mutator;
mod state;
use files::{CacheHarness, MeshHarness, MjcfHarness, UrdfHarness};
use mutator::{common_tokens, Mutator};
use state::{BankHarness, CheckpointHarness, ConfigHarness};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn panics_are_caught_and_named() {
        let outcome = call(|| panic!("boom {}", 3));
        match outcome {
            Outcome::Panic(m) => assert!(m.starts_with("boom 3 at "), "{m}"),
            other => panic!("{other:?}"),
        }
        assert_eq!(call(|| Outcome::Ok), Outcome::Ok);
    }
}
