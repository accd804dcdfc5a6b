//! iBUG / 300-W `.pts` files:
//!
//! ```text
//! version: 1
//! n_points: 68
//! {
//! 123.5 201.25
//! …
//! }
//! ```
//!
//! On disk the coordinates are 1-based (the Matlab convention of the iBUG annotations; menpo
//! subtracts 1 on import, and so do we): [`Origin::OneBased`] is the default. dlib-style files
//! hold 0-based pixel coordinates: [`Origin::ZeroBased`]. In memory every shape is 0-based
//! (docs/design.md pixel convention). The writer adds the origin back.

use std::fmt::Write as _;

use glam::Vec2;
use serde::{Deserialize, Serialize};

use super::Shape;

/// Largest point count a `.pts` header may declare. Real schemes have 5–194 points; the cap keeps
/// a corrupt header from asking for a huge allocation.
pub const MAX_POINTS: usize = 10_000;

/// Where pixel coordinates start in a landmark file.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Origin {
    /// The centre of the top-left pixel is (1, 1): iBUG/300-W annotations, Matlab. The default.
    #[default]
    #[serde(rename = "1")]
    OneBased,
    /// The centre of the top-left pixel is (0, 0): dlib, face_alignment, OpenCV.
    #[serde(rename = "0")]
    ZeroBased,
}

impl Origin {
    /// Both origins, in the order of the docs.
    pub const ALL: [Origin; 2] = [Origin::OneBased, Origin::ZeroBased];

    /// The name on the command line and in files: `1` or `0`.
    pub fn name(self) -> &'static str {
        match self {
            Origin::OneBased => "1",
            Origin::ZeroBased => "0",
        }
    }

    /// Offset subtracted on reading and added on writing.
    pub fn offset(self) -> f64 {
        match self {
            Origin::OneBased => 1.0,
            Origin::ZeroBased => 0.0,
        }
    }
}

/// What is wrong with a `.pts` text, and on which line (1-based; 0 for the whole file).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}{problem}", super::at_line(*line))]
pub struct PtsSyntaxError {
    /// 1-based line number; 0 when the problem is the file as a whole.
    pub line: usize,
    /// What is wrong.
    pub problem: String,
}

fn syntax(line: usize, problem: impl Into<String>) -> PtsSyntaxError {
    PtsSyntaxError { line, problem: problem.into() }
}

/// Parses the bytes of a `.pts` file into a 0-based shape.
///
/// Accepts CRLF line ends, a UTF-8 byte-order mark, blank lines and surrounding whitespace. Refuses
/// (never panics on) empty input, non-UTF-8 bytes, a missing or absurd `n_points`, a missing `{` or
/// `}`, a coordinate line that is not two finite numbers, a count that disagrees with `n_points`,
/// and anything but whitespace after `}`.
pub fn parse(bytes: &[u8], origin: Origin) -> Result<Shape, PtsSyntaxError> {
    if bytes.iter().all(u8::is_ascii_whitespace) {
        return Err(syntax(0, "the file is empty"));
    }
    let text = std::str::from_utf8(bytes).map_err(|e| {
        let line = bytes[..e.valid_up_to()].iter().filter(|&&b| b == b'\n').count() + 1;
        syntax(line, "not a text file (invalid UTF-8 bytes)")
    })?;
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim()));

    // Header: `key: value` lines up to the opening brace.
    let mut declared: Option<usize> = None;
    let mut opened = false;
    for (no, line) in lines.by_ref() {
        if line.is_empty() {
            continue;
        }
        if line == "{" {
            opened = true;
            break;
        }
        let Some((key, value)) = line.split_once(':') else {
            return Err(syntax(
                no,
                format!("expected a header line 'key: value' or '{{', found '{}'", clip(line)),
            ));
        };
        match key.trim() {
            "version" => {
                if value.trim() != "1" {
                    return Err(syntax(
                        no,
                        format!("unsupported version '{}' (expected 1)", clip(value.trim())),
                    ));
                }
            }
            "n_points" => {
                let n: usize = value.trim().parse().map_err(|_| {
                    syntax(
                        no,
                        format!("n_points must be a whole number, found '{}'", clip(value.trim())),
                    )
                })?;
                if n == 0 || n > MAX_POINTS {
                    return Err(syntax(
                        no,
                        format!("n_points {n} is out of range (1 to {MAX_POINTS})"),
                    ));
                }
                declared = Some(n);
            }
            other => {
                return Err(syntax(no, format!("unknown header key '{}'", clip(other))));
            }
        }
    }
    let Some(n) = declared else {
        return Err(syntax(0, "no 'n_points:' line before the points"));
    };
    if !opened {
        return Err(syntax(0, "missing '{' before the points"));
    }

    let offset = origin.offset();
    let mut points = Vec::with_capacity(n);
    let mut closed = false;
    for (no, line) in lines.by_ref() {
        if line.is_empty() {
            continue;
        }
        if line == "}" {
            closed = true;
            break;
        }
        if points.len() == n {
            return Err(syntax(no, format!("more points than n_points = {n}")));
        }
        points.push(parse_point(line, offset).map_err(|p| syntax(no, p))?);
    }
    if !closed {
        return Err(syntax(
            0,
            format!("missing '}}' after the points (read {} of {n})", points.len()),
        ));
    }
    if points.len() != n {
        return Err(syntax(0, format!("n_points is {n} but the file has {} points", points.len())));
    }
    if let Some((no, line)) = lines.find(|(_, l)| !l.is_empty()) {
        return Err(syntax(no, format!("unexpected text after '}}': '{}'", clip(line))));
    }
    Ok(Shape::new(points))
}

