//! The executor: Algorithm 1 of the paper (approach, squeeze, track the
//! plan segment by segment) closing the hybrid position-alignment-force
//! loop on a [`target::Target`].

pub mod target;
