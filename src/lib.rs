//! padgrip: dual-arm box manipulation for small humanoids wearing compliant
//! force-sensing gripping pads (the NAO first).
//!
//! Data flows one way (see `docs/architecture.md`):
//! robot model and task → planner (direct collocation, SQP on Clarabel) →
//! plan file → executor (force, alignment and tracking control) → target
//! (simulator or robot), with pad sensing and calibration feeding the
//! controller. The CLI (`cli`) knows every module; no module depends on it.

pub mod check;
pub mod cli;
pub mod contact;
pub mod control;
pub mod digest;
pub mod exec;
pub mod io;
pub mod math;
pub mod mcap_sink;
pub mod nao;
pub mod pad;
pub mod plan;
pub mod plot;
pub mod robot;
pub mod sensing;
pub mod sim;
pub mod task;
pub mod yaml;
