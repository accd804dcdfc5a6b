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

/// Text colour of labels (light grey on [`BACKGROUND`]).
pub const LABEL_COLOUR: Rgba<u8> = Rgba([220, 220, 224, 255]);
/// Label glyphs are a 5×7 pixel font drawn at this scale.
const LABEL_SCALE: u32 = 2;
/// Glyph cell: 5 columns and 1 of spacing, 8 rows (with the descender) and 2 of spacing, before
/// scaling.
const GLYPH_ADVANCE: u32 = 6 * LABEL_SCALE;
const LINE_HEIGHT: u32 = 10 * LABEL_SCALE;
/// Space between the labels and the grid, pixels.
const LABEL_PAD: u32 = 8;

/// The rows of the 5×7 glyph of `c` (bit 4 is the leftmost column; an eighth row for the
/// descenders of g, j, p, q, y and the comma): lower-case letters, digits, `. , = -` and φ,
/// which is all the figures' labels use; other characters are blank.
fn glyph(c: char) -> [u8; 8] {
    match c.to_ascii_lowercase() {
        'a' => [0b00000, 0b00000, 0b01110, 0b00001, 0b01111, 0b10001, 0b01111, 0b00000],
        'b' => [0b10000, 0b10000, 0b10110, 0b11001, 0b10001, 0b10001, 0b11110, 0b00000],
        'c' => [0b00000, 0b00000, 0b01110, 0b10000, 0b10000, 0b10001, 0b01110, 0b00000],
        'd' => [0b00001, 0b00001, 0b01101, 0b10011, 0b10001, 0b10001, 0b01111, 0b00000],
        'e' => [0b00000, 0b00000, 0b01110, 0b10001, 0b11111, 0b10000, 0b01110, 0b00000],
        'f' => [0b00110, 0b01001, 0b01000, 0b11100, 0b01000, 0b01000, 0b01000, 0b00000],
        'g' => [0b00000, 0b00000, 0b01111, 0b10001, 0b10001, 0b01111, 0b00001, 0b01110],
        'h' => [0b10000, 0b10000, 0b10110, 0b11001, 0b10001, 0b10001, 0b10001, 0b00000],
        'i' => [0b00100, 0b00000, 0b01100, 0b00100, 0b00100, 0b00100, 0b01110, 0b00000],
        'j' => [0b00010, 0b00000, 0b00110, 0b00010, 0b00010, 0b00010, 0b10010, 0b01100],
        'k' => [0b10000, 0b10000, 0b10010, 0b10100, 0b11000, 0b10100, 0b10010, 0b00000],
        'l' => [0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110, 0b00000],
        'm' => [0b00000, 0b00000, 0b11010, 0b10101, 0b10101, 0b10001, 0b10001, 0b00000],
        'n' => [0b00000, 0b00000, 0b10110, 0b11001, 0b10001, 0b10001, 0b10001, 0b00000],
        'o' => [0b00000, 0b00000, 0b01110, 0b10001, 0b10001, 0b10001, 0b01110, 0b00000],
        'p' => [0b00000, 0b00000, 0b11110, 0b10001, 0b10001, 0b11110, 0b10000, 0b10000],
        'q' => [0b00000, 0b00000, 0b01111, 0b10001, 0b10001, 0b01111, 0b00001, 0b00001],
        'r' => [0b00000, 0b00000, 0b10110, 0b11001, 0b10000, 0b10000, 0b10000, 0b00000],
        's' => [0b00000, 0b00000, 0b01110, 0b10000, 0b01110, 0b00001, 0b11110, 0b00000],
        't' => [0b01000, 0b01000, 0b11100, 0b01000, 0b01000, 0b01001, 0b00110, 0b00000],
        'u' => [0b00000, 0b00000, 0b10001, 0b10001, 0b10001, 0b10011, 0b01101, 0b00000],
        'v' => [0b00000, 0b00000, 0b10001, 0b10001, 0b10001, 0b01010, 0b00100, 0b00000],
        'w' => [0b00000, 0b00000, 0b10001, 0b10001, 0b10101, 0b10101, 0b01010, 0b00000],
        'x' => [0b00000, 0b00000, 0b10001, 0b01010, 0b00100, 0b01010, 0b10001, 0b00000],
        'y' => [0b00000, 0b00000, 0b10001, 0b10001, 0b10001, 0b01111, 0b00001, 0b01110],
        'z' => [0b00000, 0b00000, 0b11111, 0b00010, 0b00100, 0b01000, 0b11111, 0b00000],
        '0' => [0b01110, 0b10001, 0b10011, 0b10101, 0b11001, 0b10001, 0b01110, 0b00000],
        '1' => [0b00100, 0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110, 0b00000],
        '2' => [0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b01000, 0b11111, 0b00000],
        '3' => [0b11111, 0b00010, 0b00100, 0b00010, 0b00001, 0b10001, 0b01110, 0b00000],
        '4' => [0b00010, 0b00110, 0b01010, 0b10010, 0b11111, 0b00010, 0b00010, 0b00000],
        '5' => [0b11111, 0b10000, 0b11110, 0b00001, 0b00001, 0b10001, 0b01110, 0b00000],
        '6' => [0b00110, 0b01000, 0b10000, 0b11110, 0b10001, 0b10001, 0b01110, 0b00000],
        '7' => [0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b01000, 0b01000, 0b00000],
        '8' => [0b01110, 0b10001, 0b10001, 0b01110, 0b10001, 0b10001, 0b01110, 0b00000],
        '9' => [0b01110, 0b10001, 0b10001, 0b01111, 0b00001, 0b00010, 0b01100, 0b00000],
        '.' => [0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b01100, 0b01100, 0b00000],
        ',' => [0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b01100, 0b00100, 0b01000],
        '=' => [0b00000, 0b00000, 0b11111, 0b00000, 0b11111, 0b00000, 0b00000, 0b00000],
        '-' => [0b00000, 0b00000, 0b00000, 0b11111, 0b00000, 0b00000, 0b00000, 0b00000],
        'φ' => [0b00100, 0b00100, 0b01110, 0b10101, 0b10101, 0b01110, 0b00100, 0b00100],
        _ => [0; 8],
    }
}