/// Parses `x y` (also `x,y` or tab-separated) into a 0-based point.
pub(crate) fn parse_point(line: &str, offset: f64) -> Result<Vec2, String> {
    let mut fields = line.split(|c: char| c.is_whitespace() || c == ',').filter(|f| !f.is_empty());
    let mut coord = |axis: &str| -> Result<f64, String> {
        let field = fields
            .next()
            .ok_or_else(|| format!("expected two coordinates 'x y', found '{}'", clip(line)))?;
        let v: f64 = field
            .parse()
            .map_err(|_| format!("{axis} coordinate '{}' is not a number", clip(field)))?;
        if !v.is_finite() {
            return Err(format!("{axis} coordinate '{}' is not finite", clip(field)));
        }
        Ok(v - offset)
    };
    let x = coord("x")?;
    let y = coord("y")?;
    if fields.next().is_some() {
        return Err(format!("expected two coordinates 'x y', found '{}'", clip(line)));
    }
    let p = Vec2::new(x as f32, y as f32);
    if !p.is_finite() {
        return Err(format!("coordinates '{}' are too large", clip(line)));
    }
    Ok(p)
}

/// The shortest decimal for `v + offset` that reads back (minus the offset) to exactly `v`.
fn shortest(v: f32, offset: f64) -> String {
    let shifted = v as f64 + offset;
    for digits in 0..17 {
        let s = format!("{shifted:.digits$}");
        if s.parse::<f64>().is_ok_and(|r| (r - offset) as f32 == v) {
            return s;
        }
    }
    format!("{shifted:?}")
}

/// Shortens user text quoted in a message.
pub(crate) fn clip(s: &str) -> String {
    const MAX: usize = 40;
    if s.chars().count() <= MAX {
        s.to_string()
    } else {
        format!("{}…", s.chars().take(MAX).collect::<String>())
    }
}

