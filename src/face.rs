//! A face given as files: an image and its 68 landmarks, read and checked against each other,
//! as every command that takes a face from the user reads one (`export --target`, the samples of
//! `export`, the viewer's Open).

use std::path::{Path, PathBuf};

use crate::io::{ImageError, read_image};
use crate::landmarks::pts::Origin;
use crate::landmarks::{self, LandmarkError, Shape, ibug68};
use crate::shape::check_shape;

/// A face given as files (an image and its landmarks) that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum FaceFileError {
    /// The image cannot be read.
    #[error(transparent)]
    Image(#[from] ImageError),
    /// The landmark file cannot be read.
    #[error(transparent)]
    Landmarks(#[from] LandmarkError),
    /// The landmarks do not fit the image or the 68-point scheme.
    #[error("landmarks {path}: {problem}")]
    Invalid {
        /// The landmark file.
        path: PathBuf,
        /// What is wrong.
        problem: String,
    },
}

/// Reads a face for synthesis: the image and its 68 landmarks, every point inside the image.
pub fn read(
    image: &Path,
    landmark_file: &Path,
    origin: Origin,
) -> Result<(image::RgbaImage, Shape), FaceFileError> {
    let img = read_image(image)?;
    let shape = landmarks::read(landmark_file, origin)?;
    let invalid =
        |problem: String| FaceFileError::Invalid { path: landmark_file.to_path_buf(), problem };
    ibug68::require(&shape, "synthesis").map_err(|e| invalid(e.to_string()))?;
    check_shape(&shape, None).map_err(|p| invalid(format!("the face {p}")))?;
    landmarks::check_inside(&shape, img.width(), img.height())
        .map_err(|p| invalid(format!("{p} {}", image.display())))?;
    Ok((img, shape))
}
