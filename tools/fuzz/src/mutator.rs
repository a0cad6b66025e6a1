//! The seeded mutation engine of the fuzzer: a ChaCha8 stream of bit flips, byte sets,
//! interesting integers, deletions, duplications, truncation, token insertion, number
//! replacement and splicing, so a run is reproducible from its seed.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::MAX_INPUT_BYTES;

fn deep(open: &str, close: &str, depth: usize) -> Vec<u8> {
    let mut s = open.repeat(depth);
    s.push_str(&close.repeat(depth));
    s.into_bytes()
}

/// The tokens every target's dictionary starts from: extreme numbers, empty and broken
/// quotes, nulls, path tricks and deep nesting.
pub(super) fn common_tokens() -> Vec<Vec<u8>> {
    let mut t: Vec<Vec<u8>> = [
        "NaN",
        "nan",
        "-nan",
        "inf",
        "-inf",
        "Infinity",
        "1e300",
        "-1e300",
        "1e-320",
        "-1",
        "0",
        "-0",
        "1",
        "2",
        "3",
        "255",
        "65536",
        "4294967295",
        "4294967296",
        "18446744073709551615",
        "18446744073709551616",
        "-9223372036854775809",
        "9007199254740993",
        "0.1",
        "\"\"",
        "\"",
        "''",
        "null",
        "true",
        "false",
        "[]",
        "{}",
        "[1]",
        "\\u0000",
        "\u{0}",
        "\u{feff}",
        "é",
        "\n",
        " ",
        ",",
        ":",
        "=",
        ".",
        "..",
        "/",
        "../../",
        "/dev/zero",
    ]
    .iter()
    .map(|s| s.as_bytes().to_vec())
    .collect();
    for depth in [64, 200, 5000] {
        t.push(deep("[", "]", depth));
        t.push(deep("{\"a\":", "}", depth));
        t.push(deep("<a>", "</a>", depth));
    }
    t
}

/// The seeded mutation engine.
pub(super) struct Mutator {
    pub(super) rng: ChaCha8Rng,
    pub(super) tokens: Vec<Vec<u8>>,
}

const INTERESTING_BYTES: [u8; 14] = [
    0, 1, 0x7f, 0x80, 0xff, b'0', b'9', b'-', b'.', b'e', b'<', b'>', b'"', b'\n',
];

impl Mutator {
    fn pos(&mut self, len: usize) -> usize {
        if len == 0 {
            0
        } else {
            self.rng.gen_range(0..=len)
        }
    }

    fn span(&mut self, len: usize) -> usize {
        let max = len.clamp(1, 64);
        self.rng.gen_range(1..=max)
    }

    /// Byte ranges of numbers in the input (a digit run, with sign, dot and exponent).
    fn numbers(input: &[u8]) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        let mut i = 0;
        while i < input.len() && out.len() < 4096 {
            if input[i].is_ascii_digit() {
                let mut start = i;
                if start > 0 && input[start - 1] == b'-' {
                    start -= 1;
                }
                while i < input.len()
                    && (input[i].is_ascii_digit() || matches!(input[i], b'.' | b'e' | b'E'))
                {
                    i += 1;
                }
                out.push((start, i));
            } else {
                i += 1;
            }
        }
        out
    }

    /// One to six mutations of `input`, some splicing in pieces of `corpus`; never longer
    /// than [`MAX_INPUT_BYTES`].
    pub(super) fn mutate(&mut self, input: &[u8], corpus: &[Vec<u8>]) -> Vec<u8> {
        let mut out = input.to_vec();
        let rounds = 1 + (self.rng.gen::<u32>().trailing_zeros() as usize).min(5);
        for _ in 0..rounds {
            let len = out.len();
            match self.rng.gen_range(0..12) {
                0 if len > 0 => {
                    let i = self.rng.gen_range(0..len);
                    out[i] ^= 1 << self.rng.gen_range(0..8);
                }
                1 if len > 0 => {
                    let i = self.rng.gen_range(0..len);
                    out[i] = self.rng.gen();
                }
                2 if len > 0 => {
                    let i = self.rng.gen_range(0..len);
                    out[i] = INTERESTING_BYTES[self.rng.gen_range(0..INTERESTING_BYTES.len())];
                }
                3 if len > 0 => {
                    let start = self.rng.gen_range(0..len);
                    let n = self.span(len - start);
                    out.drain(start..(start + n).min(len));
                }
                4 if len > 0 => {
                    let start = self.rng.gen_range(0..len);
                    let n = self.span(len - start);
                    let piece = out[start..(start + n).min(len)].to_vec();
                    let at = self.pos(len);
                    out.splice(at..at, piece);
                }
                5 if len > 0 => {
                    let at = self.rng.gen_range(0..len);
                    out.truncate(at);
                }
                6 | 7 => {
                    let token = self.tokens[self.rng.gen_range(0..self.tokens.len())].clone();
                    let at = self.pos(len);
                    out.splice(at..at, token);
                }
                8 | 9 => {
                    let numbers = Self::numbers(&out);
                    if numbers.is_empty() {
                        continue;
                    }
                    let (a, b) = numbers[self.rng.gen_range(0..numbers.len())];
                    let token = self.tokens[self.rng.gen_range(0..self.tokens.len())].clone();
                    out.splice(a..b, token);
                }
                10 if !corpus.is_empty() => {
                    let other = &corpus[self.rng.gen_range(0..corpus.len())];
                    let cut = self.pos(len);
                    let from = self.pos(other.len());
                    out.truncate(cut);
                    out.extend_from_slice(&other[from..]);
                }
                11 if len >= 4 => {
                    // An interesting little-endian integer or float over 4 or 8 bytes.
                    let values: [u64; 10] = [
                        0,
                        1,
                        u32::MAX as u64,
                        i32::MAX as u64,
                        0x8000_0000,
                        u64::MAX,
                        f32::NAN.to_bits() as u64,
                        f32::INFINITY.to_bits() as u64,
                        1e30f32.to_bits() as u64,
                        f64::NAN.to_bits(),
                    ];
                    let v = values[self.rng.gen_range(0..values.len())].to_le_bytes();
                    let n = if len >= 8 && self.rng.gen() { 8 } else { 4 };
                    let at = self.rng.gen_range(0..=len - n);
                    out[at..at + n].copy_from_slice(&v[..n]);
                }
                _ => {}
            }
        }
        out.truncate(MAX_INPUT_BYTES);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn mutations_are_deterministic_and_bounded() {
        let corpus = vec![b"v 1 2 3\nf 1 2 3\n".to_vec()];
        let run = || {
            let mut m = Mutator {
                rng: ChaCha8Rng::seed_from_u64(7),
                tokens: common_tokens(),
            };
            (0..200)
                .map(|_| m.mutate(&corpus[0], &corpus))
                .collect::<Vec<_>>()
        };
        let a = run();
        assert_eq!(a, run());
        assert!(a.iter().all(|v| v.len() <= MAX_INPUT_BYTES));
        assert!(a.iter().any(|v| v != &corpus[0]));
    }
}
