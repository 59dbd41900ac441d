//! Object preparation for dexgrasp: everything the synthesis and validation stages need to know
//! about an object, computed once.
//!
//! 1. [`load_object`] reads a mesh (OBJ with `g`/`o` groups, glTF/GLB nodes, STL, PLY, sniffed by
//!    content) or an object manifest, applies optional SAMesh per-face labels guarded by a
//!    face-order checksum, validates it and applies the safe repairs, reporting each one.
//! 2. [`prepare`] normalises it (DexGraspNet 3.0: bounding-box diagonal clipped into
//!    [0.20, 0.50] m, `p_norm = scale · p_raw + translation`), builds a watertight collision
//!    surface (the input itself, or a winding-number voxel remesh), a convex decomposition
//!    (V-HACD), per-part minimum-volume boxes and categories (DexVLG's four rules), area-weighted
//!    surface samples and a cached signed-distance grid.
//! 3. [`PreparedObject`] answers distance queries: exact signed distance, closest point (whole
//!    object or one part), nearest part; [`SdfGrid`] the fast interpolated version.
//!
//! **Sign convention: signed distances are positive outside the object and negative inside,
//! in metres, everywhere in this crate.**
//!
//! Geometry code here does no I/O except in [`load_object`] and [`examples::write_examples`].

mod accel;
pub mod category;
pub mod decompose;
mod error;
pub mod examples;
mod load;
pub mod obb;
mod prepare;
mod prepared;
mod raw;
pub mod remesh;
pub mod sample;
mod sdf_grid;
pub mod shapes;
pub mod topology;
pub mod winding;

pub use error::MeshError;
pub use load::{
    load_object, object_manifest_in, Format, LoadOptions, LoadedObject, Manifest, PartSource,
    MAX_FILE_BYTES, OBJECT_MANIFESTS, SINGLE_PART_NAME,
};
pub use prepare::{
    normalisation, prepare, PrepareConfig, MAX_CONVEX_PIECES, MAX_DIAGONAL, MAX_SAMPLES_PER_PART,
    MAX_SDF_NODES, MIN_DIAGONAL,
};
pub use prepared::{
    ClosestPoint, ConvexPiece, Obb, Part, PartCategory, PreparedObject, SurfaceSample, Transform,
    PART_GRID_BAND,
};
pub use raw::{RawMesh, Repair};
pub use sdf_grid::SdfGrid;

/// Loads and prepares an object in one call.
pub fn load_and_prepare(
    path: &std::path::Path,
    load: &LoadOptions,
    cfg: &PrepareConfig,
) -> Result<PreparedObject, MeshError> {
    prepare(load_object(path, load)?, cfg)
}
