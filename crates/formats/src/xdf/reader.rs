//! The chunk reader: bytes → streams with their raw timestamps, values and ClockOffset
//! measurements (clock synchronisation is applied afterwards, in `Xdf::from_bytes`).

use super::{clock, xml, ChannelFormat, Element, Stream, Values, Xdf, XdfError};

const TAG_FILE_HEADER: u16 = 1;
const TAG_STREAM_HEADER: u16 = 2;
const TAG_SAMPLES: u16 = 3;
const TAG_CLOCK_OFFSET: u16 = 4;
const TAG_BOUNDARY: u16 = 5;
const TAG_STREAM_FOOTER: u16 = 6;

fn kind(tag: u16) -> &'static str {
    match tag {
        TAG_FILE_HEADER => "FileHeader",
        TAG_STREAM_HEADER => "StreamHeader",
        TAG_SAMPLES => "Samples",
        TAG_CLOCK_OFFSET => "ClockOffset",
        TAG_BOUNDARY => "Boundary",
        TAG_STREAM_FOOTER => "StreamFooter",
        _ => "unknown tag",
    }
}

/// A cursor over one chunk's content; running out is a truncation (when the chunk ends
/// the file) or a malformed chunk (when its length is too short for its content).
struct Cursor<'a> {
    b: &'a [u8],
    i: usize,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let end = self.i.checked_add(n)?;
        let s = self.b.get(self.i..end)?;
        self.i = end;
        Some(s)
    }
    fn u8(&mut self) -> Option<u8> {
        self.take(1).map(|s| s[0])
    }
    fn u32(&mut self) -> Option<u32> {
        self.take(4).map(|s| u32::from_le_bytes(s.try_into().unwrap()))
    }
    fn f64(&mut self) -> Option<f64> {
        self.take(8).map(|s| f64::from_le_bytes(s.try_into().unwrap()))
    }
    /// XDF's variable-length integer: a byte 1, 4 or 8, then that many bytes.
    fn varlen(&mut self) -> Option<Result<u64, u8>> {
        Some(match self.u8()? {
            1 => Ok(self.u8()? as u64),
            4 => Ok(self.u32()? as u64),
            8 => Ok(u64::from_le_bytes(self.take(8)?.try_into().unwrap())),
            other => Err(other),
        })
    }
    fn rest(&self) -> usize {
        self.b.len() - self.i
    }
}

/// Reads the chunks of `bytes` (raw timestamps, no synchronisation).
pub fn read(bytes: &[u8], file: &str) -> Result<Xdf, XdfError> {
    if bytes.len() < 4 || &bytes[..4] != b"XDF:" {
        let found = String::from_utf8_lossy(&bytes[..bytes.len().min(4)]).into_owned();
        return Err(XdfError::Magic { file: file.to_string(), found });
    }
    let mut header = None;
    let mut streams: Vec<Stream> = Vec::new();
    let mut last_stamp: Vec<f64> = Vec::new();
    let mut top = Cursor { b: bytes, i: 4 };
    while top.rest() > 0 {
        let offset = top.i as u64;
        let truncated = |message: String| XdfError::Truncated { file: file.to_string(), offset, message };
        let len = match top.varlen() {
            None => return Err(truncated("the file ends inside the chunk's length".into())),
            Some(Err(b)) => {
                return Err(XdfError::Chunk {
                    file: file.to_string(),
                    offset,
                    kind: "length",
                    message: format!("the length's byte count is {b}, expected 1, 4 or 8"),
                })
            }
            Some(Ok(n)) => n,
        };
        let available = top.rest() as u64;
        if len > available {
            return Err(truncated(format!("its length is {len} bytes, the file has {available} left")));
        }
        let content = top.take(len as usize).expect("checked above");
        let mut c = Cursor { b: content, i: 0 };
        let Some(tag_bytes) = c.take(2) else {
            return Err(XdfError::Chunk {
                file: file.to_string(),
                offset,
                kind: "length",
                message: format!("its length is {len} bytes, too short for a tag"),
            });
        };
        let tag = u16::from_le_bytes([tag_bytes[0], tag_bytes[1]]);
        let bad = |message: String| XdfError::Chunk { file: file.to_string(), offset, kind: kind(tag), message };
        let short = || bad(format!("its content ({len} bytes with the tag) ends early"));
        match tag {
            TAG_FILE_HEADER => {
                header = Some(parse_xml(&content[2..]).map_err(|m| bad(format!("XML: {m}")))?);
            }
            TAG_STREAM_HEADER => {
                let id = c.u32().ok_or_else(short)?;
                if streams.iter().any(|s| s.id == id) {
                    return Err(bad(format!("stream {id} has a second header")));
                }
                let info = parse_xml(&content[6..]).map_err(|m| bad(format!("stream {id}: XML: {m}")))?;
                let s = new_stream(id, info).map_err(|m| bad(format!("stream {id}: {m}")))?;
                streams.push(s);
                last_stamp.push(0.0);
            }
            TAG_SAMPLES | TAG_CLOCK_OFFSET | TAG_STREAM_FOOTER => {
                let id = c.u32().ok_or_else(short)?;
                let Some(k) = streams.iter().position(|s| s.id == id) else {
                    return Err(bad(format!("stream {id} has no StreamHeader before this chunk")));
                };
                let s = &mut streams[k];
                match tag {
                    TAG_SAMPLES => {
                        read_samples(&mut c, s, &mut last_stamp[k]).map_err(|m| bad(format!("stream {id}: {m}")))?
                    }
                    TAG_CLOCK_OFFSET => {
                        let (t, v) = (c.f64().ok_or_else(short)?, c.f64().ok_or_else(short)?);
                        s.clock_times.push(t);
                        s.clock_values.push(v);
                    }
                    _ => s.footer = Some(parse_xml(&content[6..]).map_err(|m| bad(format!("stream {id}: XML: {m}")))?),
                }
                if tag != TAG_STREAM_FOOTER && c.rest() != 0 {
                    return Err(bad(format!("stream {id}: {} bytes past the content's end", c.rest())));
                }
            }
            _ => {} // Boundary and tags of later versions: skipped, as the specification asks
        }
    }
    let header = header.ok_or_else(|| XdfError::Chunk {
        file: file.to_string(),
        offset: 4,
        kind: "FileHeader",
        message: "the file has no FileHeader chunk".into(),
    })?;
    Ok(Xdf { header, streams })
}

