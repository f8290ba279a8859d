//! The exo CSV reader end to end (docs/formats.md §7): a 1,000,000-row recording read from
//! memory through [`ExoReader`] — header, lines, cells, numbers, checks — once with the
//! reader's number parser ([`parse_plain_prefix`], `fast_float2`) and once with the
//! hand-written decimal parser it replaced (below: Clinger's fast path, an exact division
//! for long mantissas, `fast_float2` for the rest), swapped in by
//! [`ExoReader::set_number_parser`] and nothing else. Two inputs, generated here: the
//! example lab's recorded rows (four-decimal degrees, as an acquisition writes them)
//! repeated with a new time column, and the twin's rows as `write_exo_csv` writes them
//! (shortest round-trip decimals, 17 digits for most angles). Run: `make bench-exo-csv`.

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use exocal::device::Device;
use exocal::formats::recording::{parse_plain_prefix, push_f64, write_exo_csv, ExoReader, NumberPrefix};
use exocal::model::{Digit, Sensors};
use std::path::Path;

const ROWS: usize = 1_000_000;

/// The example lab's recorded trial, its rows repeated to `ROWS` with time `i / 500` s.
fn lab_rows(root: &Path) -> Vec<u8> {
    let text = std::fs::read_to_string(root.join("datasets/example-lab/P01/exo/index_mcp_pip_r1.csv")).unwrap();
    let mut lines = text.lines();
    let mut out = Vec::with_capacity(ROWS * 80);
    out.extend_from_slice(lines.next().unwrap().as_bytes());
    out.push(b'\n');
    let rows: Vec<&str> = lines.filter(|l| !l.trim().is_empty()).collect();
    for i in 0..ROWS {
        let row = rows[i % rows.len()];
        push_f64(&mut out, i as f64 / 500.0);
        out.extend_from_slice(&row.as_bytes()[row.find(',').unwrap()..]);
        out.push(b'\n');
    }
    out
}

/// `ROWS` rows of index, middle and thumb readings as the twin writes them (the inverse
/// model over a smooth motion, through `write_exo_csv`).
fn twin_rows(dev: &Device, dir: &Path) -> Vec<u8> {
    let time: Vec<f64> = (0..ROWS).map(|i| i as f64 / 120.0).collect();
    let mut readings = Vec::new();
    for name in Digit::ALL {
        let m = dev.digit(name).unwrap();
        let v: Vec<Sensors> = time
            .iter()
            .map(|t| {
                let theta: Vec<f64> = m
                    .rom
                    .iter()
                    .enumerate()
                    .map(|(j, &(lo, hi))| lo + (hi - lo) * (0.5 + 0.4 * (t * (1.0 + 0.3 * j as f64)).sin()))
                    .collect();
                m.inverse(&m.nominal_links, m.nominal_segments[1], &theta).unwrap()
            })
            .collect();
        readings.push((name, m.kind, v));
    }
    let digits: Vec<_> = readings.iter().map(|(n, k, v)| (*n, *k, v.as_slice())).collect();
    let path = dir.join("twin_1m.csv");
    write_exo_csv(&path, &time, None, &digits, dev).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    std::fs::remove_file(&path).unwrap();
    bytes
}

/// Read every row of `input` with `number`; the sum of the values (to compare parsers).
fn read_all(dev: &Device, input: &[u8], number: NumberPrefix) -> (usize, f64) {
    let mut reader = ExoReader::new(input, dev, Path::new("bench.csv")).unwrap();
    reader.set_number_parser(number);
    let (mut rows, mut sum) = (0, 0.0);
    while let Some(row) = reader.next_row() {
        sum += row.unwrap().iter().sum::<f64>();
        rows += 1;
    }
    (rows, sum)
}

