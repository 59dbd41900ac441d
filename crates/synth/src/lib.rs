//! Part-aware grasp synthesis for dexgrasp (DexVLG paper §4.3 and appendices A, C, D, as
//! DexGraspNet 3.0 does it): part-aware initial poses ([`init`]), the grasp energies with
//! analytic gradients ([`energy`], [`problem`]), and a batched, deterministic optimiser
//! ([`optim`], [`synthesize()`]).
//!
//! ```no_run
//! use dexgrasp_hand::{HandModel, Style};
//! # fn demo(object: &dexgrasp_mesh::PreparedObject) -> Result<(), dexgrasp_synth::SynthError> {
//! let hand = HandModel::builtin("shadow_right").expect("built-in hand");
//! let config = dexgrasp_synth::SynthConfig::default();
//! let part = object.part_index("handle").expect("a handle");
//! let candidates = dexgrasp_synth::synthesize(object, &hand, part, Style::Wrap, 0..100, 7, &config)?;
//! let record = dexgrasp_synth::candidate_record(object, &hand, part, Style::Wrap, 7, &config, &candidates[0]);
//! # let _ = record; Ok(()) }
//! ```
//!
//! This crate knows nothing of job queues, gRPC or SQL; it does no I/O.
//!
//! **Speed**, on a 2-core AMD EPYC of CPU family 26 (Zen 5), both cores: one energy + gradient
//! evaluation of a wrap on the mug's handle takes 8.8 µs along a real optimisation (pinch 5.5 µs;
//! `cargo bench -p dexgrasp-synth --bench energy`), and `dexgrasp synth
//! examples/objects/hammer/object.toml --part handle --style wrap --out FILE` optimises the
//! default 5 000 initial poses at the default 700 iterations in 14.9 s, 336 candidates per
//! second (mug body pinches: 439 per second), against the 49.8 grasps per second BODex reports
//! on an RTX 3090. Validation, not synthesis, bounds a data run: `dexgrasp bench` validates
//! 20 candidates per second on the same host. On a 2-core EPYC of family 25 the wrap evaluation
//! takes 15.4 µs and the hammer-handle run 30–35 s (142–169 candidates per second, as the host
//! drifted between runs).

pub mod config;
pub mod energy;
mod error;
pub mod init;
pub mod optim;
pub mod problem;
pub mod quality;
mod record;
pub mod rng;
mod synthesize;

pub use config::{SynthConfig, DEFAULT_INITS};
pub use error::SynthError;
pub use problem::{EnergyTerms, GraspProblem, ObjectField, SelfCollisionGroups, TargetDistance};
pub use record::candidate_record;
pub use synthesize::{synthesize, to_pose, to_state, Candidate, SynthSetup};
