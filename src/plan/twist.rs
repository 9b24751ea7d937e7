//! The pads' relative twist a plan asks for (docs/planner.md#relative-pad-twist).
//!
//! A rigid box gripped between the pads keeps the pads' relative pose
//! fixed. Each pad sits on a universal joint that tilts (±25°) but does not
//! spin, so a change of the right pad's rotation relative to the left one
//! about the pad normal cannot be taken up by the mounts: the box has to
//! turn on a pad face by that angle. `normal` mode lets each pad spin about
//! its own normal independently, so its plans can ask for that; `rigid` and
//! `exact` hold it at zero on every node.

use nalgebra::UnitQuaternion;

use super::file::{Node, Segment};
use crate::math::swing_twist_z;
use crate::task::DEFAULT_MAX_PAD_TWIST_DEG as FOLLOWABLE_DEG;

/// The right pad's rotation relative to the left one at a node, against its
/// value at the first node (the grasp), split into the twist about the
/// right pad's normal (signed) and the rest (the swing, ≥ 0), rad.
///
/// With `rel = q_L⁻¹ q_R` (the right pad in the left pad's frame), the
/// change since the grasp in the right pad's frame is `rel₀⁻¹ rel`.
pub fn relative(first: &Node, node: &Node) -> (f64, f64) {
    let rel = |n: &Node| {
        let l = n.left_pad.to_isometry().rotation;
        let r = n.right_pad.to_isometry().rotation;
        l.inverse() * r
    };
    let dq: UnitQuaternion<f64> = rel(first).inverse() * rel(node);
    swing_twist_z(&dq)
}

/// |twist| at every node, deg (see [`relative`]).
pub fn twist_deg(nodes: &[Node]) -> Vec<f64> {
    nodes
        .iter()
        .map(|n| relative(&nodes[0], n).0.abs().to_degrees())
        .collect()
}

/// The largest of `twist_deg`: (node index, 0-based, and the angle); the
/// first node on a tie.
fn largest(twist_deg: &[f64]) -> (usize, f64) {
    twist_deg
        .iter()
        .enumerate()
        .fold((0, 0.0), |m, (k, &d)| if d > m.1 { (k, d) } else { m })
}

/// Fill each segment's `pad_twist_deg` (the larger |twist| of its two
/// nodes, deg) and refuse the plan when the largest exceeds `limit_deg`.
/// The error names the node (1-based) and the angle.
pub fn apply(nodes: &[Node], segments: &mut [Segment], limit_deg: f64) -> Result<(), String> {
    let twist_deg = twist_deg(nodes);
    for s in segments.iter_mut() {
        s.pad_twist_deg = Some(twist_deg[s.from].max(twist_deg[s.to]));
    }
    let (k, deg) = largest(&twist_deg);
    if deg > limit_deg {
        return Err(format!(
            "constraints.max_pad_twist_deg: the plan turns the right pad by {deg:.1}° about its \
             normal relative to the left pad at node {} (limit {limit_deg}°); the pads' mounts \
             tilt but do not spin, so the box would have to turn by that much on a pad face\n  \
             use mode `rigid`, which holds the pads' relative pose, or accept the twist by \
             raising constraints.max_pad_twist_deg (docs/planner.md#relative-pad-twist)",
            k + 1
        ));
    }
    Ok(())
}

/// What the executor says before any motion when the plan twists the pads
/// beyond [`FOLLOWABLE_DEG`] (measured from the node poses, so plans written
/// before `pad_twist_deg` was reported are covered too); `None` otherwise.
pub fn preflight_note(nodes: &[Node]) -> Option<String> {
    let (k, deg) = largest(&twist_deg(nodes));
    (deg > FOLLOWABLE_DEG).then(|| {
        format!(
            "note: this plan turns the right pad by {deg:.1}° about its normal relative to the \
             left pad (node {}); the mounts tilt but do not spin, so expect the box to turn by \
             about that much on the pad faces (docs/planner.md#relative-pad-twist)",
            k + 1
        )
    })
}
