//! One module per subcommand.
pub mod cell;
pub mod collect;
pub mod inspect;
pub mod mpm_predict;
pub mod perceive;
pub mod real_check;
pub mod render;
pub mod run;
pub mod sim;
pub mod subgoals;