/// Width in pixels of one line of label text.
fn text_width(text: &str) -> u32 {
    (text.chars().count() as u32 * GLYPH_ADVANCE).saturating_sub(LABEL_SCALE)
}

/// Draws one line of text with its top-left corner at (x, y), clipped to the image.
fn draw_text(image: &mut RgbaImage, text: &str, x: u32, y: u32) {
    for (i, c) in text.chars().enumerate() {
        let x0 = x + i as u32 * GLYPH_ADVANCE;
        for (row, bits) in glyph(c).iter().enumerate() {
            for col in 0..5u32 {
                if bits & (0b10000 >> col) == 0 {
                    continue;
                }
                for dy in 0..LABEL_SCALE {
                    for dx in 0..LABEL_SCALE {
                        let (px, py) =
                            (x0 + col * LABEL_SCALE + dx, y + row as u32 * LABEL_SCALE + dy);
                        if px < image.width() && py < image.height() {
                            image.put_pixel(px, py, LABEL_COLOUR);
                        }
                    }
                }
            }
        }
    }
}

/// A label broken at spaces into lines no wider than `width` (a word wider than that keeps a
/// line of its own).
fn wrap(text: &str, width: u32) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    for word in text.split(' ') {
        match lines.last_mut() {
            Some(line) if text_width(&format!("{line} {word}")) <= width => {
                line.push(' ');
                line.push_str(word);
            }
            _ => lines.push(word.to_string()),
        }
    }
    lines
}

/// What the rows and columns of a [`labelled_grid`] show.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GridLabels {
    /// Over the row labels, left of the column labels: what the whole figure holds.
    pub corner: String,
    /// One per row, left of it.
    pub rows: Vec<String>,
    /// One per column, above it (wrapped at spaces to the cell's width).
    pub columns: Vec<String>,
}

