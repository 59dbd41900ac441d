//! Convex decomposition for the physics engine with parry's V-HACD.
//!
//! DexGraspNet 3.0 uses CoACD (concavity threshold 0.4) and discards objects needing more than
//! 200 pieces. We run V-HACD on the whole collision surface with the settings of
//! [`crate::PrepareConfig`] and refuse objects whose decomposition exceeds
//! `max_convex_pieces` pieces, the same kind of limit. Pieces are exact convex hulls of the
//! input triangles clipped to each voxel part, in the normalised frame.

use parry3d_f64::transformation::vhacd::{VHACDParameters, VHACD};
use parry3d_f64::transformation::voxelization::FillMode;

use crate::{ConvexPiece, MeshError, PrepareConfig, RawMesh};

/// Decomposes the mesh into convex pieces.
pub fn decompose(mesh: &RawMesh, cfg: &PrepareConfig) -> Result<Vec<ConvexPiece>, MeshError> {
    let params = VHACDParameters {
        resolution: cfg.vhacd_resolution,
        concavity: cfg.vhacd_concavity,
        // One more than the limit, so that a decomposition over it is seen (and refused).
        max_convex_hulls: u32::try_from(cfg.max_convex_pieces)
            .unwrap_or(u32::MAX)
            .saturating_add(1),
        fill_mode: FillMode::FloodFill { detect_cavities: false },
        ..VHACDParameters::default()
    };
    let vhacd = VHACD::decompose(&params, &mesh.vertices, &mesh.faces, true);
    let hulls = vhacd.compute_exact_convex_hulls(&mesh.vertices, &mesh.faces);
    let pieces: Vec<ConvexPiece> = hulls
        .into_iter()
        .filter(|(v, i)| v.len() >= 4 && !i.is_empty())
        .map(|(vertices, indices)| ConvexPiece { vertices, indices })
        .collect();
    if pieces.len() > cfg.max_convex_pieces {
        return Err(MeshError::TooManyConvexPieces {
            count: pieces.len(),
            limit: cfg.max_convex_pieces,
        });
    }
    tracing::debug!(pieces = pieces.len(), "convex decomposition");
    Ok(pieces)
}
