//! The XML of XDF's FileHeader, StreamHeader and StreamFooter chunks, read into a tree of
//! elements and written back.
//!
//! The subset LSL writes (liblsl's pugixml): one root element, nested elements with text,
//! an optional `<?xml …?>` declaration, comments, CDATA, the five named entities and
//! numeric character references. Attributes are read and kept aside (LSL writes none in
//! the stream info; XDF readers, pyxdf among them, ignore them).

/// One XML element: its tag, its text (the concatenated character data directly inside
/// it, entities resolved, untrimmed), its attributes and its child elements in order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Element {
    pub name: String,
    pub text: String,
    pub attributes: Vec<(String, String)>,
    pub children: Vec<Element>,
}

impl Element {
    /// A leaf element `<name>text</name>`.
    pub fn leaf(name: &str, text: impl Into<String>) -> Element {
        Element { name: name.to_string(), text: text.into(), ..Element::default() }
    }

    /// An element `<name>` with the given children.
    pub fn node(name: &str, children: Vec<Element>) -> Element {
        Element { name: name.to_string(), children, ..Element::default() }
    }

    /// The first child called `name`.
    pub fn child(&self, name: &str) -> Option<&Element> {
        self.children.iter().find(|c| c.name == name)
    }

    /// All children called `name`, in order.
    pub fn children_named<'a>(&'a self, name: &'a str) -> impl Iterator<Item = &'a Element> + 'a {
        self.children.iter().filter(move |c| c.name == name)
    }

    /// The text of the first child called `name`.
    pub fn child_text(&self, name: &str) -> Option<&str> {
        self.child(name).map(|c| c.text.as_str())
    }

    /// The element at a `/`-separated path of first children (`"desc/channels"`).
    pub fn path(&self, path: &str) -> Option<&Element> {
        path.split('/').try_fold(self, |e, name| e.child(name))
    }

    /// The element as XML text (no declaration), entities escaped.
    pub fn to_xml(&self) -> String {
        let mut out = String::new();
        write_element(self, &mut out);
        out
    }
}

fn write_element(e: &Element, out: &mut String) {
    out.push('<');
    out.push_str(&e.name);
    for (k, v) in &e.attributes {
        out.push(' ');
        out.push_str(k);
        out.push_str("=\"");
        escape_into(v, out);
        out.push('"');
    }
    if e.text.is_empty() && e.children.is_empty() {
        out.push_str("/>");
        return;
    }
    out.push('>');
    escape_into(&e.text, out);
    for c in &e.children {
        write_element(c, out);
    }
    out.push_str("</");
    out.push_str(&e.name);
    out.push('>');
}

fn escape_into(s: &str, out: &mut String) {
    for ch in s.chars() {
        match ch {
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '&' => out.push_str("&amp;"),
            '"' => out.push_str("&quot;"),
            c => out.push(c),
        }
    }
}

/// What is wrong with an XML text, and where: the byte offset inside the text at which the
/// parser stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{problem} at character offset {offset}")]
pub struct XmlError {
    pub problem: XmlProblem,
    pub offset: usize,
}

/// The kinds of malformed XML the parser names.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum XmlProblem {
    #[error("expected the root element")]
    NoRoot,
    #[error("text after the root element")]
    TextAfterRoot,
    #[error("unterminated {0}")]
    Unterminated(&'static str),
    #[error("expected a name")]
    NoName,
    /// A token the grammar requires at this place (`'/>'`, `'>'`, a quoted value).
    #[error("expected {0}")]
    Expected(&'static str),
    #[error("expected '=' after attribute {0}")]
    NoEquals(String),
    #[error("unterminated start tag <{0}>")]
    UnterminatedStartTag(String),
    #[error("element <{0}> is not closed")]
    NotClosed(String),
    #[error("</{close}> closes <{open}>")]
    Mismatched { close: String, open: String },
    #[error("an '&' without ';'")]
    EntityNotEnded,
    #[error("unknown entity &{0};")]
    UnknownEntity(String),
}

/// Parses one XML document into its root element. The error says what was found where
/// (a byte offset inside the text).
pub fn parse(text: &str) -> Result<Element, XmlError> {
    let mut p = Parser { s: text.as_bytes(), text, i: 0 };
    p.skip_misc()?;
    if p.peek() != Some(b'<') {
        return Err(p.err(XmlProblem::NoRoot));
    }
    let root = p.element()?;
    p.skip_misc()?;
    if p.i < p.s.len() {
        return Err(p.err(XmlProblem::TextAfterRoot));
    }
    Ok(root)
}

struct Parser<'a> {
    s: &'a [u8],
    text: &'a str,
    i: usize,
}