/// Formats a shape as a `.pts` text with the given origin. Coordinates are written in the shortest
/// form that reads back to the same value.
pub fn format(shape: &Shape, origin: Origin) -> String {
    let offset = origin.offset();
    let mut out = format!("version: 1\nn_points: {}\n{{\n", shape.num_points());
    for p in &shape.points {
        let _ = writeln!(out, "{} {}", shortest(p.x, offset), shortest(p.y, offset));
    }
    out.push_str("}\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn text(points: &[(f32, f32)]) -> String {
        let mut s = format!("version: 1\nn_points: {}\n{{\n", points.len());
        for (x, y) in points {
            s += &format!("{x} {y}\n");
        }
        s + "}\n"
    }

    #[test]
    fn reads_one_based_by_default() {
        let s = parse(text(&[(1.0, 1.0), (10.5, 20.25)]).as_bytes(), Origin::OneBased).unwrap();
        assert_eq!(s.points, vec![Vec2::new(0.0, 0.0), Vec2::new(9.5, 19.25)]);
        let z = parse(text(&[(1.0, 1.0)]).as_bytes(), Origin::ZeroBased).unwrap();
        assert_eq!(z.points, vec![Vec2::new(1.0, 1.0)]);
    }

    #[test]
    fn accepts_crlf_bom_and_blank_lines() {
        let t = "\u{feff}version: 1\r\nn_points:  2\r\n{\r\n\r\n 3 4 \r\n5\t6\r\n}\r\n\r\n";
        let s = parse(t.as_bytes(), Origin::ZeroBased).unwrap();
        assert_eq!(s.points, vec![Vec2::new(3.0, 4.0), Vec2::new(5.0, 6.0)]);
    }

    #[test]
    fn round_trips_exactly() {
        let shape = Shape::new(vec![
            Vec2::new(0.1, 255.9),
            Vec2::new(-3.25, 1e-3),
            Vec2::new(1919.7, 1079.3),
        ]);
        for origin in [Origin::OneBased, Origin::ZeroBased] {
            assert_eq!(parse(format(&shape, origin).as_bytes(), origin).unwrap(), shape);
        }
        assert!(
            format(&shape, Origin::OneBased).contains("\n1.1 256.9\n-2.25 1.001\n1920.7 1080.3\n")
        );
    }

    fn err(t: &str) -> PtsSyntaxError {
        parse(t.as_bytes(), Origin::OneBased).unwrap_err()
    }

    #[test]
    fn bad_files_name_the_line_and_problem() {
        let cases: &[(&str, usize, &str)] = &[
            ("", 0, "the file is empty"),
            ("  \n\n", 0, "the file is empty"),
            ("version: 1\nn_points: 2\n{\n1 2\n}\n", 0, "n_points is 2 but the file has 1 points"),
            ("version: 1\nn_points: 1\n{\n1 2\n3 4\n}\n", 5, "more points than n_points = 1"),
            (
                "version: 1\nn_points: 1\n1 2\n}\n",
                3,
                "expected a header line 'key: value' or '{', found '1 2'",
            ),
            ("version: 1\nn_points: 1\n{\n1 2\n", 0, "missing '}' after the points (read 1 of 1)"),
            ("version: 1\nn_points: 1\n", 0, "missing '{' before the points"),
            ("version: 1\n{\n1 2\n}\n", 0, "no 'n_points:' line before the points"),
            ("version: 1\nn_points: 1\n{\n1 abc\n}\n", 4, "y coordinate 'abc' is not a number"),
            ("version: 1\nn_points: 1\n{\nNaN 2\n}\n", 4, "x coordinate 'NaN' is not finite"),
            ("version: 1\nn_points: 1\n{\n1 inf\n}\n", 4, "y coordinate 'inf' is not finite"),
            ("version: 1\nn_points: 1\n{\n1e300 2\n}\n", 4, "coordinates '1e300 2' are too large"),
            ("version: 1\nn_points: 1\n{\n1\n}\n", 4, "expected two coordinates 'x y', found '1'"),
            (
                "version: 1\nn_points: 1\n{\n1 2 3\n}\n",
                4,
                "expected two coordinates 'x y', found '1 2 3'",
            ),
            (
                "version: 1\nn_points: 99999999999\n{\n}\n",
                2,
                "n_points 99999999999 is out of range (1 to 10000)",
            ),
            ("version: 1\nn_points: -3\n{\n}\n", 2, "n_points must be a whole number, found '-3'"),
            ("version: 1\nn_points: 0\n{\n}\n", 2, "n_points 0 is out of range (1 to 10000)"),
            ("version: 2\nn_points: 1\n{\n1 2\n}\n", 1, "unsupported version '2' (expected 1)"),
            (
                "version: 1\nn_points: 1\n{\n1 2\n}\nextra\n",
                6,
                "unexpected text after '}': 'extra'",
            ),
            ("colour: red\n", 1, "unknown header key 'colour'"),
        ];
        for &(t, line, problem) in cases {
            assert_eq!(err(t), syntax(line, problem), "input {t:?}");
        }
        let binary = parse(b"version: 1\n\xff\xfe\x00", Origin::OneBased).unwrap_err();
        assert_eq!(binary, syntax(2, "not a text file (invalid UTF-8 bytes)"));
    }

    proptest! {
        #[test]
        fn round_trips_any_finite_shape(pts in proptest::collection::vec((-5000.0f32..5000.0, -5000.0f32..5000.0), 1..80)) {
            let shape = Shape::new(pts.iter().map(|&(x, y)| Vec2::new(x, y)).collect());
            prop_assert_eq!(parse(format(&shape, Origin::OneBased).as_bytes(), Origin::OneBased).unwrap(), shape);
        }
    }
}