fn bench(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = root.join("target/bench-exo-csv");
    std::fs::create_dir_all(&dir).unwrap();
    let lab_dev = Device::load(&root.join("datasets/example-lab/maestro.toml")).unwrap();
    let twin_dev = Device::load(&root.join("pipelines/devices/maestro-twin.toml")).unwrap();
    let inputs = [("lab", &lab_dev, lab_rows(root)), ("twin", &twin_dev, twin_rows(&twin_dev, &dir))];
    let mut g = c.benchmark_group("exo_csv");
    g.sample_size(10);
    g.throughput(Throughput::Elements(ROWS as u64));
    for (name, dev, input) in &inputs {
        // Both parsers read the same numbers, bit for bit.
        let mut a = ExoReader::new(input.as_slice(), dev, Path::new("bench.csv")).unwrap();
        let mut b = ExoReader::new(input.as_slice(), dev, Path::new("bench.csv")).unwrap();
        b.set_number_parser(hand::parse_plain_prefix);
        while let Some(ra) = a.next_row() {
            let (ra, rb) = (ra.unwrap().to_vec(), b.next_row().unwrap().unwrap());
            assert!(ra.iter().zip(rb).all(|(x, y)| x.to_bits() == y.to_bits()), "{name}: the parsers differ");
        }
        for (parser, number) in
            [("fast_float2", parse_plain_prefix as NumberPrefix), ("hand", hand::parse_plain_prefix)]
        {
            g.bench_function(format!("read_1m_rows_{name}_{parser}"), |bch| {
                bch.iter(|| assert_eq!(read_all(dev, black_box(input), number).0, ROWS))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

mod hand {
    //! The hand-written decimal parser the reader used before `fast_float2` alone, kept
    //! here as the peer of the comparison (same contract as [`super::parse_plain_prefix`]).
    //! Plain decimals `[+-]?digits[.digits][(e|E)[+-]?digits]` to the correctly rounded
    //! `f64`: short mantissas (≤ 2^53, |exponent| ≤ 22) by Clinger's fast path, longer exact
    //! ones by an exact comparison with the neighbouring midpoints ([`div_pow10_exact`]),
    //! the rest by `fast_float2`.
    /// Exact powers of ten as `f64` (10^0 … 10^22 are all representable).
    const POW10: [f64; 23] = [
        1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19,
        1e20, 1e21, 1e22,
    ];

    /// The mantissa of a decimal being parsed ([`parse_plain_prefix`]).
    struct Mantissa {
        /// The significant digits kept.
        mant: u64,
        /// Significant digits kept (leading zeros skipped).
        digits: usize,
        /// Mantissa digits seen, zeros included.
        seen: usize,
        /// The decimal exponent of `mant`'s last digit.
        exp10: i64,
        /// Whether `mant` holds every significant digit.
        exact: bool,
    }

    impl Mantissa {
        /// One mantissa digit. Leading zeros are not significant (a fraction one lowers the
        /// exponent); a significant digit is kept while 19 fit (a fraction one lowers the
        /// exponent), else dropped (an integer one raises it).
        #[inline]
        fn digit(&mut self, d: u64, fraction: bool) {
            let significant = self.mant != 0 || d != 0;
            if significant && self.digits < 19 {
                self.mant = self.mant * 10 + d;
                self.digits += 1;
                if fraction {
                    self.exp10 -= 1;
                }
            } else if significant {
                self.exact = false;
                if !fraction {
                    self.exp10 += 1;
                }
            } else if fraction {
                self.exp10 -= 1;
            }
            self.seen += 1;
        }

        /// The run of digits of `s` from `k` (integer or fraction part); returns where it
        /// ends. Eight digits go at once while they all fit in 19: each is then kept or a
        /// leading zero, so the digit step would move the exponent by one per digit in the
        /// fraction and not at all before it, and `digits` is `mant`'s decimal length.
        #[inline]
        fn run(&mut self, s: &[u8], mut k: usize, fraction: bool) -> usize {
            while self.digits <= 11 {
                let Some(v) = eight_digits(s, k) else { break };
                self.mant = self.mant * 100_000_000 + v;
                self.digits = decimal_len(self.mant);
                self.seen += 8;
                if fraction {
                    self.exp10 -= 8;
                }
                k += 8;
            }
            // Past the first significant digit, while they fit, every digit is kept.
            if self.mant != 0 {
                while self.digits < 19 && k < s.len() && s[k].is_ascii_digit() {
                    self.mant = self.mant * 10 + u64::from(s[k] - b'0');
                    self.digits += 1;
                    self.seen += 1;
                    if fraction {
                        self.exp10 -= 1;
                    }
                    k += 1;
                }
            }
            while k < s.len() && s[k].is_ascii_digit() {
                self.digit(u64::from(s[k] - b'0'), fraction);
                k += 1;
            }
            k
        }
    }

    /// The value of the eight ASCII digits at `s[k..k + 8]`, if they are eight digits.
    #[inline]
    fn eight_digits(s: &[u8], k: usize) -> Option<u64> {
        let b: [u8; 8] = s.get(k..k + 8)?.try_into().ok()?;
        let v = u64::from_le_bytes(b);
        // Every byte in b'0'..=b'9': no byte borrows below '0' or carries past '9'.
        let lo = v.wrapping_sub(0x3030_3030_3030_3030);
        let hi = v.wrapping_add(0x4646_4646_4646_4646);
        if (lo | hi) & 0x8080_8080_8080_8080 != 0 {
            return None;
        }
        // Pairs, then quads, then the eight (most significant digit first in the text).
        let v = lo.wrapping_mul(10).wrapping_add(lo >> 8);
        let v1 = (v & 0x0000_00FF_0000_00FF).wrapping_mul(100 + (1_000_000 << 32));
        let v2 = ((v >> 16) & 0x0000_00FF_0000_00FF).wrapping_mul(1 + (10_000 << 32));
        Some(u64::from((v1.wrapping_add(v2) >> 32) as u32))
    }

    /// `10^k` as `u128`, k ≤ 22 ([`div_pow10_exact`]).
    const POW10_U128: [u128; 23] = {
        let mut t = [1u128; 23];
        let mut k = 1;
        while k < 23 {
            t[k] = t[k - 1] * 10;
            k += 1;
        }
        t
    };

    /// Decimal digits of `m` (0 for 0).
    #[inline]
    fn decimal_len(m: u64) -> usize {
        m.checked_ilog10().map_or(0, |l| l as usize + 1)
    }

    /// `mant / 10^k` correctly rounded (ties to even) for `2^53 < mant < 2^64` and
    /// `k ≤ 22`, where one floating division is not exact: the quotient of the rounded
    /// operands is within a few units in the last place, and the exact comparison of
    /// `mant / 10^k` with the midpoints next to the candidate (integers in 128 bits) moves
    /// it to the right one. `None` in the rare cases this does not cover (a candidate at
    /// the edge of its binade, a comparison that would not fit in 128 bits).
    #[inline]
    fn div_pow10_exact(mant: u64, k: usize) -> Option<f64> {
        let q = mant as f64 / POW10[k];
        let bits = q.to_bits();
        let be = ((bits >> 52) & 0x7ff) as i64;
        if be == 0 || be == 0x7ff {
            return None;
        }
        let e = be - 1075; // q = m · 2^e
        let mut m = (bits & ((1 << 52) - 1)) | (1 << 52);
        // x = mant / P against (2m ± 1) · 2^(e−1): mant · 2^(1−e) against (2m ± 1) · P.
        let sh = 1 - e;
        let x = u128::from(mant);
        if !(0..128).contains(&sh) || x.leading_zeros() < sh as u32 {
            return None;
        }
        let x = x << sh;
        let p = POW10_U128[k];
        for _ in 0..4 {
            // No overflow: 2^52 ≤ m < 2^53 here and p ≤ 10^22 < 2^74, so (2m + 1)·p < 2^128
            // (a checked 128-bit product is a library call).
            let up = (2 * u128::from(m) + 1) * p;
            let down = up - 2 * p;
            if x > up || (x == up && m & 1 == 1) {
                m += 1;
            } else if x < down || (x == down && m & 1 == 1) {
                m -= 1;
            } else {
                return (m > 1 << 52 && m < (1 << 53) - 1)
                    .then(|| f64::from_bits(((be as u64) << 52) | (m & ((1 << 52) - 1))));
            }
            if m <= 1 << 52 || m >= (1 << 53) - 1 {
                return None;
            }
        }
        None
    }

    /// The longest plain-decimal prefix of `s`: the value and the prefix's length, or `None`
    /// (no mantissa digit, an exponent without digits, a non-finite value).
    #[inline]
    pub fn parse_plain_prefix(s: &[u8]) -> Option<(f64, usize)> {
        if let Some(r) = parse_short_decimal(s) {
            return Some(r);
        }
        let mut k = 0;
        let neg = match s.first() {
            Some(b'-') => {
                k = 1;
                true
            }
            Some(b'+') => {
                k = 1;
                false
            }
            _ => false,
        };
        let mut m = Mantissa { mant: 0, digits: 0, seen: 0, exp10: 0, exact: true };
        k = m.run(s, k, false);
        if k < s.len() && s[k] == b'.' {
            k = m.run(s, k + 1, true);
        }
        if m.seen == 0 {
            return None;
        }
        let mut exp10 = m.exp10;
        if k < s.len() && (s[k] == b'e' || s[k] == b'E') {
            k += 1;
            let eneg = match s.get(k) {
                Some(b'-') => {
                    k += 1;
                    true
                }
                Some(b'+') => {
                    k += 1;
                    false
                }
                _ => false,
            };
            let start = k;
            let mut e: i64 = 0;
            while k < s.len() && s[k].is_ascii_digit() {
                e = (e * 10 + i64::from(s[k] - b'0')).min(1 << 40);
                k += 1;
            }
            if k == start {
                return None;
            }
            exp10 += if eneg { -e } else { e };
        }
        let mant = m.mant;
        let sign = |v: f64| if neg { -v } else { v };
        let v = if m.exact && mant <= 1 << 53 && (-22..=22).contains(&exp10) {
            let f = mant as f64;
            sign(if exp10 < 0 { f / POW10[(-exp10) as usize] } else { f * POW10[exp10 as usize] })
        } else if let Some(v) =
            (m.exact && (-22..=0).contains(&exp10)).then(|| div_pow10_exact(mant, (-exp10) as usize)).flatten()
        {
            sign(v)
        } else {
            exocal::formats::recording::parse_plain_f64(&s[..k])?
        };
        v.is_finite().then_some((v, k))
    }

    /// [`parse_plain_prefix`] of the common short form, `[+-]?digits[.digits]` of at most 19
    /// digits (leading zeros included) not followed by a digit, `.`, `e` or `E`: the digits
    /// as one integer (eight at a time where they can) over the power of ten of the fraction
    /// digits, by Clinger's fast path or [`div_pow10_exact`]. `None` where the general parser
    /// must answer (it gives the same value: both are the correctly rounded quotient).
    #[inline(always)]
    fn parse_short_decimal(s: &[u8]) -> Option<(f64, usize)> {
        let neg = s.first() == Some(&b'-');
        let mut k = usize::from(neg || s.first() == Some(&b'+'));
        let digit = |k: usize| s.get(k).map(|c| c.wrapping_sub(b'0')).filter(|&d| d < 10);
        let int_start = k;
        let mut mant: u64 = 0;
        while let Some(d) = digit(k) {
            if k - int_start >= 19 {
                return None;
            }
            mant = mant * 10 + u64::from(d);
            k += 1;
        }
        let int_digits = k - int_start;
        if int_digits == 0 {
            return None;
        }
        let mut frac = 0;
        if s.get(k) == Some(&b'.') {
            k += 1;
            let frac_start = k;
            while int_digits + (k - frac_start) + 8 <= 19 {
                let Some(v) = eight_digits(s, k) else { break };
                mant = mant * 100_000_000 + v;
                k += 8;
            }
            while let Some(d) = digit(k) {
                if int_digits + (k - frac_start) >= 19 {
                    return None;
                }
                mant = mant * 10 + u64::from(d);
                k += 1;
            }
            frac = k - frac_start;
            if frac == 0 || frac > 22 {
                return None;
            }
        }
        if matches!(s.get(k), Some(b'e' | b'E' | b'.')) {
            return None;
        }
        let v = if mant <= 1 << 53 { mant as f64 / POW10[frac] } else { div_pow10_exact(mant, frac)? };
        Some((if neg { -v } else { v }, k))
    }
}
