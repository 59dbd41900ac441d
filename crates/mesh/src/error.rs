//! The crate's error type: one variant per kind of bad input, each message with a hint.

use std::path::PathBuf;

/// Everything that can go wrong while loading or preparing an object.
///
/// Bad input is always reported through one of these variants, never through a panic.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The file does not exist.
    #[error("{path}: no such file (hint: check the path; relative paths in a manifest are relative to the manifest)")]
    NotFound {
        /// The missing file.
        path: PathBuf,
    },
    /// The file exists but could not be read.
    ///
    /// The I/O error is part of the message and not also the error's `source()`, so that a
    /// printed error chain (`{:#}`) names it once.
    #[error("{path}: cannot read: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        error: std::io::Error,
    },
    /// A mesh was required ([`crate::LoadOptions::mesh_only`]) and an object manifest or
    /// object folder was given.
    #[error("{path}: is an object manifest where only a mesh file is accepted (hint: give the mesh file itself, with the manifest's category, parts and size as options)")]
    NotAMesh {
        /// The manifest or folder.
        path: PathBuf,
    },
    /// A folder was given that holds no object manifest.
    #[error("{path}: is a folder without an object manifest (hint: pass the object's mesh file or manifest, or a folder holding object.toml or object.json; `dexgrasp submit` takes folders of objects)")]
    NotAnObjectFolder {
        /// The folder.
        path: PathBuf,
    },
    /// The path is not a regular file (a device, a pipe, a socket).
    #[error(
        "{path}: is not a regular file (hint: only regular files are read, since a device, pipe \
         or socket could be read without end)"
    )]
    NotAFile {
        /// The path.
        path: PathBuf,
    },
    /// The file is larger than the loader reads ([`crate::MAX_FILE_BYTES`]).
    #[error("{path}: the file has {bytes} bytes, more than the {limit} the loader reads (hint: decimate the mesh or store it in a binary format)")]
    FileTooLarge {
        /// The file.
        path: PathBuf,
        /// Its size, bytes.
        bytes: u64,
        /// The limit, bytes.
        limit: u64,
    },
    /// The file is empty.
    #[error("{path}: the file is empty (hint: re-export the mesh; a zero-byte file usually means an interrupted copy)")]
    EmptyFile {
        /// The empty file.
        path: PathBuf,
    },
    /// The content is not any format dexgrasp reads.
    #[error("{path}: unrecognised file content (hint: dexgrasp reads OBJ, STL, PLY, glTF/GLB meshes and JSON/TOML object manifests)")]
    UnrecognisedFormat {
        /// The file.
        path: PathBuf,
    },
    /// The content is a known format, but not the one the extension says.
    #[error("{path}: the extension says {extension} but the content is {detected} (hint: rename the file to .{detected_extension})")]
    FormatMismatch {
        /// The file.
        path: PathBuf,
        /// The format implied by the extension.
        extension: String,
        /// The format found in the content.
        detected: String,
        /// The extension that would match the content.
        detected_extension: String,
    },
    /// The file claims a format but could not be parsed as it.
    #[error("{path}: invalid {format}: {message} (hint: open the file in a mesh viewer and re-export it)")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The format being parsed.
        format: String,
        /// What the parser reported.
        message: String,
    },
    /// An object manifest is malformed.
    #[error("{path}: invalid object manifest: {message} (hint: see docs/objects.md for the manifest format)")]
    Manifest {
        /// The manifest.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The mesh has no vertices or no faces at all.
    #[error("the mesh has no faces (hint: a point cloud or a line drawing cannot be grasped; export the surface)")]
    NoFaces,
    /// A vertex coordinate is NaN or infinite.
    #[error("vertex {vertex} has a non-finite coordinate ({value}) (hint: the exporter wrote NaN/inf; fix or re-export the mesh)")]
    NonFiniteCoordinate {
        /// Index of the vertex.
        vertex: usize,
        /// The offending value.
        value: f64,
    },
    /// A face refers to a vertex that does not exist.
    #[error("face {face} refers to vertex {index} but the mesh has {vertex_count} vertices (hint: the index buffer is corrupt or was written for another vertex buffer)")]
    IndexOutOfRange {
        /// Index of the face.
        face: usize,
        /// The out-of-range vertex index.
        index: u64,
        /// Number of vertices in the mesh.
        vertex_count: usize,
    },
    /// The mesh is larger than the configured limit.
    #[error("the mesh has at least {count} {what}, more than the limit of {limit} (hint: decimate the mesh or raise the limit in the load options)")]
    TooLarge {
        /// "vertices" or "faces".
        what: &'static str,
        /// How many the mesh has, or (where reading stopped at the limit) how many were read.
        count: usize,
        /// The configured limit.
        limit: usize,
    },
    /// The mesh has more parts than the configured limit.
    #[error("the mesh has at least {count} parts, more than the limit of {limit} (hint: merge its groups into the parts worth grasping, load it as one part with `[parts] source = \"single\"`, or raise the limit in the load options)")]
    TooManyParts {
        /// How many parts the mesh has, or (where reading stopped at the limit on group names)
        /// how many names were read.
        count: usize,
        /// The configured limit.
        limit: usize,
    },
    /// A named part has no (non-degenerate) face.
    #[error("part {name:?} has no faces (hint: remove the empty group/label or give it geometry)")]
    EmptyPart {
        /// Name of the empty part.
        name: String,
    },
    /// The surface encloses no volume: every vertex lies on one plane (or line), so there is
    /// no solid to simulate.
    #[error("the mesh encloses no volume ({volume:.3e} m³ within a {diagonal:.3} m bounding-box diagonal: its vertices lie on one plane) (hint: export the solid object, not a flattened or 2-D drawing of it)")]
    NoVolume {
        /// Enclosed volume after normalisation, m³.
        volume: f64,
        /// Bounding-box diagonal after normalisation, m.
        diagonal: f64,
    },
    /// The input was not watertight and its rebuilt surface kept no face of this part.
    #[error("part {name:?} has no surface left after the mesh was rebuilt as a watertight surface at {resolution} voxels across (hint: the part is thinner than a voxel; make the mesh watertight so it needs no rebuild, or raise `remesh_resolution`)")]
    PartLostInRemesh {
        /// Name of the lost part.
        name: String,
        /// Voxels across the rebuild's grid (`PrepareConfig::remesh_resolution`).
        resolution: usize,
    },
    /// The per-face labels do not cover the faces one to one.
    #[error("the labels give {labels} faces but the mesh has {faces} (hint: the labels were made for a different mesh; regenerate them)")]
    LabelCountMismatch {
        /// Number of labelled faces.
        labels: usize,
        /// Number of faces in the mesh.
        faces: usize,
    },
    /// The labels were made for a mesh with another face order.
    #[error("the labels were made for face order {expected} but this mesh has {actual} (hint: the mesh was re-ordered or re-exported after labelling; regenerate the labels)")]
    LabelChecksumMismatch {
        /// The checksum stored with the labels.
        expected: String,
        /// The checksum of this mesh's face index buffer.
        actual: String,
    },
    /// A labels file is malformed.
    #[error("{path}: invalid labels: {message} (hint: labels are a JSON object {{\"0\": 3, \"1\": 3, ...}} with one entry per face, names a JSON object {{\"3\": \"handle\", ...}})")]
    Labels {
        /// The labels or names file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// Only one of `--labels` and `--part-names` was given.
    #[error("per-face labels need both a labels file and a part-names file (hint: pass both --labels and --part-names)")]
    LabelsWithoutNames,
    /// The mesh is degenerate as a whole (zero extent).
    #[error(
        "the mesh has zero extent (hint: all vertices coincide; the file is probably corrupt)"
    )]
    ZeroExtent,
    /// The mesh's extent is outside what can be normalised without overflow or underflow.
    #[error("the mesh spans {extent:e} m along its longest side, outside the {min:e} to {max:e} m that can be normalised (hint: the coordinates are corrupt or in a wildly wrong unit)", min = crate::raw::MIN_EXTENT, max = crate::raw::MAX_EXTENT)]
    ExtentOutOfRange {
        /// The longest side of the bounding box, m (infinite when it overflows).
        extent: f64,
    },
    /// Convex decomposition needed more pieces than allowed.
    #[error("convex decomposition needs {count} pieces, more than the limit of {limit} (hint: the object is too intricate for simulation; simplify it or raise `max_convex_pieces`)")]
    TooManyConvexPieces {
        /// Pieces produced.
        count: usize,
        /// The configured limit.
        limit: usize,
    },
    /// A preparation setting is out of its valid range.
    #[error("invalid preparation config: {0} (hint: see PrepareConfig's documentation for valid ranges)")]
    Config(String),
    /// A prepared-object artifact could not be decoded.
    #[error("cannot decode prepared object: {0} (hint: the artifact is corrupt or was written by an incompatible dexgrasp version; prepare the object again)")]
    Decode(String),
}
