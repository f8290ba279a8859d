//! The chunked, parallel file path against the sequential one: same bytes, same
//! first error, whatever the chunk size and thread count.
use crate::chunked::{count_newlines, track_chunked_on};
use crate::device::Device;
use crate::formats::links::LinksFile;
use crate::formats::recording::{push_f64, row_sensors, ExoReader};
use crate::geometry::wrap;
use crate::model::fast::LANES;
use crate::model::Digit;
use crate::{track_stream, TrackOptions};
use std::path::Path;

fn device() -> Device {
    Device::load(&Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../..")).join("pipelines/devices/maestro-twin.toml"))
        .unwrap()
}

/// A recording of `rows` rows of index, middle and thumb readings (the inverse model
/// over a smooth motion, some poses out of reach so that some rows do not close),
/// one line per row, as `write_exo_csv` writes them.
fn recording(dev: &Device, rows: usize) -> Vec<String> {
    let digits = [Digit::Index, Digit::Middle, Digit::Thumb];
    let mut header = String::from("time_s");
    for d in digits {
        for s in &dev.digit(d).unwrap().sensors {
            header.push_str(&format!(",{d}_{s}"));
        }
    }
    let mut lines = vec![header];
    for i in 0..rows {
        let t = i as f64 / 120.0;
        let mut line = Vec::new();
        push_f64(&mut line, t);
        for d in digits {
            let m = dev.digit(d).unwrap();
            let theta: Vec<f64> = m
                .rom
                .iter()
                .enumerate()
                .map(|(j, &(lo, hi))| lo + (hi - lo) * (0.5 + 0.45 * (t * (3.0 + j as f64)).sin()))
                .collect();
            let s = m.inverse(&m.nominal_links, m.nominal_segments[1], &theta).unwrap();
            for (k, v) in s.to_vec(m.kind).into_iter().enumerate() {
                line.push(b',');
                // Every 7th row, one reading pushed off so that its loop may not close.
                let off = if i % 7 == 0 && k == 0 { 40.0 } else { 0.0 };
                push_f64(&mut line, v.to_degrees() + off);
            }
        }
        lines.push(String::from_utf8(line).unwrap());
    }
    lines
}

/// The sequential path's output (what it wrote, up to an error) and its result.
fn sequential(dev: &Device, links: &LinksFile, input: &[u8]) -> (Vec<u8>, String) {
    let mut out = Vec::new();
    let r = track_stream(dev, links, input, &mut out, &TrackOptions::file(Path::new("in.csv"), Path::new("out.csv")));
    (out, r.map(|s| format!("{} rows, {} not closed", s.rows, s.rows_not_closed)).unwrap_or_else(|e| e.to_string()))
}

/// The chunked path's, on a pool of `threads` threads with chunks of `chunk` bytes.
fn chunked(dev: &Device, links: &LinksFile, input: &[u8], threads: usize, chunk: usize) -> (Vec<u8>, String) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    let mut out = Vec::new();
    let opts = TrackOptions::file(Path::new("in.csv"), Path::new("out.csv"));
    let r = track_chunked_on(Some(&pool), dev, links, input, &mut out, &opts, chunk);
    (out, r.map(|s| format!("{} rows, {} not closed", s.rows, s.rows_not_closed)).unwrap_or_else(|e| e.to_string()))
}

/// Chunk sizes from one byte (a chunk per line) to more than the input.
const CHUNKS: [usize; 6] = [1, 97, 600, 4096, 20_000, 1 << 20];

#[test]
fn newlines_are_counted() {
    let mut b: Vec<u8> = (0..20_000u32).map(|i| if i % 7 == 0 || i % 61 == 3 { b'\n' } else { b'x' }).collect();
    // Runs of newlines longer than the counters' 255 blocks of 64.
    b.extend(std::iter::repeat_n(b'\n', 64 * 300 + 5));
    for start in [0, 1, 63, 64, 65, 1000] {
        for end in [start, start + 1, start + 64, start + 129, b.len() - 1, b.len()] {
            let s = &b[start..end.min(b.len())];
            assert_eq!(count_newlines(s), s.iter().filter(|&&x| x == b'\n').count(), "{start}..{end}");
        }
    }
}

