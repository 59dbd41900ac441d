//! Hands shipped with the crate, embedded from `assets/hands/`.

use std::sync::OnceLock;

use crate::{HandError, HandModel};

/// Names accepted by [`HandModel::builtin`].
pub(crate) const NAMES: &[&str] = &["shadow_right"];

/// The project's Shadow Hand description (transcribed from MuJoCo Menagerie's figures).
pub const SHADOW_RIGHT_TOML: &str = include_str!("../../../assets/hands/shadow_right.toml");

static SHADOW_RIGHT: OnceLock<Result<HandModel, HandError>> = OnceLock::new();

/// Loads (once per process) and clones a built-in hand.
pub(crate) fn load(name: &str) -> Result<HandModel, HandError> {
    match name {
        "shadow_right" => {
            SHADOW_RIGHT.get_or_init(|| HandModel::from_toml_str(SHADOW_RIGHT_TOML)).clone()
        }
        _ => Err(HandError::UnknownBuiltin { name: name.to_string(), known: NAMES.join(", ") }),
    }
}
