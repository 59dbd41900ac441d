//! One module per subcommand.

pub mod coordinator;
pub mod export;
pub mod grasps;
pub mod hand;
pub mod inspect;
pub mod status;
pub mod submit;
pub mod synth;
pub mod validate;
pub mod worker;
