//! The two small text formats of the Extended Cohn-Kanade dataset (CK+, Lucey et al. 2010).
//!
//! **Landmark files** (`Landmarks/S005/001/S005_001_00000011_landmarks.txt`): one line per point,
//! two floats in Matlab's `%e` style, no header:
//!
//! ```text
//!    2.1449861e+02   2.2480247e+02
//!    2.1560373e+02   2.4619540e+02
//!    …
//! ```
//!
//! CK+ ships the 68 points of its AAM tracker, in the iBUG-68 order, in the pixels of the frame of
//! the same name. The coordinates are read as **0-based** pixels (docs/design.md: pixel (i, j) has
//! centre (i, j)) unless the caller passes [`Origin::OneBased`]: CK+ documents no origin, and at a
//! face of 250 px a one-pixel shift is within the tracker's own error.
//!
//! **Emotion files** (`Emotion/S005/001/S005_001_00000011_emotion.txt`, named after the sequence's
//! last frame): one float, the label of the sequence's peak: 0 neutral, 1 anger, 2 contempt,
//! 3 disgust, 4 fear, 5 happy, 6 sadness, 7 surprise.
//!
//! Both parsers take arbitrary bytes and return a value or an error naming the line; they never
//! panic (fuzzed: tests/fuzz/).

use std::path::Path;

use glam::Vec2;

use super::pts::{MAX_POINTS, Origin, clip, parse_point};
use super::{MAX_FILE_BYTES, Shape};
use crate::expression::Expression;

/// What is wrong with a CK+ text file, and on which line (1-based; 0 for the file as a whole).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}{problem}", super::at_line(*line))]
pub struct CkSyntaxError {
    /// 1-based line number; 0 when the problem is the file as a whole.
    pub line: usize,
    /// What is wrong.
    pub problem: String,
}

fn syntax(line: usize, problem: impl Into<String>) -> CkSyntaxError {
    CkSyntaxError { line, problem: problem.into() }
}

/// The text of a CK+ file: UTF-8 (a byte-order mark is dropped), or an error naming the line of
/// the first bad byte.
fn text(bytes: &[u8]) -> Result<&str, CkSyntaxError> {
    let text = std::str::from_utf8(bytes).map_err(|e| {
        let line = bytes[..e.valid_up_to()].iter().filter(|&&b| b == b'\n').count() + 1;
        syntax(line, "not a text file (invalid UTF-8 bytes)")
    })?;
    Ok(text.strip_prefix('\u{feff}').unwrap_or(text))
}

/// Reads a CK+ text file (landmarks or emotion), refusing a folder and a file larger than
/// [`MAX_FILE_BYTES`] before reading it.
pub fn read_bytes(path: &Path) -> std::io::Result<Vec<u8>> {
    use std::io::Read as _;
    let file = std::fs::File::open(path)?;
    let meta = file.metadata()?;
    if meta.is_dir() {
        return Err(std::io::Error::other("it is a folder, not a file"));
    }
    if meta.len() > MAX_FILE_BYTES {
        return Err(std::io::Error::other(format!(
            "the file is {} bytes, more than the {MAX_FILE_BYTES}-byte limit",
            meta.len()
        )));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(MAX_FILE_BYTES + 1).read_to_end(&mut bytes)?;
    Ok(bytes)
}

/// Parses a CK+ landmark file: every non-blank line is one point `x y` (whitespace- or
/// comma-separated finite numbers), with `origin` subtracted. Any count from 1 to
/// [`MAX_POINTS`] is returned; whether it is the 68 a face needs is the caller's check.
pub fn parse_landmarks(bytes: &[u8], origin: Origin) -> Result<Shape, CkSyntaxError> {
    let text = text(bytes)?;
    let mut points: Vec<Vec2> = Vec::new();
    for (no, line) in text.lines().enumerate().map(|(i, l)| (i + 1, l.trim())) {
        if line.is_empty() {
            continue;
        }
        if points.len() == MAX_POINTS {
            return Err(syntax(no, format!("more than {MAX_POINTS} points")));
        }
        points.push(parse_point(line, origin.offset()).map_err(|p| syntax(no, p))?);
    }
    if points.is_empty() {
        return Err(syntax(0, "the file is empty"));
    }
    Ok(Shape::new(points))
}

/// The label of a CK+ emotion file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Emotion {
    /// Label 0: the sequence is labelled neutral (it has no expression to learn from).
    Neutral,
    /// Labels 1–7.
    Expression(Expression),
}

/// CK+ label `code` (0–7), or `None` for any other number.
pub fn emotion_from_code(code: u32) -> Option<Emotion> {
    Some(match code {
        0 => Emotion::Neutral,
        1 => Emotion::Expression(Expression::Anger),
        2 => Emotion::Expression(Expression::Contempt),
        3 => Emotion::Expression(Expression::Disgust),
        4 => Emotion::Expression(Expression::Fear),
        5 => Emotion::Expression(Expression::Happy),
        6 => Emotion::Expression(Expression::Sadness),
        7 => Emotion::Expression(Expression::Surprise),
        _ => return None,
    })
}

/// The CK+ code of an expression (the inverse of [`emotion_from_code`]).
pub fn code_of(expression: Expression) -> u32 {
    match expression {
        Expression::Anger => 1,
        Expression::Contempt => 2,
        Expression::Disgust => 3,
        Expression::Fear => 4,
        Expression::Happy => 5,
        Expression::Sadness => 6,
        Expression::Surprise => 7,
    }
}

