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
