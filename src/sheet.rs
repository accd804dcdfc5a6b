//! Contact sheets: images laid out in a grid of equal cells, to look at many faces at once.

use image::{Rgba, RgbaImage, imageops};

/// Background of a sheet (dark grey, so that both light and dark faces stand out).
pub const BACKGROUND: Rgba<u8> = Rgba([32, 32, 36, 255]);

/// Lays `rows` of images out in a grid of `cell`×`cell` cells with `gap` pixels between them.
/// Each image is scaled to fit its cell (aspect kept, centred). Rows may differ in length.
pub fn grid(rows: &[Vec<RgbaImage>], cell: u32, gap: u32) -> RgbaImage {
    let cols = rows.iter().map(Vec::len).max().unwrap_or(0) as u32;
    let n = rows.len() as u32;
    let width = cols * cell + (cols + 1) * gap;
    let height = n * cell + (n + 1) * gap;
    let mut sheet = RgbaImage::from_pixel(width.max(1), height.max(1), BACKGROUND);
    for (r, row) in rows.iter().enumerate() {
        for (c, img) in row.iter().enumerate() {
            let scale = cell as f32 / img.width().max(img.height()).max(1) as f32;
            let (w, h) = (
                (img.width() as f32 * scale).round() as u32,
                (img.height() as f32 * scale).round() as u32,
            );
            let thumb = if (w, h) == img.dimensions() {
                img.clone()
            } else {
                imageops::resize(img, w.max(1), h.max(1), imageops::FilterType::Triangle)
            };
            let x = gap + c as u32 * (cell + gap) + (cell - thumb.width()) / 2;
            let y = gap + r as u32 * (cell + gap) + (cell - thumb.height()) / 2;
            imageops::overlay(&mut sheet, &thumb, x as i64, y as i64);
        }
    }
    sheet
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_places_cells() {
        let red = RgbaImage::from_pixel(8, 8, Rgba([255, 0, 0, 255]));
        let blue = RgbaImage::from_pixel(16, 16, Rgba([0, 0, 255, 255]));
        let sheet = grid(&[vec![red.clone(), blue], vec![red]], 8, 2);
        assert_eq!(sheet.dimensions(), (2 * 8 + 3 * 2, 2 * 8 + 3 * 2));
        assert_eq!(sheet.get_pixel(2, 2).0, [255, 0, 0, 255]);
        assert_eq!(sheet.get_pixel(12, 5).0, [0, 0, 255, 255]);
        assert_eq!(sheet.get_pixel(0, 0), &BACKGROUND);
        assert_eq!(sheet.get_pixel(13, 13), &BACKGROUND); // second row has one cell
    }
}