/// Parses a CK+ emotion file: exactly one number on one non-blank line, a whole number from 0 to
/// 7 (written as a float, `3.0000000e+00`).
pub fn parse_emotion(bytes: &[u8]) -> Result<Emotion, CkSyntaxError> {
    let text = text(bytes)?;
    let mut lines =
        text.lines().enumerate().map(|(i, l)| (i + 1, l.trim())).filter(|(_, l)| !l.is_empty());
    let Some((no, line)) = lines.next() else {
        return Err(syntax(0, "the file is empty"));
    };
    if let Some((extra, _)) = lines.next() {
        return Err(syntax(extra, "expected one label, found a second line"));
    }
    let value: f64 = line
        .parse()
        .map_err(|_| syntax(no, format!("the label '{}' is not a number", clip(line))))?;
    let code = (value.fract() == 0.0 && (0.0..=7.0).contains(&value)).then_some(value as u32);
    code.and_then(emotion_from_code).ok_or_else(|| {
        syntax(no, format!("the label '{}' is not one of the codes 0 to 7", clip(line)))
    })
}

/// Formats a number as CK+ does (Matlab `%16.7e`: `   2.1449861e+02`).
fn matlab_e(v: f32) -> String {
    let s = format!("{:.7e}", v as f64);
    // Rust writes `2.1449861e2` / `2.1449861e-2`: Matlab's exponent has a sign and two digits.
    let (mantissa, exp) = s.split_once('e').unwrap_or((&s, "0"));
    let exp: i32 = exp.parse().unwrap_or(0);
    let sign = if exp < 0 { '-' } else { '+' };
    format!("{:>16}", format!("{mantissa}e{sign}{:02}", exp.abs()))
}

/// Formats a shape as a CK+ landmark file with the given origin.
pub fn format_landmarks(shape: &Shape, origin: Origin) -> String {
    let offset = origin.offset() as f32;
    shape
        .points
        .iter()
        .map(|p| format!("{}{}\n", matlab_e(p.x + offset), matlab_e(p.y + offset)))
        .collect()
}

/// Formats a CK+ emotion file for `expression`.
pub fn format_emotion(expression: Expression) -> String {
    format!("{}\n", matlab_e(code_of(expression) as f32))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_ckplus_style() {
        let t = "   2.1449861e+02   2.2480247e+02\n   1.0000000e+00   5.5000000e-01\n";
        let s = parse_landmarks(t.as_bytes(), Origin::ZeroBased).unwrap();
        assert_eq!(s.points, vec![Vec2::new(214.49861, 224.80247), Vec2::new(1.0, 0.55)]);
        let one = parse_landmarks(t.as_bytes(), Origin::OneBased).unwrap();
        assert_eq!(one.points[1], Vec2::new(0.0, 0.55 - 1.0));
        assert_eq!(
            parse_emotion(b"   3.0000000e+00\n"),
            Ok(Emotion::Expression(Expression::Disgust))
        );
        assert_eq!(parse_emotion(b"2\r\n\r\n"), Ok(Emotion::Expression(Expression::Contempt)));
        assert_eq!(parse_emotion(b"0.0"), Ok(Emotion::Neutral));
    }

    #[test]
    fn writes_what_it_reads() {
        let shape = Shape::new(vec![Vec2::new(214.5, 0.25), Vec2::new(639.0, 489.0)]);
        let text = format_landmarks(&shape, Origin::ZeroBased);
        assert_eq!(text, "   2.1450000e+02   2.5000000e-01\n   6.3900000e+02   4.8900000e+02\n");
        assert_eq!(parse_landmarks(text.as_bytes(), Origin::ZeroBased).unwrap(), shape);
        for e in Expression::EVERY {
            let back = parse_emotion(format_emotion(e).as_bytes()).unwrap();
            assert_eq!(back, Emotion::Expression(e));
        }
        assert_eq!(format_emotion(Expression::Surprise), "   7.0000000e+00\n");
    }

    #[test]
    fn bad_files_name_the_line() {
        let lm = |t: &str| parse_landmarks(t.as_bytes(), Origin::ZeroBased).unwrap_err();
        assert_eq!(lm(""), syntax(0, "the file is empty"));
        assert_eq!(lm("\n  \n"), syntax(0, "the file is empty"));
        assert_eq!(lm("1 2\n3\n"), syntax(2, "expected two coordinates 'x y', found '3'"));
        assert_eq!(lm("1 2\n\n3 x\n"), syntax(3, "y coordinate 'x' is not a number"));
        assert_eq!(lm("nan 2\n"), syntax(1, "x coordinate 'nan' is not finite"));
        assert_eq!(
            parse_landmarks(b"1 2\n\xff", Origin::ZeroBased).unwrap_err(),
            syntax(2, "not a text file (invalid UTF-8 bytes)")
        );
        let em = |t: &str| parse_emotion(t.as_bytes()).unwrap_err();
        assert_eq!(em(""), syntax(0, "the file is empty"));
        assert_eq!(em("3\n4\n"), syntax(2, "expected one label, found a second line"));
        assert_eq!(em("happy"), syntax(1, "the label 'happy' is not a number"));
        assert_eq!(em("8.0e+00"), syntax(1, "the label '8.0e+00' is not one of the codes 0 to 7"));
        assert_eq!(em("2.5"), syntax(1, "the label '2.5' is not one of the codes 0 to 7"));
        assert_eq!(em("-1"), syntax(1, "the label '-1' is not one of the codes 0 to 7"));
        assert_eq!(em("NaN"), syntax(1, "the label 'NaN' is not one of the codes 0 to 7"));
    }
}