fn parse_xml(bytes: &[u8]) -> Result<Element, xml::XmlError> {
    xml::parse(&String::from_utf8_lossy(bytes))
}

/// What is wrong inside a StreamHeader's stream info or a Samples chunk; the reader wraps
/// it into [`XdfError::Chunk`] with the file, the chunk's offset and the stream.
#[derive(Debug, thiserror::Error)]
enum ContentError {
    #[error("the header has no <{0}>")]
    MissingField(&'static str),
    #[error("channel_count {0:?} is not a count")]
    ChannelCount(String),
    #[error("nominal_srate {0:?} is not a number")]
    RateNotNumber(String),
    #[error("nominal_srate {0:?} is not a rate ≥ 0")]
    RateNegative(String),
    #[error("channel_format {0:?}, expected int8, int16, int32, int64, float32, double64 or string")]
    ChannelFormat(String),
    #[error("the chunk ends inside its sample count")]
    CountCut,
    #[error("the sample count's byte count is {0}, expected 1, 4 or 8")]
    CountWidth(u8),
    #[error("{samples} samples of {channels} channels declared in {bytes} bytes")]
    TooManySamples { samples: u64, channels: usize, bytes: usize },
    #[error("the chunk ends inside sample {0}")]
    SampleCut(u64),
    #[error("sample {sample}: a string length's byte count is {width}")]
    StringLengthWidth { sample: u64, width: u8 },
}

fn new_stream(id: u32, info: Element) -> Result<Stream, ContentError> {
    let field = |name: &'static str| info.child_text(name).map(str::trim).ok_or(ContentError::MissingField(name));
    let name = field("name")?.to_string();
    let count = field("channel_count")?;
    let channel_count: usize = count.parse().map_err(|_| ContentError::ChannelCount(count.to_string()))?;
    let srate = field("nominal_srate")?;
    let nominal_srate_hz: f64 = srate.parse().map_err(|_| ContentError::RateNotNumber(srate.to_string()))?;
    if !(nominal_srate_hz.is_finite() && nominal_srate_hz >= 0.0) {
        return Err(ContentError::RateNegative(srate.to_string()));
    }
    let fmt = field("channel_format")?;
    let format = ChannelFormat::parse(fmt).ok_or_else(|| ContentError::ChannelFormat(fmt.to_string()))?;
    let kind = info.child_text("type").unwrap_or("").trim().to_string();
    let values = if format == ChannelFormat::String { Values::Text(Vec::new()) } else { Values::Numeric(Vec::new()) };
    Ok(Stream {
        id,
        info,
        footer: None,
        name,
        kind,
        channel_count,
        nominal_srate_hz,
        format,
        time_stamps: Vec::new(),
        values,
        clock_times: Vec::new(),
        clock_values: Vec::new(),
        clock_segments: Vec::new(),
    })
}

fn read_samples(c: &mut Cursor, s: &mut Stream, last: &mut f64) -> Result<(), ContentError> {
    let short = ContentError::SampleCut;
    let n = match c.varlen() {
        None => return Err(ContentError::CountCut),
        Some(Err(b)) => return Err(ContentError::CountWidth(b)),
        Some(Ok(n)) => n,
    };
    let tdiff = if s.nominal_srate_hz > 0.0 { 1.0 / s.nominal_srate_hz } else { 0.0 };
    let nch = s.channel_count;
    let size = s.format.size();
    // A sample takes at least its timestamp byte and a byte per value (a string's length):
    // a count beyond what the bytes left can hold is refused before anything is allocated.
    let per_sample = (nch as u64).checked_mul(size.max(1) as u64).and_then(|b| b.checked_add(1));
    if per_sample.and_then(|b| b.checked_mul(n)).is_none_or(|b| b > c.rest() as u64) {
        return Err(ContentError::TooManySamples { samples: n, channels: nch, bytes: c.rest() });
    }
    s.time_stamps.reserve(n as usize);
    match &mut s.values {
        Values::Numeric(v) => v.reserve(n as usize * nch),
        Values::Text(v) => v.reserve(n as usize * nch),
    }
    for k in 0..n {
        let t = match c.u8().ok_or_else(|| short(k))? {
            0 => *last + tdiff,
            _ => c.f64().ok_or_else(|| short(k))?,
        };
        *last = t;
        s.time_stamps.push(t);
        match &mut s.values {
            Values::Numeric(v) => {
                let raw = c.take(nch * size).ok_or_else(|| short(k))?;
                push_numeric(v, raw, s.format);
            }
            Values::Text(v) => {
                for _ in 0..nch {
                    let len = match c.varlen() {
                        Some(Ok(len)) => len,
                        Some(Err(width)) => return Err(ContentError::StringLengthWidth { sample: k, width }),
                        None => return Err(short(k)),
                    };
                    let bytes = c.take(usize::try_from(len).map_err(|_| short(k))?).ok_or_else(|| short(k))?;
                    v.push(String::from_utf8_lossy(bytes).into_owned());
                }
            }
        }
    }
    Ok(())
}

fn push_numeric(v: &mut Vec<f64>, raw: &[u8], format: ChannelFormat) {
    match format {
        ChannelFormat::Int8 => v.extend(raw.iter().map(|&b| b as i8 as f64)),
        ChannelFormat::Int16 => v.extend(raw.chunks_exact(2).map(|b| i16::from_le_bytes([b[0], b[1]]) as f64)),
        ChannelFormat::Int32 => v.extend(raw.chunks_exact(4).map(|b| i32::from_le_bytes(b.try_into().unwrap()) as f64)),
        ChannelFormat::Int64 => v.extend(raw.chunks_exact(8).map(|b| i64::from_le_bytes(b.try_into().unwrap()) as f64)),
        ChannelFormat::Float32 => {
            v.extend(raw.chunks_exact(4).map(|b| f32::from_le_bytes(b.try_into().unwrap()) as f64))
        }
        ChannelFormat::Double64 => v.extend(raw.chunks_exact(8).map(|b| f64::from_le_bytes(b.try_into().unwrap()))),
        ChannelFormat::String => unreachable!("strings are read as text"),
    }
}

/// pyxdf's truncation of the liblsl #246 corruption: when a stream has more samples than
/// its footer's `sample_count` and its last ClockOffset is anomalous, both the extra
/// samples and that ClockOffset are dropped.
pub fn drop_corrupted_tail(s: &mut Stream) {
    let Some(count) = s.footer.as_ref().and_then(|f| f.child_text("sample_count")) else { return };
    let Ok(count) = count.trim().parse::<f64>() else { return };
    let count = count as usize;
    if s.time_stamps.len() <= count || !clock::last_offset_anomalous(&s.clock_times, &s.clock_values) {
        return;
    }
    s.clock_times.pop();
    s.clock_values.pop();
    s.time_stamps.truncate(count);
    match &mut s.values {
        Values::Numeric(v) => v.truncate(count * s.channel_count),
        Values::Text(v) => v.truncate(count * s.channel_count),
    }
}
