//! The planner: direct-collocation trajectory optimisation of the two arms
//! holding a box, solved by trust-region SQP on Clarabel.

pub mod collocation;
pub mod sqp;