/// [`grid`] with a band of row labels on the left and of column labels on top, so that the
/// picture says what it shows. Text is drawn with a small built-in pixel font (no font files).
pub fn labelled_grid(
    rows: &[Vec<RgbaImage>],
    cell: u32,
    gap: u32,
    labels: &GridLabels,
) -> RgbaImage {
    let body = grid(rows, cell, gap);
    let columns: Vec<Vec<String>> = labels.columns.iter().map(|c| wrap(c, cell)).collect();
    let corner = wrap(&labels.corner, u32::MAX);
    let header_lines = columns.iter().map(Vec::len).max().unwrap_or(0).max(corner.len()) as u32;
    let left = labels
        .rows
        .iter()
        .chain(&corner)
        .map(|l| text_width(l))
        .max()
        .unwrap_or(0)
        .saturating_add(2 * LABEL_PAD);
    let top = header_lines * LINE_HEIGHT + 2 * LABEL_PAD;
    let mut sheet = RgbaImage::from_pixel(body.width() + left, body.height() + top, BACKGROUND);
    imageops::overlay(&mut sheet, &body, i64::from(left), i64::from(top));
    for (i, line) in corner.iter().enumerate() {
        draw_text(&mut sheet, line, LABEL_PAD, LABEL_PAD + i as u32 * LINE_HEIGHT);
    }
    for (c, lines) in columns.iter().enumerate() {
        let x0 = left + gap + c as u32 * (cell + gap);
        // Bottom-aligned, centred over the cell.
        let y0 = top - LABEL_PAD - lines.len() as u32 * LINE_HEIGHT;
        for (i, line) in lines.iter().enumerate() {
            let x = x0 + cell.saturating_sub(text_width(line)) / 2;
            draw_text(&mut sheet, line, x, y0 + i as u32 * LINE_HEIGHT);
        }
    }
    for (r, label) in labels.rows.iter().enumerate() {
        let y = top + gap + r as u32 * (cell + gap) + (cell - 7 * LABEL_SCALE) / 2;
        draw_text(&mut sheet, label, LABEL_PAD, y);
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

    #[test]
    fn labels_sit_in_bands_left_of_and_above_the_grid() {
        let red = RgbaImage::from_pixel(64, 64, Rgba([255, 0, 0, 255]));
        let labels = GridLabels {
            corner: "happy".into(),
            rows: vec!["fusion".into(), "ground truth".into()],
            columns: vec!["ground truth".into(), "φ = 0.2".into()],
        };
        let rows = vec![vec![red.clone(), red.clone()], vec![red.clone(), red]];
        let sheet = labelled_grid(&rows, 64, 2, &labels);
        let plain = grid(&rows, 64, 2);
        // "ground truth" is 12 glyphs: the left band is its width and the padding; the column
        // labels wrap to two lines in a 64-pixel cell.
        let left = text_width("ground truth") + 2 * LABEL_PAD;
        let top = 2 * LINE_HEIGHT + 2 * LABEL_PAD;
        assert_eq!(sheet.dimensions(), (plain.width() + left, plain.height() + top));
        assert_eq!(wrap("ground truth", 64), vec!["ground", "truth"]);
        assert_eq!(wrap("φ = 0.2", 64), vec!["φ =", "0.2"]);
        assert_eq!(wrap("φ = 0.2", 128), vec!["φ = 0.2"]);
        // The grid is pasted whole below and right of the bands.
        assert_eq!(sheet.get_pixel(left + 2, top + 2).0, [255, 0, 0, 255]);
        // Text is drawn in the bands, and only there.
        let ink = |x0: u32, y0: u32, x1: u32, y1: u32| {
            (y0..y1)
                .flat_map(|y| (x0..x1).map(move |x| (x, y)))
                .any(|(x, y)| sheet.get_pixel(x, y) == &LABEL_COLOUR)
        };
        assert!(ink(0, top, left, sheet.height()), "no row labels");
        assert!(ink(left, 0, sheet.width(), top), "no column labels");
        assert!(ink(0, 0, left, top), "no corner label");
        assert!(!ink(left, top, sheet.width(), sheet.height()), "text over the pictures");
        // Every character the figures use has a glyph.
        for c in "abcdefghijklmnopqrstuvwxyz0123456789.,=-φ".chars() {
            assert_ne!(glyph(c), [0; 8], "{c}");
        }
    }
}
