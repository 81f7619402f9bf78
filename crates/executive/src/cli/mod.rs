//! One module per subcommand.
pub mod perceive;
