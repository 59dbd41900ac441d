//! A private temporary directory, removed on drop (the mesh loader reads files by path).

use std::path::{Path, PathBuf};

/// A fresh directory under the system temporary directory.
pub struct TempDir(PathBuf);

impl TempDir {
    /// Creates it.
    pub fn new() -> std::io::Result<Self> {
        let path = std::env::temp_dir().join(format!("dexgrasp-upload-{}", uuid::Uuid::new_v4()));
        std::fs::create_dir(&path)?;
        Ok(Self(path))
    }

    /// Its path.
    pub fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if let Err(err) = std::fs::remove_dir_all(&self.0) {
            tracing::warn!(path = %self.0.display(), error = %err, "cannot remove temporary directory");
        }
    }
}
