//! The stable engine's inputs: a seed of the target's corpus with a few edits, as AFL's "havoc"
//! stage makes them. bolero's test engine (stable Rust) has no coverage feedback and its own
//! random inputs are uniform bytes, which no text format gets past its first line; edits of the
//! valid and near-valid seeds reach the readers' deep checks (counts, ranges, cross-file rules)
//! at once. bolero draws the edits, so a failure prints its `BOLERO_RANDOM_SEED` to replay and is
//! shrunk to the fewest edits.

use bolero::{TypeGenerator as _, ValueGenerator};

/// One edit: (operation, position, length, value), each taken modulo what it indexes.
pub type Edit = (u8, u16, u16, u8);

/// The seed to start from (its low bits, modulo the corpus size) and the edits to make: as many
/// of the list (one to eight) as the top two bits allow, 1, 2, 4 or 8, so that half the inputs
/// are one or two edits from a seed.
pub type Edits = (u16, Vec<Edit>);

/// At most this many bytes come out (the readers' own limits are far above any seed).
const MAX_LEN: usize = 1 << 16;

/// bolero's generator of [`Edits`].
pub fn edits() -> impl ValueGenerator<Output = Edits> {
    (u16::produce(), Vec::<Edit>::produce().with().len(1usize..=8))
}

/// Tokens that every text format here meets: structure, numbers at the edges of their types,
/// line ends, a byte-order mark and bytes that are not UTF-8.
#[rustfmt::skip]
const TOKENS: &[&[u8]] = &[
    b"{", b"}", b"[", b"]", b":", b",", b"\"", b" ", b"\t", b"\n", b"\r\n", b"\r", b"\x0b",
    b"\x00", b"\xef\xbb\xbf", b"\xff", b"\xc3", b"\xe2\x80\xa8", b"null", b"true", b"false",
    b"[]", b"{}", b"\"\"", b"0", b"-0", b"1", b"-1", b"2", b"3", b"7", b"8", b"67", b"68", b"69",
    b"0.5", b"1.0", b"1.0000001", b"0.9999999", b"1e-45", b"1e-320", b"-1e-7", b"1e38", b"3.5e38",
    b"1e308", b"1e309", b"-1e309", b"1e400", b"NaN", b"nan", b"inf", b"-inf", b"infinity",
    b"+1", b"0x10", b"1_000", b"65535", b"65536", b"4294967295", b"4294967296",
    b"9223372036854775807", b"18446744073709551615", b"18446744073709551616", b"10000", b"10001",
    b"16384", b"16385", b"99999999999999999999", b"1e", b".", b"..", b"/", b"\\", b"../", b"s000",
];

/// Numbers a number in the seed is replaced by (edit 9): the edges of f32 and f64 (a value
/// that is not 0 in f64 but is in f32, one that rounds to 1), of the integer types and of the
/// readers' own limits.
#[rustfmt::skip]
const NUMBERS: &[&[u8]] = &[
    b"0", b"-0", b"1", b"-1", b"0.5", b"2", b"7", b"8", b"67", b"69", b"1e-45", b"1e-320",
    b"0.99999999999", b"1e38", b"3.5e38", b"1e309", b"-1e309", b"NaN", b"inf", b"1.0000001",
    b"-1e-7", b"4294967296", b"18446744073709551616", b"10001", b"16385", b"3601", b"241", b"",
];

/// The seed `edits.0` names (modulo the corpus) with the edits applied in order. `extra` are
/// tokens of the target's own format (its keys and names).
pub fn apply(seeds: &[Vec<u8>], extra: &[&[u8]], edits: &Edits) -> Vec<u8> {
    let (pick, list) = edits;
    let mut bytes = seeds[usize::from(*pick) % seeds.len()].clone();
    for &(op, pos, len, value) in list.iter().take(1 << (pick >> 14)) {
        let at = usize::from(pos) % (bytes.len() + 1);
        let len = usize::from(len);
        let token = |v: u8| -> &[u8] {
            let i = usize::from(v) % (TOKENS.len() + extra.len());
            TOKENS.get(i).copied().unwrap_or_else(|| extra[i - TOKENS.len()])
        };
        match op % 10 {
            0 if at < bytes.len() => bytes[at] ^= 1 << (value % 8),
            1 if at < bytes.len() => bytes[at] = value,
            2 => bytes.insert(at, value),
            3 => {
                let end = (at + len % 32 + 1).min(bytes.len());
                bytes.drain(at..end);
            }
            4 => drop(bytes.splice(at..at, token(value).iter().copied())),
            5 => {
                let end = (at + len % 8 + 1).min(bytes.len());
                drop(bytes.splice(at..end, token(value).iter().copied()));
            }
            6 => bytes.truncate(at),
            7 => {
                // Repeat a chunk: a point line twice, a record twice, a key twice.
                let end = (at + len % 256 + 1).min(bytes.len());
                let chunk = bytes[at..end].to_vec();
                drop(bytes.splice(at..at, chunk));
            }
            8 => {
                // Splice: this seed's head, another seed's tail.
                let other = &seeds[usize::from(value) % seeds.len()];
                let from = len % (other.len() + 1);
                bytes.truncate(at);
                bytes.extend_from_slice(&other[from..]);
            }
            9 => replace_number(&mut bytes, at, NUMBERS[usize::from(value) % NUMBERS.len()]),
            _ => {}
        }
        bytes.truncate(MAX_LEN);
    }
    bytes
}

/// Replaces the first number at or after `at` by `with`.
fn replace_number(bytes: &mut Vec<u8>, at: usize, with: &[u8]) {
    let Some(start) = bytes[at..].iter().position(u8::is_ascii_digit).map(|i| at + i) else {
        return;
    };
    let start = if start > 0 && bytes[start - 1] == b'-' { start - 1 } else { start };
    let number = |b: &u8| b.is_ascii_digit() || b"+-.eE".contains(b);
    let end =
        bytes[start + 1..].iter().position(|b| !number(b)).map_or(bytes.len(), |i| start + 1 + i);
    bytes.splice(start..end, with.iter().copied());
}

#[test]
fn edits_change_the_seed_as_described() {
    let seeds = vec![b"n_points: 68\n{\n1 2\n}\n".to_vec(), b"[[1, 2]]".to_vec()];
    assert_eq!(apply(&seeds, &[], &(0, vec![])), seeds[0]);
    assert_eq!(apply(&seeds, &[], &(1, vec![(6, 2, 0, 0)])), b"[[");
    assert_eq!(
        apply(&seeds, &[], &(0, vec![(9, 0, 0, 1), (6, 0, 0, 0)])),
        b"n_points: -0\n{\n1 2\n}\n"
    );
    assert_eq!(apply(&seeds, &[], &(1, vec![(8, 1, 1, 0)])), b"[_points: 68\n{\n1 2\n}\n");
    assert_eq!(apply(&seeds, &[b"XY"], &(1, vec![(4, 0, 0, TOKENS.len() as u8)])), b"XY[[1, 2]]");
    assert_eq!(apply(&seeds, &[], &(1, vec![(7, 2, 0, 0)])), b"[[11, 2]]");
    // The top bits of the pick: one edit of the two, then both.
    let two = vec![(6, 3, 0, 0), (6, 1, 0, 0)];
    assert_eq!(apply(&seeds, &[], &(1, two.clone())), b"[[1");
    assert_eq!(apply(&seeds, &[], &(1 | 1 << 14, two)), b"[");
}
