//! The robot target: a NAO driven through `scripts/nao_bridge.py` (NAOqi's
//! ALMotion behind a small JSON-lines TCP protocol, `docs/robot-protocol.md`)
//! with live pad samples from the serial receiver.
//!
//! - [`protocol`]: typed messages, encoder/decoder, [`protocol::render_command`]
//!   (the exact bytes a command is sent as, for `--dry-run`).
//! - [`target`]: [`NaoTarget`], the executor's `Target` for the robot.
//! - [`pads`]: [`PadSource`] with [`SerialPads`] (receiver on a serial
//!   port) and [`ReplayPads`] (recorded samples, for tests).

pub mod pads;
pub mod protocol;
pub mod target;

pub use pads::{PadSource, ReplayPads, SerialPads};
pub use target::{BridgeInfo, DEFAULT_PORT, NaoConfig, NaoTarget, parse_addr};
