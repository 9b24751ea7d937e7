//! The planner: direct-collocation trajectory optimisation of the two arms
//! holding a box, solved by trust-region SQP on Clarabel.

mod banded;
mod checks;
pub mod collocation;
pub mod diff;
pub mod file;
pub mod mcap;
pub mod nullspace;
pub mod planner;
pub mod sqp;
pub mod twist;