/// The four-lane kernel's output (file and live paths) against the scalar model —
/// `forward`, `fingertip` and the wrapped residuals — on every row of a recording in
/// which some rows do not close, blocks of four mixing closed and open rows: the
/// same closure flags, and every number within 1e-12 (degrees or mm).
#[test]
fn kernel_output_is_the_scalar_model_to_1e_12() {
    let dev = device();
    let mut links = LinksFile::nominal(&dev, None);
    // Not only the nominal links.
    links.digits.get_mut(&Digit::Index).unwrap().links_mm[0] += 1.5;
    links.digits.get_mut(&Digit::Thumb).unwrap().links_mm[4] -= 0.7;
    let lines = recording(&dev, 3000);
    let mut text = lines.join("\n");
    text.push('\n');
    let (out, r) = chunked(&dev, &links, text.as_bytes(), 2, 1 << 20);
    assert!(r.starts_with("3000 rows"), "{r}");
    assert!(sequential(&dev, &links, text.as_bytes()) == (out.clone(), r.clone()), "live path: same bytes");
    let out = String::from_utf8(out).unwrap();
    let mut reader = ExoReader::new(text.as_bytes(), &dev, Path::new("in.csv")).unwrap();
    let schema = reader.schema().clone();
    let (mut open, mut mixed_blocks, mut block_open) = (0, 0, [false; LANES]);
    let mut worst: f64 = 0.0;
    for (r, got) in out.lines().skip(1).enumerate() {
        let row = reader.next_row().unwrap().unwrap().to_vec();
        let cells: Vec<f64> = got.split(',').map(|c| c.parse().unwrap()).collect();
        assert_eq!(cells[0].to_bits(), row[schema.time].to_bits());
        let mut k = 1;
        let mut row_open = false;
        for (name, dl) in &links.digits {
            let m = dev.digit(*name).unwrap();
            let s = row_sensors(&row, schema.digit(m.digit).unwrap());
            let f = m.forward(&dl.links_mm, dl.segments_mm[1], &s);
            let tip = m.fingertip(&f.theta, &dl.segments_mm);
            let mut want: Vec<f64> = f.theta[..m.kind.n_joints()].iter().map(|t| t.to_degrees()).collect();
            want.extend([tip.x, tip.y]);
            want.extend([wrap(f.delta_hat[0] - s.delta1).to_degrees(), wrap(f.delta_hat[1] - s.delta2).to_degrees()]);
            for (j, w) in want.iter().enumerate() {
                let d = (cells[k + j] - w).abs();
                worst = worst.max(d);
                assert!(d <= 1e-12, "row {r} {name} column {j}: {} vs {w}", cells[k + j]);
            }
            k += want.len();
            assert_eq!(cells[k], f64::from(u8::from(f.closed)), "row {r} {name}: closure");
            k += 1;
            row_open |= !f.closed;
        }
        assert_eq!(k, cells.len());
        open += usize::from(row_open);
        block_open[r % LANES] = row_open;
        if r % LANES == LANES - 1 && block_open.iter().any(|&o| o) && !block_open.iter().all(|&o| o) {
            mixed_blocks += 1;
        }
    }
    assert!(open >= 100 && mixed_blocks >= 100, "{open} open rows, {mixed_blocks} mixed blocks");
    eprintln!("kernel vs scalar: worst difference {worst:e} over 3000 rows ({open} open)");
}

#[test]
fn chunked_output_is_the_sequential_output_for_any_chunk_and_thread_count() {
    let dev = device();
    let links = LinksFile::nominal(&dev, None);
    let lines = recording(&dev, 400);
    let mut text = lines.join("\n");
    text.push('\n');
    let want = sequential(&dev, &links, text.as_bytes());
    assert!(want.1.starts_with("400 rows"), "{}", want.1);
    assert!(!want.1.ends_with(" 0 not closed"), "some rows do not close: {}", want.1);
    assert!(text.len() > 20 * 4096, "several chunks of 4096 bytes");
    // Flushed row by row (the live path: blocks of one row), the same bytes as in
    // blocks of four.
    let mut live = Vec::new();
    let opts = TrackOptions { live: true, ..TrackOptions::file(Path::new("in.csv"), Path::new("out.csv")) };
    track_stream(&dev, &links, text.as_bytes(), &mut live, &opts).unwrap();
    assert!(live == want.0, "row by row");
    // Blank lines, CRLF endings and a last line without its newline are read alike.
    let mut odd = lines[..200].join("\r\n");
    odd.push_str("\n\n  \n\u{a0}\n");
    odd.push_str(&lines[200..].join("\n"));
    let want_odd = sequential(&dev, &links, odd.as_bytes());
    assert_eq!(want_odd.0, want.0, "same rows as the plain file");
    for threads in [1, 2] {
        for chunk in CHUNKS {
            assert!(chunked(&dev, &links, text.as_bytes(), threads, chunk) == want, "threads {threads}, chunk {chunk}");
            assert!(
                chunked(&dev, &links, odd.as_bytes(), threads, chunk) == want_odd,
                "odd: threads {threads}, chunk {chunk}"
            );
        }
    }
}

