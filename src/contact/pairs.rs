//! The node-to-chord pairs of a scene with their wall distances, exactly as the force
//! evaluation sees them: the same candidate rule (self-exclusion, neighbour flags), the same
//! periodic image and the same kernel ([`super::geom::node_chord`]). For diagnostics and for
//! checking the clearance of a generated turf; not on the time-stepping path.

use super::ContactConfig;
use super::list::{Layout, NeighbourList};
use crate::model::{Scene, Vec3};

/// One node-to-chord interaction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeChordPair {
    /// Tube of the node.
    pub node_tube: usize,
    /// Node index along its tube.
    pub node: usize,
    /// Tube of the segment.
    pub seg_tube: usize,
    /// Segment (element) index along its tube.
    pub seg: usize,
    /// Chord parameter of the closest point, in [0, 1].
    pub t: f64,
    /// Wall distance r = centre-line distance - D, um.
    pub wall_um: f64,
}

/// Every node-to-chord interaction of `scene` with wall distance below `max_wall_um`, in
/// node order (then segment order). The periodic cell must be at least
/// 2 (D + max_wall_um + elem_len / 2) wide (the neighbour list's condition).
pub fn node_chord_pairs(
    scene: &Scene,
    config: &ContactConfig,
    max_wall_um: f64,
) -> Vec<NodeChordPair> {
    let d = scene.params.outer_diameter_um;
    let layout = Layout::new(scene);
    let pos: Vec<Vec3> = scene
        .tubes
        .iter()
        .flat_map(|t| t.q.iter().step_by(2).copied())
        .collect();
    let mut list = NeighbourList::default();
    list.build(
        &layout,
        &pos,
        (
            scene.cell,
            d + max_wall_um,
            config.self_exclusion_um,
            config.mode,
        ),
    );
    let mut out = Vec::new();
    for (g, &a) in pos.iter().enumerate() {
        for c in list.of(g) {
            let Some((t, closest)) = c.closest(&pos, a) else {
                continue;
            };
            let wall = (a - closest).norm() - d;
            if wall < max_wall_um {
                let (nt, st) = (
                    layout.node_tube[g] as usize,
                    layout.node_tube[c.seg as usize] as usize,
                );
                out.push(NodeChordPair {
                    node_tube: nt,
                    node: g - layout.start[nt],
                    seg_tube: st,
                    seg: c.seg as usize - layout.start[st],
                    t,
                    wall_um: wall,
                });
            }
        }
    }
    out
}
