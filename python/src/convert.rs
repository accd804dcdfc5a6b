//! numpy arrays in and out: photos as `uint8` arrays of H×W (grey), H×W×3 (RGB) or H×W×4
//! (RGBA), or paths; landmarks as 68×2 `float64` arrays in numpy's 0-based pixel coordinates,
//! which are facefuse's own (pixel (x, y) has its centre at (x, y); the `.pts` files count from 1).

use std::path::{Path, PathBuf};

use facefuse::landmarks::{Shape, ibug68};
use glam::Vec2;
use image::RgbaImage;
use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArrayMethods, PyReadonlyArray2, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::error::{self, input};

/// A photo given to facefuse: its pixels as RGBA, how many channels the results have (1, 3 or
/// 4: those of the array given, or of the file), and its name for messages.
pub struct Photo {
    /// The pixels; a grey or RGB photo's alpha is 255.
    pub image: RgbaImage,
    /// Channels of the arrays given back.
    pub channels: usize,
    /// The file, or "the image" for an array.
    pub name: PathBuf,
}

impl Photo {
    /// A path (str or os.PathLike) read with facefuse's image reader, or a `uint8` array.
    pub fn from_python(obj: &Bound<'_, PyAny>) -> PyResult<Photo> {
        if let Ok(array) = obj.cast::<PyUntypedArray>() {
            return from_array(array);
        }
        let Ok(path) = obj.extract::<PathBuf>() else {
            let kind = obj.get_type().name().map(|n| n.to_string()).unwrap_or_default();
            return Err(input(format!(
                "image must be a path or a uint8 numpy array of shape (H, W), (H, W, 3) or \
                 (H, W, 4), not {kind}"
            )));
        };
        read(&path)
    }

