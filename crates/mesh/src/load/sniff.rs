//! Recognising a file's format from its content, and checking it against the extension.

use std::path::Path;

use crate::MeshError;

/// A file format dexgrasp reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Wavefront OBJ (text).
    Obj,
    /// STL, binary or ASCII.
    Stl,
    /// PLY, binary or ASCII.
    Ply,
    /// glTF 2.0 JSON.
    Gltf,
    /// glTF 2.0 binary container.
    Glb,
    /// A JSON document that is not glTF (an object manifest).
    Json,
    /// A TOML document (an object manifest).
    Toml,
}

impl Format {
    /// Human name of the format.
    pub fn name(self) -> &'static str {
        match self {
            Format::Obj => "OBJ",
            Format::Stl => "STL",
            Format::Ply => "PLY",
            Format::Gltf => "glTF",
            Format::Glb => "GLB",
            Format::Json => "JSON",
            Format::Toml => "TOML",
        }
    }

    /// The usual file extension.
    pub fn extension(self) -> &'static str {
        match self {
            Format::Obj => "obj",
            Format::Stl => "stl",
            Format::Ply => "ply",
            Format::Gltf => "gltf",
            Format::Glb => "glb",
            Format::Json => "json",
            Format::Toml => "toml",
        }
    }

    /// The format an extension names, if dexgrasp knows it.
    pub fn from_extension(ext: &str) -> Option<Format> {
        Some(match ext.to_ascii_lowercase().as_str() {
            "obj" => Format::Obj,
            "stl" => Format::Stl,
            "ply" => Format::Ply,
            "gltf" => Format::Gltf,
            "glb" => Format::Glb,
            "json" => Format::Json,
            "toml" => Format::Toml,
            _ => return None,
        })
    }

    /// Recognises the format from the first bytes of a file.
    pub fn sniff(bytes: &[u8]) -> Option<Format> {
        if bytes.starts_with(b"glTF") {
            return Some(Format::Glb);
        }
        if bytes.starts_with(b"ply\n") || bytes.starts_with(b"ply\r\n") {
            return Some(Format::Ply);
        }
        // Binary STL: an 80-byte header, a u32 triangle count, then 50 bytes per triangle.
        if bytes.len() >= 84 {
            let count = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as u64;
            if 84 + 50 * count == bytes.len() as u64 {
                return Some(Format::Stl);
            }
        }
        let head = &bytes[..bytes.len().min(8192)];
        let text = std::str::from_utf8(head).ok().or_else(|| {
            // The 8 KiB cut may split a multi-byte character; accept a valid prefix.
            std::str::from_utf8(&head[..head.len().saturating_sub(3)]).ok()
        })?;
        let trimmed = text.trim_start_matches('\u{feff}').trim_start();
        if trimmed.starts_with("solid") && text.contains("facet") {
            return Some(Format::Stl);
        }
        if trimmed.starts_with('{') {
            return Some(if text.contains("\"asset\"") { Format::Gltf } else { Format::Json });
        }
        let first =
            trimmed.lines().map(str::trim).find(|l| !l.is_empty() && !l.starts_with('#'))?;
        let keyword = first.split_whitespace().next().unwrap_or("");
        const OBJ_KEYWORDS: &[&str] =
            &["v", "vn", "vt", "vp", "f", "g", "o", "s", "l", "p", "mtllib", "usemtl"];
        if OBJ_KEYWORDS.contains(&keyword) {
            return Some(Format::Obj);
        }
        let looks_toml = first.starts_with('[') || first.contains('=');
        looks_toml.then_some(Format::Toml)
    }
}

/// Sniffs the content and refuses a known extension that names another format.
pub(crate) fn check_format(path: &Path, bytes: &[u8]) -> Result<Format, MeshError> {
    let detected = Format::sniff(bytes)
        .ok_or_else(|| MeshError::UnrecognisedFormat { path: path.to_path_buf() })?;
    let claimed = path.extension().and_then(|e| e.to_str()).and_then(Format::from_extension);
    match claimed {
        Some(claimed) if claimed != detected => Err(MeshError::FormatMismatch {
            path: path.to_path_buf(),
            extension: claimed.name().to_string(),
            detected: detected.name().to_string(),
            detected_extension: detected.extension().to_string(),
        }),
        _ => Ok(detected),
    }
}