#[test]
fn chunked_reports_the_first_bad_row_in_file_order() {
    let dev = device();
    let links = LinksFile::nominal(&dev, None);
    let lines = recording(&dev, 300);
    // (data row, bad line): line numbers count the header as line 1.
    let bad: Vec<(usize, String)> = vec![
        (250, "0.5,1,2".into()),                  // too few cells
        (251, format!("{},NaN", lines[252])),     // too many cells
        (260, lines[260].replacen(",", ",x", 1)), // not a number
        (
            270,
            lines[270]
                .split(',')
                .enumerate()
                .map(|(i, c)| if i == 3 { "1e999" } else { c })
                .collect::<Vec<_>>()
                .join(","),
        ), // not finite
        (280, lines[279].clone()),                // time repeats
        (290, lines[200].clone()),                // time goes back
    ];
    for (row, bad_line) in &bad {
        let mut l = lines.clone();
        l[*row] = bad_line.clone();
        let mut text = l.join("\n").into_bytes();
        text.push(b'\n');
        let want = sequential(&dev, &links, &text);
        assert!(want.1.contains(&format!("line {}", row + 1)), "{}", want.1);
        for threads in [1, 2] {
            for chunk in CHUNKS {
                assert!(
                    chunked(&dev, &links, &text, threads, chunk) == want,
                    "row {row}, threads {threads}, chunk {chunk}"
                );
            }
        }
    }
    // Two bad rows: the first is reported, whichever chunk finishes first.
    let mut l = lines.clone();
    l[150] = "1e999".into();
    l[20] = lines[20].clone() + ","; // an empty last cell
    let mut text = l.join("\n").into_bytes();
    text.extend_from_slice(b"\n\xff\xfe\n");
    let want = sequential(&dev, &links, &text);
    assert!(want.1.contains("line 21"), "{}", want.1);
    for chunk in CHUNKS {
        assert!(chunked(&dev, &links, &text, 2, chunk) == want, "chunk {chunk}");
    }
    // Bytes that are not UTF-8, in a later chunk.
    let mut text = lines.join("\n").into_bytes();
    text.extend_from_slice(b"\n1e9,\xff\n");
    let want = sequential(&dev, &links, &text);
    assert!(want.1.contains("line 302: not UTF-8"), "{}", want.1);
    for chunk in CHUNKS {
        assert!(chunked(&dev, &links, &text, 2, chunk) == want, "utf-8, chunk {chunk}");
    }
}

#[test]
fn chunked_checks_the_time_across_chunk_boundaries() {
    let dev = device();
    let links = LinksFile::nominal(&dev, None);
    let lines = recording(&dev, 40);
    // Row 21 repeats row 20's time; chunks of exactly the first 20 rows' bytes end
    // right before it, so the repeat is the first row of the second chunk.
    let mut l = lines.clone();
    l[21] = lines[20].clone();
    let mut text = l.join("\n").into_bytes();
    text.push(b'\n');
    let boundary: usize = l[..21].iter().map(|s| s.len() + 1).sum::<usize>() - l[0].len() - 1;
    let want = sequential(&dev, &links, &text);
    assert!(want.1.contains("line 22") && want.1.contains("increase"), "{}", want.1);
    for threads in [1, 2] {
        for chunk in [1, boundary, boundary - 1, boundary + 1] {
            assert!(chunked(&dev, &links, &text, threads, chunk) == want, "threads {threads}, chunk {chunk}");
        }
    }
    // A blank line at the boundary: the check spans it.
    let mut l = lines.clone();
    l[21] = lines[20].clone();
    l.insert(21, String::new());
    let mut text = l.join("\n").into_bytes();
    text.push(b'\n');
    let want = sequential(&dev, &links, &text);
    assert!(want.1.contains("line 23") && want.1.contains("increase"), "{}", want.1);
    for chunk in [1, boundary, boundary + 1] {
        assert!(chunked(&dev, &links, &text, 2, chunk) == want, "blank, chunk {chunk}");
    }
}