    /// This photo as an array of its channels.
    pub fn into_python(self, py: Python<'_>) -> Bound<'_, PyAny> {
        to_array(py, self.image, self.channels)
    }
}

/// The photo in the file `path`: RGB, or RGBA where some pixel is not opaque.
pub fn read(path: &Path) -> PyResult<Photo> {
    error::must_exist("image", path)?;
    let image = facefuse::io::read_image(path).map_err(|e| error::other(&e))?;
    let channels = if image.pixels().all(|p| p[3] == 255) { 3 } else { 4 };
    Ok(Photo { image, channels, name: path.to_path_buf() })
}

fn from_array(array: &Bound<'_, PyUntypedArray>) -> PyResult<Photo> {
    let shape = array.shape().to_vec();
    let dtype = array.dtype().to_string();
    let channels = match shape.as_slice() {
        [_, _] => 1,
        [_, _, c @ (3 | 4)] => *c,
        _ => 0,
    };
    if dtype != "uint8" || channels == 0 {
        return Err(input(format!(
            "image must be a uint8 array of shape (H, W), (H, W, 3) or (H, W, 4), got {dtype} of \
             shape {shape:?}"
        )));
    }
    let (h, w) = (shape[0], shape[1]);
    if h == 0 || w == 0 {
        return Err(input(format!("image is {w}×{h}: it has no pixels")));
    }
    let limit = facefuse::io::MAX_IMAGE_SIDE as usize;
    if h > limit || w > limit {
        return Err(input(format!("image is {w}×{h}; facefuse takes at most {limit} a side")));
    }
    let pixels: Vec<u8> = if channels == 1 {
        let grey = array.cast::<numpy::PyArray2<u8>>()?.readonly();
        grey.as_array().iter().flat_map(|&v| [v, v, v, 255]).collect()
    } else {
        let colour = array.cast::<numpy::PyArray3<u8>>()?.readonly();
        let colour = colour.as_array();
        let mut out = Vec::with_capacity(h * w * 4);
        for row in colour.outer_iter() {
            for px in row.outer_iter() {
                out.extend([px[0], px[1], px[2], if channels == 4 { px[3] } else { 255 }]);
            }
        }
        out
    };
    let image = RgbaImage::from_raw(w as u32, h as u32, pixels)
        .ok_or_else(|| input(format!("image of {w}×{h} pixels could not be read")))?;
    Ok(Photo { image, channels, name: PathBuf::from("the image") })
}

/// `image` as an H×W (its red channel: a grey photo stays grey), H×W×3 or H×W×4 array; its
/// pixels are moved into the array where they are RGBA, copied once otherwise.
pub fn to_array(py: Python<'_>, image: RgbaImage, channels: usize) -> Bound<'_, PyAny> {
    let (w, h) = (image.width() as usize, image.height() as usize);
    let data = match channels {
        4 => image.into_raw(),
        3 => rgb_of(&image.into_raw()),
        _ => image.into_raw().chunks_exact(4).map(|p| p[0]).collect(),
    };
    let array = if channels == 1 {
        Array2::from_shape_vec((h, w), data).map(|a| a.into_pyarray(py).into_any())
    } else {
        Array3::from_shape_vec((h, w, channels), data).map(|a| a.into_pyarray(py).into_any())
    };
    array.unwrap_or_else(|_| py.None().into_bound(py))
}

/// The RGB bytes of RGBA bytes, four pixels at a time (a shape the compiler turns into one
/// byte shuffle per 16 bytes).
fn rgb_of(rgba: &[u8]) -> Vec<u8> {
    let mut out = vec![0u8; rgba.len() / 4 * 3];
    for (to, from) in out.chunks_exact_mut(12).zip(rgba.chunks_exact(16)) {
        let f: [u8; 16] = from.try_into().unwrap_or([0; 16]);
        to.copy_from_slice(&[
            f[0], f[1], f[2], f[4], f[5], f[6], f[8], f[9], f[10], f[12], f[13], f[14],
        ]);
    }
    let done = rgba.len() / 16 * 4;
    for (to, from) in out[done * 3..].chunks_exact_mut(3).zip(rgba[done * 4..].chunks_exact(4)) {
        to.copy_from_slice(&from[..3]);
    }
    out
}

/// 68 landmarks from a 68×2 `float64` array, each finite and within the photo (with a margin of
/// its size: a chin may sit just past a cropped photo's edge).
pub fn landmarks(array: &PyReadonlyArray2<'_, f64>, photo: &Photo) -> PyResult<Shape> {
    let a = array.as_array();
    if a.shape() != [ibug68::NUM_POINTS, 2] {
        return Err(input(format!(
            "landmarks must be a {}×2 array (x, y per point, 0-based pixels), got shape {:?}",
            ibug68::NUM_POINTS,
            a.shape()
        )));
    }
    let (w, h) = (photo.image.width() as f64, photo.image.height() as f64);
    let mut points = Vec::with_capacity(ibug68::NUM_POINTS);
    for (i, row) in a.outer_iter().enumerate() {
        let (x, y) = (row[0], row[1]);
        if !(x.is_finite() && y.is_finite()) {
            return Err(input(format!("landmark {i} is ({x}, {y}): not a finite number")));
        }
        if x < -w || y < -h || x > 2.0 * w || y > 2.0 * h {
            return Err(input(format!(
                "landmark {i} is ({x}, {y}), far outside the {w}×{h} image"
            )));
        }
        points.push(Vec2::new(x as f32, y as f32));
    }
    Ok(Shape::new(points))
}

/// `shape`'s points as an N×2 `float64` array.
pub fn points<'py>(py: Python<'py>, shape: &Shape) -> Bound<'py, PyAny> {
    let flat: Vec<f64> =
        shape.points.iter().flat_map(|p| [f64::from(p.x), f64::from(p.y)]).collect();
    Array2::from_shape_vec((shape.points.len(), 2), flat)
        .map(|a| a.into_pyarray(py).into_any())
        .unwrap_or_else(|_| py.None().into_bound(py))
}