impl Parser<'_> {
    fn err(&self, problem: XmlProblem) -> XmlError {
        XmlError { problem, offset: self.i }
    }

    fn peek(&self) -> Option<u8> {
        self.s.get(self.i).copied()
    }

    fn starts(&self, pat: &str) -> bool {
        self.s[self.i..].starts_with(pat.as_bytes())
    }

    fn skip_ws(&mut self) {
        while matches!(self.peek(), Some(b' ' | b'\t' | b'\r' | b'\n')) {
            self.i += 1;
        }
    }

    fn skip_past(&mut self, end: &str, what: &'static str) -> Result<(), XmlError> {
        match self.text[self.i..].find(end) {
            Some(k) => {
                self.i += k + end.len();
                Ok(())
            }
            None => Err(self.err(XmlProblem::Unterminated(what))),
        }
    }

    /// Whitespace, the declaration, processing instructions, comments and a doctype.
    fn skip_misc(&mut self) -> Result<(), XmlError> {
        loop {
            self.skip_ws();
            if self.starts("<?") {
                self.skip_past("?>", "processing instruction")?;
            } else if self.starts("<!--") {
                self.skip_past("-->", "comment")?;
            } else if self.starts("<!DOCTYPE") {
                self.skip_past(">", "doctype")?;
            } else {
                return Ok(());
            }
        }
    }

    fn name(&mut self) -> Result<String, XmlError> {
        let start = self.i;
        while let Some(c) = self.peek() {
            if c.is_ascii_whitespace() || matches!(c, b'>' | b'/' | b'=' | b'<') {
                break;
            }
            self.i += 1;
        }
        if self.i == start {
            return Err(self.err(XmlProblem::NoName));
        }
        Ok(self.text[start..self.i].to_string())
    }

    fn element(&mut self) -> Result<Element, XmlError> {
        self.i += 1; // '<'
        let mut e = Element { name: self.name()?, ..Element::default() };
        loop {
            self.skip_ws();
            match self.peek() {
                Some(b'/') => {
                    if !self.starts("/>") {
                        return Err(self.err(XmlProblem::Expected("'/>'")));
                    }
                    self.i += 2;
                    return Ok(e);
                }
                Some(b'>') => {
                    self.i += 1;
                    break;
                }
                Some(_) => {
                    let key = self.name()?;
                    self.skip_ws();
                    if self.peek() != Some(b'=') {
                        return Err(self.err(XmlProblem::NoEquals(key)));
                    }
                    self.i += 1;
                    self.skip_ws();
                    let quote = match self.peek() {
                        Some(q @ (b'"' | b'\'')) => q,
                        _ => return Err(self.err(XmlProblem::Expected("a quoted attribute value"))),
                    };
                    self.i += 1;
                    let start = self.i;
                    while self.peek().is_some_and(|c| c != quote) {
                        self.i += 1;
                    }
                    if self.peek().is_none() {
                        return Err(self.err(XmlProblem::Unterminated("attribute value")));
                    }
                    let raw = &self.text[start..self.i];
                    self.i += 1;
                    let value = unescape(raw).map_err(|m| self.err(m))?;
                    e.attributes.push((key, value));
                }
                None => return Err(self.err(XmlProblem::UnterminatedStartTag(e.name))),
            }
        }
        // content
        loop {
            let start = self.i;
            while self.peek().is_some_and(|c| c != b'<') {
                self.i += 1;
            }
            if self.i > start {
                e.text.push_str(&unescape(&self.text[start..self.i]).map_err(|m| self.err(m))?);
            }
            if self.peek().is_none() {
                return Err(self.err(XmlProblem::NotClosed(e.name)));
            }
            if self.starts("</") {
                self.i += 2;
                let name = self.name()?;
                if name != e.name {
                    return Err(self.err(XmlProblem::Mismatched { close: name, open: e.name }));
                }
                self.skip_ws();
                if self.peek() != Some(b'>') {
                    return Err(self.err(XmlProblem::Expected("'>'")));
                }
                self.i += 1;
                return Ok(e);
            } else if self.starts("<!--") {
                self.skip_past("-->", "comment")?;
            } else if self.starts("<![CDATA[") {
                self.i += 9;
                let start = self.i;
                self.skip_past("]]>", "CDATA section")?;
                e.text.push_str(&self.text[start..self.i - 3]);
            } else if self.starts("<?") {
                self.skip_past("?>", "processing instruction")?;
            } else {
                let child = self.element()?;
                e.children.push(child);
            }
        }
    }
}

fn unescape(raw: &str) -> Result<String, XmlProblem> {
    if !raw.contains('&') {
        return Ok(raw.to_string());
    }
    let mut out = String::with_capacity(raw.len());
    let mut rest = raw;
    while let Some(k) = rest.find('&') {
        out.push_str(&rest[..k]);
        rest = &rest[k + 1..];
        let end = rest.find(';').ok_or(XmlProblem::EntityNotEnded)?;
        let entity = &rest[..end];
        let ch = match entity {
            "lt" => '<',
            "gt" => '>',
            "amp" => '&',
            "quot" => '"',
            "apos" => '\'',
            _ => {
                let code = if let Some(hex) = entity.strip_prefix("#x").or_else(|| entity.strip_prefix("#X")) {
                    u32::from_str_radix(hex, 16).ok()
                } else if let Some(dec) = entity.strip_prefix('#') {
                    dec.parse().ok()
                } else {
                    None
                };
                code.and_then(char::from_u32).ok_or_else(|| XmlProblem::UnknownEntity(entity.to_string()))?
            }
        };
        out.push(ch);
        rest = &rest[end + 1..];
    }
    out.push_str(rest);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_nested_elements_entities_and_round_trips() {
        let text = "<?xml version=\"1.0\"?>\n<info><name>A &amp; B</name><desc><channels>\
                    <channel><label>x</label></channel><channel/></channels></desc><!-- c --></info>";
        let e = parse(text).unwrap();
        assert_eq!(e.child_text("name"), Some("A & B"));
        assert_eq!(e.path("desc/channels").unwrap().children_named("channel").count(), 2);
        assert_eq!(parse(&e.to_xml()).unwrap(), e);
    }

    #[test]
    fn unclosed_element_is_an_error() {
        let open = parse("<info><name>x</name>").unwrap_err();
        assert_eq!(open.problem, XmlProblem::NotClosed("info".into()));
        assert_eq!(open.to_string(), "element <info> is not closed at character offset 20");
        let crossed = parse("<info><name>x</nam></info>").unwrap_err();
        assert_eq!(crossed.problem, XmlProblem::Mismatched { close: "nam".into(), open: "name".into() });
        assert!(crossed.to_string().starts_with("</nam> closes <name>"));
        assert_eq!(parse("<a>&bogus;</a>").unwrap_err().problem, XmlProblem::UnknownEntity("bogus".into()));
    }
}
